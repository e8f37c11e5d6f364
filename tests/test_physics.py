"""The MuJoCo physics check: the model's geometry is the FK; falls are seen; deterministic."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")

from firmware_tools import kinematics  # noqa: E402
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
    assert m.body_mass.sum() == pytest.approx(robot.m_body + 12 * robot.m_motor)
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
