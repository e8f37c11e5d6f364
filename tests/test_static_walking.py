"""Static walking on the physics (issue 18): loaded feet, the CG over their support, the rule.

The support distance is checked against an independent computation (a hull by Andrew's
monotone chain, distances to its edges sampled densely); the sampler on a robot standing
on four feet and on the shipped sprint, which flies; the rule in the robot file, the
physics and robust fitnesses and the robustness report.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
import yaml

from firmware_tools.io.errors import FileFormatError
from firmware_tools.model.robot import StaticBounds
from firmware_tools.physics.support import (
    LOAD_FRACTION,
    new_support,
    static_verdict,
    support_distance,
    support_fields,
    support_update,
)
from tests.conftest import GAITS, robot_with

# ------------------------------------------------------------- the support distance

SQUARE_X = np.array([0.05, 0.05, -0.05, -0.05])  # FL, FR, RL, RR at (±5, ±3) cm
SQUARE_Y = np.array([0.03, -0.03, 0.03, -0.03])
ALL = np.ones(4, dtype=bool)


@pytest.mark.parametrize("point, loaded, want", [
    ((0.0, 0.0), ALL, -0.03),  # inside: minus the distance to the nearest edge (y = ±3 cm)
    ((0.04, 0.0), ALL, -0.01),  # nearer the front edge
    ((0.08, 0.0), ALL, 0.03),  # outside in front
    ((0.08, 0.07), ALL, 0.05),  # outside beyond a corner: 3-4-5
    ((0.05, 0.0), ALL, 0.0),  # on an edge
    ((0.0, 0.0), [True, False, False, True], 0.0),  # on the diagonal FL-RR
    ((0.0, 0.01), [True, False, False, True], 0.01 * 0.05 / math.hypot(0.05, 0.03)),
    ((0.08, 0.03), [True, True, False, False], 0.03),  # beyond the segment's end FL
    ((0.0, 0.0), [False, True, True, False], 0.0),  # the other diagonal
    ((0.02, 0.07), [True, False, False, False], 0.05),  # one foot: the distance to it
    ((0.05, 0.03), [True, False, False, False], 0.0),
    ((0.0, 0.0), [False, False, False, False], math.inf),  # none: no support at all
    ((0.0, -0.02), [True, True, True, False], None),  # outside the triangle FL FR RL
])
def test_support_distance_of_hand_made_feet(point, loaded, want):
    loaded = np.asarray(loaded, dtype=bool)
    got = support_distance(point[0], point[1], SQUARE_X, SQUARE_Y, loaded)
    if want is None:
        want = _independent(point, SQUARE_X[loaded], SQUARE_Y[loaded])
    if math.isinf(want):
        assert math.isinf(got) and got > 0
    else:
        assert got == pytest.approx(want, abs=1e-12)


def test_the_triangle_case_is_signed():
    # FL FR RL: the hypotenuse FR-RL runs through the origin (y = -0.6 x). A point 1 cm
    # above the origin is inside, its distance to the hypotenuse negative; 1 cm below,
    # outside, the same distance positive.
    tri = np.array([True, True, True, False])
    d = 0.01 / math.sqrt(1 + 0.6**2)
    assert support_distance(0.0, 0.01, SQUARE_X, SQUARE_Y, tri) == pytest.approx(-d, abs=1e-12)
    assert support_distance(0.0, -0.01, SQUARE_X, SQUARE_Y, tri) == pytest.approx(d, abs=1e-12)
    # on an inner diagonal of four feet (FL-RR through the centre) is still inside
    assert support_distance(0.0, 0.0, SQUARE_X, SQUARE_Y, ALL) == pytest.approx(-0.03)


def _hull(points: np.ndarray) -> np.ndarray:
    """Andrew's monotone chain: the convex hull's corners, counter-clockwise."""
    pts = sorted(map(tuple, points))
    if len(pts) <= 2:
        return np.array(pts)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    lower: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def _independent(point, x, y) -> float:
    """The signed distance by other means: the hull's boundary sampled every 1e-6 m or
    finer; negative when the point is left of every counter-clockwise edge."""
    p = np.asarray(point, dtype=float)
    pts = np.column_stack([x, y])
    if len(pts) == 0:
        return math.inf
    hull = _hull(pts)
    if len(hull) == 1:
        return float(np.hypot(*(p - hull[0])))
    edges = [(hull[i], hull[(i + 1) % len(hull)]) for i in range(len(hull))]
    if len(hull) == 2:
        edges = edges[:1]
    t = np.linspace(0.0, 1.0, 200_001)[:, None]
    dist = min(float(np.hypot(*(a + t * (b - a) - p).T).min()) for a, b in edges)
    inside = len(hull) >= 3 and all(
        (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) > 0 for a, b in edges)
    return -dist if inside else dist


def test_support_distance_against_an_independent_hull_on_random_feet():
    rng = np.random.default_rng(18)
    for _ in range(300):
        x, y = rng.uniform(-0.1, 0.1, 4), rng.uniform(-0.1, 0.1, 4)
        loaded = rng.random(4) < 0.6
        px, py = rng.uniform(-0.12, 0.12, 2)
        got = support_distance(px, py, x, y, loaded)
        want = _independent((px, py), x[loaded], y[loaded])
        if math.isinf(want):
            assert math.isinf(got)
        else:  # the sampled boundary is at most ~1e-6 m off
            assert got == pytest.approx(want, abs=2e-6), (x, y, loaded, px, py)


def test_the_compiled_update_is_the_python_one():
    from firmware_tools.physics.fast import _support_update

    rng = np.random.default_rng(3)
    feet = np.array([1, 3, 5, 7])
    s_py, last_py = new_support()
    s_nb, last_nb = new_support()
    for _ in range(200):
        site = rng.uniform(-0.1, 0.1, (9, 3))
        com = rng.uniform(-0.05, 0.05, 3)
        forces = rng.uniform(0.0, 0.6, 4)
        support_update(s_py, last_py, forces, site, feet, com, 0.2, 0.006, True)
        _support_update(s_nb, last_nb, forces, site, feet, com, 0.2, 0.006, True)
        assert np.array_equal(last_py, last_nb)
    assert np.array_equal(s_py, s_nb)
    f = support_fields(s_py, 0.005)
    assert sum(f[f"loaded_{k}"] for k in range(5)) == pytest.approx(1.0, abs=1e-12)
    assert f["flight"] == f["loaded_0"] > 0 and f["longest_flight"] >= 0.005


def test_counts_and_the_longest_flight():
    s, last = new_support()
    site = np.array([[0.05, 0.03, 0.0], [0.05, -0.03, 0.0], [-0.05, 0.03, 0.0],
                     [-0.05, -0.03, 0.0]])
    feet = np.arange(4)
    com = np.zeros(3)
    down, up = np.full(4, 4.0), np.zeros(4)
    # 4 down, 3 up (flight), 1 down, 2 up, two feet on a diagonal, one foot
    for f in (down, up, up, up, down, up, up, np.array([4.0, 0, 0, 4.0]),
              np.array([4.0, 0, 0, 0])):
        support_update(s, last, f, site, feet, com, 0.2, 0.006, True)
    support_update(s, last, up, site, feet, com, 0.2, 0.006, False)  # not counted
    got = support_fields(s, 0.005)
    assert got["loaded_0"] == pytest.approx(5 / 9) and got["loaded_4"] == pytest.approx(2 / 9)
    assert got["loaded_2"] == got["loaded_1"] == pytest.approx(1 / 9)
    assert got["longest_flight"] == pytest.approx(3 * 0.005)
    # outside: the five flight ticks and the one-foot tick (CG 5.8 cm from FL)
    assert got["outside_support"] == pytest.approx(6 / 9)
    assert all(math.isnan(v) for v in support_fields(new_support()[0], 0.005).values())


def test_the_verdict_names_the_bound_and_the_figure():
    ok, why = static_verdict(0.01, 0.04, 0.02, 0.05)
    assert ok and why is None
    ok, why = static_verdict(0.271, 0.04, 0.02, 0.05)
    assert not ok and why == ("no foot loaded 27.1% of the gait's ticks, above "
                              "physics.max_flight 2.0%")
    ok, why = static_verdict(0.0, 0.12, 0.02, 0.05)
    assert not ok and "physics.max_outside_support 5.0%" in why and "12.0%" in why
    assert static_verdict(math.nan, math.nan, 0.02, 0.05) == (True, None)


# ------------------------------------------------------------------ on the physics

pytest.importorskip("mujoco")


def _standing(gait):
    """``gait`` with every waypoint its start pose: the engine runs, nothing moves."""
    from firmware_tools.model.engine import GaitEngine

    start = gait.waypoints[np.arange(4), GaitEngine(gait.rp, gait.sync).start_indices()]
    w = np.repeat(start[:, None, :], gait.waypoints.shape[1], axis=1)
    return gait.with_waypoints(w, name="standing")


def without_feedforward():
    """The default robot with no stance feed-forward: a standing "gait" keeps its four
    feet down while the engine believes a group in the air, whose share the feed-forward
    would shift onto the other two (model/load.py)."""
    return robot_with(actuator={"stance_feedforward": 0.0})


def test_a_standing_robot_has_four_feet_loaded_and_the_cg_inside(robot, trot_sprint):
    from firmware_tools.physics.check import physics_run
    from firmware_tools.physics.fast import fast_check

    robot = without_feedforward()
    stand = _standing(trot_sprint)
    res, summary = physics_run(stand, robot, cycles=20)
    assert summary.exit_code == 0 and not res.fell
    assert res.loaded_4 == 1.0 and res.flight == 0.0 and res.longest_flight == 0.0
    assert res.outside_support == 0.0 and res.static_ok and res.static_reason is None
    lean = fast_check(stand, robot, cycles=20, feasibility=False)
    assert lean.loaded_4 == 1.0 and lean.static_ok  # measured without the feasibility too


def test_a_standing_robots_cg_is_inside_by_the_feet_geometry(robot, trot_sprint):
    """The sampler's distance while standing: minus the CG's distance to the nearest edge
    of the four feet's rectangle, computed here from MuJoCo's feet and CG directly."""
    from firmware_tools.physics.check import start_state
    from firmware_tools.physics.model import PhysicsModel
    from firmware_tools.physics.support import L_DIST, SupportSampler

    pm = PhysicsModel(robot)
    stand = _standing(trot_sprint)
    d, _ = start_state(pm, stand)
    q0 = d.qpos[pm.qpos_adr].copy()
    d.ctrl[pm.act] = robot.actuator.run_kp * q0  # the MIT law holding the start pose
    for _ in range(400):
        pm.mujoco.mj_step(pm.model, d)
    sampler = SupportSampler(pm, d)
    sampler.sample()
    weight = float(pm.model.body_mass.sum()) * 9.81
    assert sampler.threshold == pytest.approx(LOAD_FRACTION * weight / 4)
    assert sampler.loaded.all()
    np.testing.assert_allclose(sampler.forces.sum(), weight, rtol=0.01)
    feet = d.site_xpos[pm.foot_sites][:, :2]
    cg = d.subtree_com[0][:2]
    want = _independent(cg, feet[:, 0], feet[:, 1])
    assert want < -0.02  # well inside
    assert sampler.last[L_DIST] == pytest.approx(want, abs=2e-6)


def test_the_shipped_sprint_flies_and_fails_the_rule(robot):
    from firmware_tools.model.gait import load_gait
    from firmware_tools.physics.check import physics_score
    from firmware_tools.physics.fast import fast_check

    sprint = load_gait(GAITS / "sprint-dynamic.yaml", robot)
    res = fast_check(sprint, robot, cycles=6, feasibility=False)
    assert not res.fell and res.reason is None  # it walks ...
    assert res.flight > 0.05 and res.longest_flight >= 0.01  # ... by hopping
    assert not res.static_ok
    assert f"no foot loaded {res.flight:.1%} of the gait's ticks, above physics.max_flight " \
        "2.0%" in res.static_reason
    assert physics_score(res) == 0.0  # the physics fitness's speed: none
    assert "static walking" in res.format_support() and "FAILED" in res.format_support()
    # lax bounds in the robot file let the same run through
    lax = robot_with(physics={"max_flight": 0.5, "max_outside_support": 1.0})
    assert lax.sha256 == robot.sha256  # the bounds judge the physics, not the model
    again = fast_check(sprint, lax, cycles=6, feasibility=False)
    assert again.static_ok and again.flight == res.flight
    assert physics_score(again) == again.speed > 0


@pytest.mark.parametrize("value, words", [
    (-0.1, "physics.max_flight: must be >= 0, got -0.1"),
    (1.5, "physics.max_flight: 1.5 is outside the plausible range [0, 1]"),
    ("lots", "physics.max_flight: must be a number, got text 'lots'"),
    (True, "physics.max_flight: must be a number, got a boolean"),
])
def test_the_bounds_are_read_from_the_robot_file(robot, value, words):
    with pytest.raises(FileFormatError) as exc:
        robot_with(physics={"max_flight": value})
    text = str(exc.value)
    assert words in text and "\n" not in text
    with pytest.raises(FileFormatError, match="physics.max_outside_support"):
        robot_with(physics={"max_outside_support": value})
    with pytest.raises(FileFormatError, match="physics.max_fligth: unknown key"):
        robot_with(physics={"max_fligth": 0.1})
    assert robot.static_bounds == StaticBounds(0.02, 0.05)  # the defaults
    assert robot_with(physics={"max_flight": 0.1}).static_bounds == StaticBounds(0.1, 0.05)


def test_a_bad_bound_is_one_line_from_the_cli(tmp_path):
    from tests.test_cli import cli

    data = yaml.safe_load((GAITS / "robot.yaml").read_text())
    data["physics"] = {"max_outside_support": 2}
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(data))
    res = cli("physics", "trot-sprint", "--robot", str(path), "--cycles", "1")
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1, res.stderr
    assert "physics.max_outside_support: 2" in lines[0] and "Traceback" not in res.stderr


def test_physics_cli_prints_the_contact_fractions_and_the_verdict(capsys):
    from firmware_tools.cli import main

    assert main(["physics", "sprint-dynamic", "--cycles", "2", "--evaluator", "fast"]) == 1
    out = capsys.readouterr().out.splitlines()
    line = next(ln for ln in out if ln.startswith("static walking:"))
    assert "0 / 1 / 2 / 3 / 4 feet loaded" in line and "flight" in line
    assert "FAILED: no foot loaded" in line
    # the verdict, last: the rule fails the run, its measured speed shown beside it
    assert re.fullmatch(r"verdict: FAIL \(exit 1\): not static walking; speed \+0\.\d{4} m/s = "
                        r"\d+% of the model's \(pass >=70%\); flight \d+\.\d% \(pass <=2\.0%\), "
                        r"CG outside the loaded support \d+\.\d% \(pass <=5\.0%\)",
                        out[-1]), out[-1]


# ------------------------------------------------------- the fitnesses and the report

def test_robust_fitness_counts_a_flying_draw_as_zero(robot):
    """The sprint flies on every draw: under the default bounds each draw scores zero
    speed (its score is minus the penalty), under lax bounds its real speed."""
    from firmware_tools.model.gait import load_gait
    from firmware_tools.optimise.driver import PHYSICS_PENALTY_WEIGHT, RobustOptions, scorer
    from firmware_tools.sim.reference import simulate

    sprint = load_gait(GAITS / "sprint-dynamic.yaml", robot)
    opts = RobustOptions(robots=2, quantile=0.5, seed=3)
    ev = simulate(sprint, robot, fitness="grounded")
    penalty = PHYSICS_PENALTY_WEIGHT * (ev.speed - ev.score)
    cand = sprint.waypoints[None]
    strict = scorer(sprint.rp, robot, "sprint", "robust", workers=1, template=sprint,
                    physics_cycles=2, robust=opts)(cand)
    lax_robot = robot_with(physics={"max_flight": 1.0, "max_outside_support": 1.0})
    lax = scorer(sprint.rp, lax_robot, "sprint", "robust", workers=1, template=sprint,
                 physics_cycles=2, robust=opts)(cand)
    assert strict[0] == pytest.approx(-penalty, abs=1e-12)
    assert lax[0] > strict[0] + 0.05  # it does walk, by flying
    phys = scorer(sprint.rp, robot, "sprint", "physics", workers=1, template=sprint,
                  physics_cycles=2)(cand)
    assert phys[0] == pytest.approx(ev.speed - ev.speed - penalty, abs=1e-12)


def _result(**changes):
    from firmware_tools.physics.check import PhysicsResult

    base = dict(gait="g", event="sprint", cycles=20, time=5.0, cycle_time=0.25,
                model_cycle_time=0.25, distance=1.0, drift=0.0, yaw=0.0, speed=0.2,
                model_speed=0.2, ratio=1.0, max_roll=0.0, max_pitch=0.0, max_slip=0.0,
                fell=False, reason=None, loaded_0=0.0, loaded_1=0.0, loaded_2=0.5,
                loaded_3=0.25, loaded_4=0.25, flight=0.0, outside_support=0.01,
                longest_flight=0.0)
    base.update(changes)
    return PhysicsResult(**base)


def test_the_robustness_report_counts_a_static_failure_as_a_failure():
    from firmware_tools.physics.robustness import RobustnessReport, real_speed, succeeded

    good = _result()
    flying = _result(flight=0.3, loaded_0=0.3, loaded_2=0.2, longest_flight=0.04,
                     static_ok=False, static_reason="no foot loaded 30.0% ...")
    assert succeeded(good, 0.7) and not succeeded(flying, 0.7) and not succeeded(flying, 0.5)
    assert real_speed(good) == 0.2 and real_speed(flying) == 0.0
    rep = RobustnessReport("g", "sprint", 20, 1)
    rep.runs["random"] = [("r0", good), ("r1", flying), ("r2", good)]
    rep.runs["long"] = [("nominal", flying)]
    d = rep.to_dict()
    b = d["random"]
    assert b["success_70"] == pytest.approx(2 / 3) and b["static_failures"] == 1
    assert b["falls"] == 0 and b["faults"] == 0  # a static failure is neither
    assert b["flight_median"] == 0.0 and b["outside_support_median"] == 0.01
    assert b["longest_flight"] == 0.04
    assert b["speed_quantiles"]["p10"] == pytest.approx(0.04)  # the flying run is 0
    assert d["long"]["static_ok"] is False and d["long"]["flight"] == 0.3
    text = rep.format()
    assert "static walking: 1 of 3 runs break the rule (without it, success 100% at 70 %); " \
        "flight median 0.0%, CG outside the loaded support median 1.0%" in text
    assert "static walking FAILED: no foot loaded 30.0%" in text


@pytest.mark.parametrize("name", ["sprint", "rotation"])
def test_the_shipped_gaits_walk_statically(robot, name):
    """The shipped sprint and rotation are crawls (issue 24): on the nominal robot they
    meet the static-walking rule over 20 cycles (the hopping gaits, shipped as
    sprint-dynamic and rotation-dynamic, do not: the upload tests)."""
    from firmware_tools.model.gait import load_gait
    from firmware_tools.physics.fast import fast_check

    res = fast_check(load_gait(GAITS / f"{name}.yaml", robot), robot, cycles=20,
                     feasibility=False)
    assert res.static_ok, res.static_reason
