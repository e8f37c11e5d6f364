"""The shipped gaits: valid, zero penalty under the grounded fitness, and they pass the
physics check (no fall over 20 cycles, at least 70 % of the model's speed). ``sprint`` and
``rotation`` are crawls that walk statically (issue 24); ``sprint-dynamic`` and
``rotation-dynamic``, the former shipped gaits, hop and are faster than the trots."""

from __future__ import annotations

import pytest

from firmware_tools.model.gait import load_gait
from firmware_tools.sim.reference import simulate
from tests.conftest import GAITS


@pytest.mark.parametrize("event", ["sprint", "rotation"])
def test_shipped_gait_is_valid_penalty_free_and_faster_than_its_trot(robot, event):
    gait = load_gait(GAITS / f"{event}-dynamic.yaml", robot)
    trot = load_gait(GAITS / f"trot-{event}.yaml", robot)
    ev = simulate(gait, robot, fitness="grounded")
    base = simulate(trot, robot, fitness="grounded")
    assert gait.event == event and ev.valid and base.valid
    assert ev.penalty == 0.0 and ev.stability_penalty == 0.0 and ev.ground_penalty == 0.0
    assert ev.max_level <= robot.level_tol and ev.max_slip <= robot.slip_tol
    assert ev.speed > 1.5 * base.speed  # "clearly faster" in the model ...
    # made by `firmware-tools optimise` (the last stage with the robust fitness, issue 13:
    # the grounded score's penalty weighs on it too), as recorded
    prov = gait.provenance
    assert prov["tool"] == "firmware-tools optimise"
    assert prov["options"]["fitness"] in ("grounded", "physics", "robust")
    assert prov["command"].startswith("firmware-tools optimise ")
    assert f" --event {event} " in prov["command"]
    assert gait.evaluation["score"] == pytest.approx(ev.score, abs=1e-12)


SHIPPED = ["sprint", "rotation", "sprint-dynamic", "rotation-dynamic"]


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_gait_physics_is_what_the_file_says(robot, name):
    pytest.importorskip("mujoco")
    from firmware_tools.physics.check import physics_check

    gait = load_gait(GAITS / f"{name}.yaml", robot)
    res = physics_check(gait, robot, cycles=20)
    assert not res.fell and res.cycles == 20 and res.reason is None, res.format()
    # What the file says it does. The figures are MuJoCo's (pinned to 4.0.x by the lock);
    # another build of the same engine may round differently, so floats agree to 1e-9
    # relative (1e-12 absolute near zero), flags and texts exactly.
    stored = gait.evaluation["physics"]
    got = res.to_dict()
    # The static-walking figures (issue 18) came after the files were made: a file may
    # lack them (until the gaits are remade, issue 18 item 3), never have others.
    from firmware_tools.physics.support import RESULT_FIELDS

    assert set(stored) <= set(got)
    assert set(got) - set(stored) <= {*RESULT_FIELDS, "static_ok", "static_reason"}
    for key in set(stored):
        value = got[key]
        if isinstance(value, float) and not isinstance(stored[key], bool):
            assert value == pytest.approx(stored[key], rel=1e-9, abs=1e-12), key
        else:
            assert value == stored[key], key
    if name.endswith("-dynamic"):  # the hopping gaits: at least twice the trot's speed
        trot = physics_check(load_gait(GAITS / f"trot-{gait.event}.yaml", robot), robot,
                             cycles=20)
        assert res.speed > 2.0 * trot.speed
    else:  # the crawls: static on the nominal robot, as the file says
        assert res.static_ok, res.format_support()


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_gait_passes_the_physics_bar(robot, name):
    pytest.importorskip("mujoco")
    from firmware_tools.physics.check import PHYSICS_RATIO

    gait = load_gait(GAITS / f"{name}.yaml", robot)
    ratio = gait.evaluation["physics"]["ratio"]  # checked against a run just above
    assert ratio >= PHYSICS_RATIO, ratio


@pytest.mark.parametrize("event", ["sprint", "rotation"])
def test_the_shipped_sprint_and_rotation_are_static_crawls_made_by_the_chain(robot, event):
    """One leg in the air at a time under the sequence rule and the beat motion, penalty
    free in the model, static on the nominal robot's physics (the file's figures, checked
    against a fresh run above); made by the robust search with the graded static rule from
    a crawl template whose parameters were searched on the physics (the provenance)."""
    gait = load_gait(GAITS / f"{event}.yaml", robot)
    assert gait.event == event and gait.name == event
    assert gait.phases.n_groups == 4 and gait.sync == "sequence" and gait.motion == "beat"
    ev = simulate(gait, robot, fitness="grounded")
    assert ev.valid and ev.penalty == 0.0
    phys = gait.evaluation["physics"]
    assert phys["static_ok"] is True and phys["flight"] <= robot.static_bounds.max_flight
    assert phys["outside_support"] <= robot.static_bounds.max_outside_support
    prov = gait.provenance
    assert prov["tool"] == "firmware-tools optimise"
    assert prov["options"]["fitness"] == "robust" and prov["options"]["static"] == "graded"
    assert prov["start"]["file"] == f"{event}-template.yaml"
    template = load_gait(GAITS.parents[1] / "gaits" / "crawl" / f"{event}-template.yaml",
                         robot)
    assert template.provenance["template"] == "crawl"
    assert template.provenance["search"]["tool"] == "benchmarks/crawl_template_search.py"
    assert "robustness" in gait.evaluation  # the re-check on robots it never met
