"""SPEC §6 / §6b: validity, stability penalty, level and slip, sprint and rotation speeds."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from firmware_tools.model import kinematics as kin
from firmware_tools.model.fitness import (
    ground_level,
    ground_slip,
    stability_penalty,
    support_distance,
    swing_foot_below,
)
from firmware_tools.model.gait import make_gait
from firmware_tools.sim.reference import REASON_SWING_BELOW, simulate
from tests.test_sync import STEP, sync_gait

T, F = True, False


def dist(cg, pts):
    """Distance from ``cg`` to the support of the grounded feet ``pts`` (2 to 4 of them)."""
    grounded = np.arange(4) < len(pts)
    xy = np.array(list(pts) + [(9.0, 9.0)] * (4 - len(pts)))  # feet in the air are ignored
    return support_distance(cg[0], cg[1], xy[:, 0], xy[:, 1], grounded)


def test_two_feet_use_the_line_through_them():
    # line y = x; CG at (0.01, -0.01) is 0.02/sqrt(2) away, and the line is infinite:
    assert dist((0.01, -0.01), [(0.1, 0.1), (-0.1, -0.1)]) == pytest.approx(0.02 / math.sqrt(2))
    assert dist((0.5, 0.5), [(0.1, 0.1), (-0.1, -0.1)]) == pytest.approx(0.0, abs=1e-15)


def test_three_feet_inside_and_outside_the_hull():
    tri = [(0.1, 0.1), (0.1, -0.1), (-0.1, 0.1)]
    assert dist((0.02, 0.01), tri) == 0.0
    assert dist((0.0, 0.0), tri) == 0.0  # on the boundary counts as inside
    assert dist((-0.05, -0.05), tri) == pytest.approx(0.1 / math.sqrt(2))
    # collinear feet: the hull is a segment
    assert dist((0.0, 0.03), [(-0.1, 0.0), (0.0, 0.0), (0.1, 0.0)]) == pytest.approx(0.03)
    assert dist((0.14, 0.03), [(-0.1, 0.0), (0.0, 0.0), (0.1, 0.0)]) == pytest.approx(0.05)


def test_four_feet_inside_and_outside_the_hull():
    sq = [(0.1, 0.1), (0.1, -0.1), (-0.1, 0.1), (-0.1, -0.1)]
    assert dist((0.05, 0.02), sq) == 0.0
    assert dist((0.13, 0.0), sq) == pytest.approx(0.03)
    assert dist((0.13, 0.14), sq) == pytest.approx(0.05)


def test_fewer_than_two_feet_is_infinitely_unstable():
    x = np.array([0.1, 0.1, -0.1, -0.1])
    assert support_distance(0, 0, x, x, np.array([T, F, F, F])) == math.inf
    assert support_distance(0, 0, x, x, np.array([F, F, F, F])) == math.inf


def test_penalty_bands(robot):
    dt, d_zs, r_e = robot.dt, robot.d_zs, robot.r_e
    assert stability_penalty(0.0059, d_zs, r_e, dt) == 0.0
    assert stability_penalty(0.006, d_zs, r_e, dt) == 10 * dt
    assert stability_penalty(0.0119, d_zs, r_e, dt) == 10 * dt
    assert stability_penalty(0.012, d_zs, r_e, dt) == 20 * dt
    assert stability_penalty(math.inf, d_zs, r_e, dt) == 20 * dt


def test_validity_rule_unit():
    g = np.array([T, F, F, T])
    # grounded FL at -0.1 and RR at -0.1005: the highest grounded foot is -0.1
    assert swing_foot_below(np.array([-0.1, -0.1015, -0.05, -0.1005]), g, 0.002) == -1
    assert swing_foot_below(np.array([-0.1, -0.1015, -0.05, -0.1005]), g, 0.0) == 1
    assert swing_foot_below(np.array([-0.1, -0.1025, -0.05, -0.1005]), g, 0.002) == 1
    assert swing_foot_below(np.array([-0.1] * 4), np.array([F] * 4), 0.0) == -1


def low_swing_gait(robot, dq2=0.3):
    """The sync gait with B's swing waypoint 2 lowered (q2 larger lowers the foot here)."""
    gait = sync_gait(robot)
    w = gait.waypoints.copy()
    w[[1, 2], 2, 1] += dq2
    return make_gait("low-swing", "sprint", gait.rp, w, robot)


def test_validity_rule_in_the_simulator(robot):
    # B lifts off at n = 1 toward a waypoint whose q2 is 0.3 rad larger; q2 moves
    # STEP per step, so after n steps B's foot is at z(q2 + n STEP) while A's
    # stance feet stay at z(q2). It is invalid at the first n with a drop > z_tol.
    def z(q2):
        return kin.fk([0.0, q2, 1.5], robot)[2]

    n = 1
    while z(0.3) - z(0.3 + n * STEP) <= robot.z_tol:
        n += 1
    assert n == 3  # worked out: 0.8 mm after one 0.015 rad step, 1.6 after two, 2.3 after three
    ev = simulate(low_swing_gait(robot), robot)
    assert not ev.valid and ev.score is None
    assert ev.reason.startswith(REASON_SWING_BELOW) and "FR" in ev.reason
    assert ev.steps == n
    strict = dataclasses.replace(robot, z_tol=0.0)
    ev0 = simulate(low_swing_gait(robot), strict)
    assert not ev0.valid and ev0.steps == 1


def test_dead_gait_is_invalid_after_t_max(robot):
    slow = dataclasses.replace(robot, v_m=0.01, t_max=0.5)
    ev = simulate(sync_gait(robot), slow)
    assert not ev.valid and "t_max" in ev.reason
    assert ev.cycle_time == pytest.approx(0.5)


def test_level_and_slip_units():
    g = np.array([T, T, F, T])
    assert ground_level(np.array([-0.1, -0.103, 0.0, -0.101]), g) == pytest.approx(0.003)
    assert ground_level(np.array([-0.1, -0.103, 0.0, -0.101]), np.array([T, F, F, F])) == 0.0
    ref, tog = np.zeros((4, 4)), np.zeros((4, 4), bool)
    x = np.array([0.0, 0.1, 0.0, 0.0])
    y = np.array([0.0, 0.0, 0.1, 0.2])
    g2 = np.array([T, T, F, F])
    assert ground_slip(x, y, g2, ref, tog) == 0.0  # first check takes the reference
    x2 = x.copy()
    x2[1] = 0.104
    assert ground_slip(x2, y, g2, ref, tog) == pytest.approx(0.004)
    # a break in contact resets the pair's reference
    ground_slip(x2, y, np.array([T, F, F, F]), ref, tog)
    assert ground_slip(x, y, g2, ref, tog) == 0.0
    assert ground_slip(x2, y, g2, ref, tog) == pytest.approx(0.004)


def test_sprint_speed_known_by_hand(robot, trot_sprint):
    # Every stance foot moves straight back by the stride (0.018 m, the sprint trot's):
    # D_A = D_B = stride.
    stride = trot_sprint.provenance["stride"]
    assert stride == pytest.approx(0.018)
    ev = simulate(trot_sprint, robot, fitness="report")
    assert ev.valid
    assert ev.speed == pytest.approx(2 * stride / ev.cycle_time, rel=1e-9)
    assert ev.score == pytest.approx(ev.speed - ev.stability_penalty)
    # Played backwards the stance pushes forward: the same speed, negative.
    back = trot_sprint.waypoints.copy()
    back[:, :5] = back[:, 4::-1]
    ev_back = simulate(trot_sprint.with_waypoints(back), robot, fitness="report")
    assert ev_back.speed < 0


def test_rotation_speed_known_by_hand(robot, trot_rotation):
    # Each stance foot runs an arc of 0.02 m about O at the neutral radius R.
    c = 0.08 / math.sqrt(2)
    radius = math.hypot(0.1 + c, 0.06 + c)
    ev = simulate(trot_rotation, robot)
    assert ev.valid
    assert ev.speed == pytest.approx(2 * (0.02 / radius) / ev.cycle_time, rel=1e-9)
    assert ev.speed > 0  # counter-clockwise seen from above


def test_grounded_fitness_subtracts_its_penalty(robot):
    ev = simulate(sync_gait(robot), robot, fitness="grounded")
    rep = simulate(sync_gait(robot), robot, fitness="report")
    assert rep.score == pytest.approx(rep.speed - rep.stability_penalty)
    assert ev.score == pytest.approx(rep.score - ev.ground_penalty)
    steps_over = ev.ground_penalty / (20 * robot.dt)
    assert steps_over == pytest.approx(round(steps_over))
