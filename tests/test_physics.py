"""The MuJoCo physics check: the model's geometry is the FK; falls are seen; deterministic."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("mujoco")

from firmware_tools.model import kinematics  # noqa: E402
from firmware_tools.model.gait import load_gait  # noqa: E402
from firmware_tools.model.robot import robot_from_dict  # noqa: E402
from firmware_tools.physics.check import physics_check  # noqa: E402
from firmware_tools.physics.model import PhysicsModel  # noqa: E402


def test_model_geometry_is_the_fk(robot):
    pm = PhysicsModel(robot)
    rng = np.random.default_rng(0)
    for _ in range(300):
        q = rng.uniform(robot.q_min_array, robot.q_max_array, size=(4, 3))
        np.testing.assert_allclose(pm.feet_in_body(q), kinematics.feet(q, robot), atol=1e-9,
                                   rtol=0)
    m = pm.model
    assert m.body_mass.sum() == pytest.approx(robot.m_body + 12 * robot.m_motor
                                              + 4 * robot.links.per_leg)
    for j, name in enumerate(("FL_q1", "FL_q2", "FL_q3")):
        assert tuple(m.joint(name).range) == (robot.q_min[j], robot.q_max[j])
    assert m.geom("RR_foot").size[0] == robot.r_e


def test_a_gait_that_tips_the_body_is_a_fall(robot, trot_sprint):
    w = trot_sprint.waypoints.copy()
    w[[1, 3]] = (0.0, -1.2, 0.2)  # the right legs folded up over the body: no support there
    res = physics_check(trot_sprint.with_waypoints(w), robot, cycles=4)
    assert res.fell and res.reason


def test_the_trot_stands_and_walks_forward(robot, trot_sprint):
    res = physics_check(trot_sprint, robot, cycles=6)
    assert not res.fell and res.distance > 0.05 and 0 < res.ratio < 1.5
    assert res.max_roll < 0.3 and res.max_pitch < 0.3


def test_physics_check_is_deterministic(robot, trot_rotation):
    a = physics_check(trot_rotation, robot, cycles=3).to_dict()
    b = physics_check(trot_rotation, robot, cycles=3).to_dict()
    assert a == b and a["yaw"] > 0


def test_physics_fitness_is_the_model_speed_the_physics_confirms(robot, trot_rotation):
    from firmware_tools.optimise.driver import PHYSICS_PENALTY_WEIGHT, scorer
    from firmware_tools.physics.check import PHYSICS_RATIO
    from firmware_tools.sim.reference import simulate

    w = trot_rotation.waypoints
    score = scorer(trot_rotation.rp, robot, "rotation", "physics", workers=1,
                   template=trot_rotation, physics_cycles=3)
    got = score(np.stack([w, w]))
    ev = simulate(trot_rotation, robot, fitness="grounded")
    phys = physics_check(trot_rotation, robot, cycles=3)
    # a run that breaks the static-walking rule (SPEC §6c) confirms no speed at all
    v_phys = phys.speed if phys.static_ok else 0.0
    want = (min(ev.speed, v_phys / PHYSICS_RATIO)
            - PHYSICS_PENALTY_WEIGHT * (ev.speed - ev.score))
    assert got[0] == got[1] == pytest.approx(want, abs=1e-12)
    # the same under bounds the run meets: the speed the physics measured
    data = yaml.safe_load(robot.source.read_text())
    data["physics"] = {"max_flight": 1.0, "max_outside_support": 1.0}
    lax = robot_from_dict(data, robot.source)
    got = scorer(trot_rotation.rp, lax, "rotation", "physics", workers=1,
                 template=trot_rotation, physics_cycles=3)(w[None])
    want = (min(ev.speed, phys.speed / PHYSICS_RATIO)
            - PHYSICS_PENALTY_WEIGHT * (ev.speed - ev.score))
    assert got[0] == pytest.approx(want, abs=1e-12) and phys.speed > 0
    # A gait the model rates highly (valid, no penalty, 0.60 m/s: six times the trot) that
    # falls in the physics: the grounded-fitness optimum (CMA-ES, 150,000 evaluations, seed
    # 0; as shipped before the physics check, remade for v_m 3). It scores -inf.
    kinematic = load_gait(Path(__file__).parent / "data" / "kinematic-sprint.yaml", robot)
    assert simulate(kinematic, robot, fitness="grounded").score > 0.5
    fall = scorer(kinematic.rp, robot, "sprint", "physics", workers=1, template=kinematic,
                   physics_cycles=6, sync=kinematic.sync)
    assert fall(kinematic.waypoints[None])[0] == -np.inf
