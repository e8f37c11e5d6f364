"""The shipped gaits: valid, zero penalty under the grounded fitness, faster than the trots."""

from __future__ import annotations

import pytest

from firmware_tools.gait import load_gait
from firmware_tools.sim import simulate
from tests.conftest import GAITS


@pytest.mark.parametrize("event", ["sprint", "rotation"])
def test_shipped_gait_is_valid_penalty_free_and_faster_than_its_trot(robot, event):
    gait = load_gait(GAITS / f"{event}.yaml", robot)
    trot = load_gait(GAITS / f"trot-{event}.yaml", robot)
    ev = simulate(gait, robot, fitness="grounded")
    base = simulate(trot, robot, fitness="grounded")
    assert gait.event == event and ev.valid and base.valid
    assert ev.penalty == 0.0 and ev.stability_penalty == 0.0 and ev.ground_penalty == 0.0
    assert ev.max_level <= robot.level_tol and ev.max_slip <= robot.slip_tol
    assert ev.speed > 2.0 * base.speed  # "clearly faster": at least twice the trot
    # made by `firmware-tools optimise` with the grounded fitness, as recorded
    prov = gait.provenance
    assert prov["tool"] == "firmware-tools optimise" and prov["options"]["fitness"] == "grounded"
    assert prov["command"].startswith(f"firmware-tools optimise --event {event}")
    assert gait.evaluation["score"] == pytest.approx(ev.score, abs=1e-12)
