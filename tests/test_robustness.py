"""Plausible robots (physics/perturb.py) and the robustness report (physics/robustness.py)."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import yaml

from firmware_tools.model.robot import DEFAULT_ROBOT_PATH, robot_from_dict
from firmware_tools.physics.perturb import (
    DEFAULT_RANGES,
    NOMINAL,
    Perturbation,
    fixed_set,
    random_robot,
    random_set,
    ranges_from,
)

pytest.importorskip("mujoco")


def test_random_robots_are_seeded_per_index_and_within_their_ranges(robot):
    a = random_set(robot, 5, seed=3)
    assert a == random_set(robot, 5, seed=3)  # common random numbers: the same robots
    assert random_robot(DEFAULT_RANGES, 3, 4) == a[4]  # robot i does not depend on n
    assert len({p for p in a}) == 5 and a != random_set(robot, 5, seed=4)
    for p in a:
        for key in ("friction", "body_mass", "motor_mass", "kp", "kd", "torque"):
            lo, hi = DEFAULT_RANGES[key]
            assert lo <= getattr(p, key) <= hi, key
        assert all(abs(c) <= DEFAULT_RANGES["calibration"][1] for c in p.calibration)
        assert p.latency in (0, 1) and p.timestep in DEFAULT_RANGES["timestep"]


def test_randomise_section_overrides_and_is_checked():
    data = copy.deepcopy(yaml.safe_load(DEFAULT_ROBOT_PATH.read_text()))
    data["randomise"] = {"friction": [0.9, 1.1], "timestep": [0.001]}
    r = robot_from_dict(data, DEFAULT_ROBOT_PATH)
    rng = ranges_from(r)
    assert rng["friction"] == [0.9, 1.1] and rng["kp"] == DEFAULT_RANGES["kp"]
    data["randomise"] = {"friction": [1.2, 0.8]}
    with pytest.raises(Exception, match="randomise.friction: needs low <= high"):
        ranges_from(robot_from_dict(data, DEFAULT_ROBOT_PATH))
    data["randomise"] = {"wind": [0, 1]}
    with pytest.raises(Exception, match="randomise.wind: unknown key"):
        ranges_from(robot_from_dict(data, DEFAULT_ROBOT_PATH))


def test_command_latency_and_gain_scale_reach_the_physics(robot):
    from firmware_tools.physics.bus import PhysicsBus
    from firmware_tools.physics.model import PhysicsModel

    pm = PhysicsModel(robot)
    bus = PhysicsBus(pm, pm.data(), 200.0, kp_scale=0.5, latency=1)
    bus.enter_motor_mode()
    bus.send(np.full(12, 0.3), 0.0, 20.0, 0.5)  # on its way: nothing applied yet
    assert np.all(pm.model.actuator_biasprm[pm.act, 1] == 0.0)
    bus.send(np.full(12, 0.1), 0.0, 20.0, 0.5)  # the first command arrives
    np.testing.assert_array_equal(pm.model.actuator_biasprm[pm.act, 1], -10.0)  # 20 x 0.5
    np.testing.assert_allclose(bus.d.ctrl[pm.act], 10.0 * 0.3, rtol=1e-12)  # kp q*


def test_nominal_perturbation_is_the_plain_check(robot, trot_sprint):
    from firmware_tools.physics.check import physics_check

    plain = physics_check(trot_sprint, robot, cycles=2).to_dict()
    assert physics_check(trot_sprint, robot, cycles=2, perturbation=NOMINAL).to_dict() == plain
    off = physics_check(trot_sprint, robot, cycles=2,
                        perturbation=Perturbation("cal", calibration=(0.02,) * 12)).to_dict()
    assert off != plain  # a calibration error changes what the robot does


def test_report_counts_match_its_runs(robot, trot_rotation):
    from firmware_tools.physics.robustness import real_speed, robustness, succeeded

    calls = []
    rep = robustness(trot_rotation, robot, cycles=2, random=3, seed=5, tiny=2, long_cycles=3,
                     progress=lambda done, total: calls.append((done, total)))
    d = rep.to_dict()
    assert d["fixed"]["runs"] == len(fixed_set()) and d["random"]["runs"] == 3
    assert d["tiny"]["runs"] == 2 and d["long"]["cycles"] == 3
    assert calls[-1][0] == calls[-1][1] == len(fixed_set()) + 3 + 2 + 1
    # the figures, computed again from the runs themselves
    runs = [r for _, r in rep.runs["random"]]
    # (a run that breaks the static-walking rule, SPEC §6c, fails and makes no speed)
    ok70 = [(not r.fell) and r.reason is None and r.static_ok and r.ratio >= 0.7
            for r in runs]
    assert d["random"]["success_70"] == pytest.approx(sum(ok70) / 3)
    assert [succeeded(r, 0.7) for r in runs] == ok70
    assert d["random"]["static_failures"] == sum(not r.static_ok for r in runs)
    # issue 13's success, beside it: the same without the static rule
    dyn70 = [(not r.fell) and r.reason is None and r.ratio >= 0.7 for r in runs]
    assert d["random"]["dynamic_success_70"] == pytest.approx(sum(dyn70) / 3)
    speeds = sorted(0.0 if (r.fell or r.reason or not r.static_ok) else r.speed for r in runs)
    assert d["random"]["speed_quantiles"]["p50"] == pytest.approx(speeds[1])
    assert [real_speed(r) for r in runs] == [
        0.0 if (r.fell or r.reason or not r.static_ok) else r.speed for r in runs]
    assert math.isfinite(d["fixed"]["speed_quantiles"]["p90"])
    assert "robustness of 'trot-rotation'" in rep.format()


def test_robust_fitness_is_the_low_quantile_over_the_same_robots(robot, trot_rotation):
    from firmware_tools.optimise.driver import PHYSICS_PENALTY_WEIGHT, RobustOptions, scorer
    from firmware_tools.physics.check import physics_check
    from firmware_tools.physics.robustness import real_speed
    from firmware_tools.sim.reference import simulate

    opts = RobustOptions(robots=3, quantile=0.2, seed=9)
    score = scorer(trot_rotation.rp, robot, "rotation", "robust", workers=1,
                   template=trot_rotation, physics_cycles=2, robust=opts)
    w = trot_rotation.waypoints
    bad = w.copy()
    bad[[1, 2], 2:, 1] = 1.5  # B's swing far below the stance feet: invalid in the model
    got = score(np.stack([w, bad]))
    speeds = [real_speed(physics_check(trot_rotation, robot, cycles=2, perturbation=p))
              for p in random_set(robot, 3, 9)]
    ev = simulate(trot_rotation, robot, fitness="grounded")
    want = float(np.quantile(speeds, 0.2)) - PHYSICS_PENALTY_WEIGHT * (ev.speed - ev.score)
    assert got[0] == pytest.approx(want, abs=1e-12)
    assert got[1] == -np.inf


def test_robust_fitness_with_a_success_bar_grades_the_slow_robots(robot, trot_rotation):
    """``--success-bar``: a draw under the bar (of the model's steady speed) keeps its
    speed times (ratio / bar)^4, a draw over it its speed; checked against runs made here,
    with a bar between the draws' ratios so both cases occur."""
    from firmware_tools.optimise.driver import PHYSICS_PENALTY_WEIGHT, RobustOptions, scorer
    from firmware_tools.physics.check import physics_check
    from firmware_tools.sim.reference import simulate

    runs = [physics_check(trot_rotation, robot, cycles=2, perturbation=p)
            for p in random_set(robot, 3, 9)]
    ratios = sorted(r.ratio for r in runs)
    assert ratios[0] < ratios[-1]
    bar = (ratios[0] + ratios[-1]) / 2  # one draw under it at least, one over
    opts = RobustOptions(robots=3, quantile=0.5, seed=9, static="ignore", bar=bar)
    score = scorer(trot_rotation.rp, robot, "rotation", "robust", workers=1,
                   template=trot_rotation, physics_cycles=2, robust=opts)
    got = score(trot_rotation.waypoints[None])
    speeds = []
    for r in runs:
        v = 0.0 if (r.fell or r.reason) else r.speed
        speeds.append(v if r.ratio >= bar else v * (r.ratio / bar) ** 4)
    ev = simulate(trot_rotation, robot, fitness="grounded")
    want = float(np.quantile(speeds, 0.5)) - PHYSICS_PENALTY_WEIGHT * (ev.speed - ev.score)
    assert got[0] == pytest.approx(want, abs=1e-12)
    plain = scorer(trot_rotation.rp, robot, "rotation", "robust", workers=1,
                   template=trot_rotation, physics_cycles=2,
                   robust=RobustOptions(robots=3, quantile=0.5, seed=9, static="ignore"))
    assert got[0] <= plain(trot_rotation.waypoints[None])[0]


@pytest.mark.parametrize("static", ["graded", "ignore"])
def test_robust_fitness_scores_a_static_failure_as_asked(robot, trot_rotation, static):
    """``--static graded``: a draw that only breaks the static-walking rule keeps its speed
    times (bound / figure)² per figure over its bound; ``ignore``: its whole speed; the
    scores against runs made here (every random robot breaks the rule on this trot)."""
    import math

    from firmware_tools.optimise.driver import PHYSICS_PENALTY_WEIGHT, RobustOptions, scorer
    from firmware_tools.physics.check import physics_check
    from firmware_tools.sim.reference import simulate

    opts = RobustOptions(robots=3, quantile=0.5, seed=9, static=static)
    score = scorer(trot_rotation.rp, robot, "rotation", "robust", workers=1,
                   template=trot_rotation, physics_cycles=2, robust=opts)
    got = score(trot_rotation.waypoints[None])
    runs = [physics_check(trot_rotation, robot, cycles=2, perturbation=p)
            for p in random_set(robot, 3, 9)]
    assert any(not r.static_ok for r in runs)  # the case this is about
    b = robot.static_bounds
    speeds = []
    for r in runs:
        v = 0.0 if (r.fell or r.reason) else r.speed
        if static == "graded" and v:
            for figure, bound in ((r.flight, b.max_flight),
                                  (r.outside_support, b.max_outside_support)):
                if math.isfinite(figure) and figure > bound:
                    v *= (bound / figure) ** 2
        speeds.append(v)
    ev = simulate(trot_rotation, robot, fitness="grounded")
    want = float(np.quantile(speeds, 0.5)) - PHYSICS_PENALTY_WEIGHT * (ev.speed - ev.score)
    assert got[0] == pytest.approx(want, abs=1e-12)
    assert got[0] > 0.0


def test_optimise_with_the_robust_fitness_writes_its_options(tmp_path):
    import subprocess
    import sys

    from tests.conftest import REPO_ROOT

    out = tmp_path / "r.yaml"
    res = subprocess.run([sys.executable, "-m", "firmware_tools", "optimise", "--event",
                          "rotation", "--fitness", "robust", "--robots", "2", "--physics-cycles",
                          "2", "--budget", "12", "--population", "6", "--symmetric",
                          "--recheck", "0", "--out", str(out), "--quiet", "--workers", "1"],
                         capture_output=True, text=True, cwd=REPO_ROOT, timeout=600)
    assert res.returncode == 0, res.stderr
    data = yaml.safe_load(out.read_text())
    assert data["provenance"]["options"]["fitness"] == "robust"
    assert data["provenance"]["options"]["robots"] == 2
    assert "physics" in data["evaluation"]
