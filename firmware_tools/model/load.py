"""The stance legs' load as joint torque: the feed-forward of the servos' law.

A servo under the MIT law ``tau = kp (q* - q) + kd (dq* - dq) + tau_ff`` that carries
part of the robot's weight with ``tau_ff = 0`` sits below its setpoint by load / kp: at
the default ``run_kp`` 20 N·m/rad a stance knee carrying a quarter to a half of the
robot droops 0.02-0.04 rad, the size of the runtime's reach tolerance (0.03 rad), so
on a robot with a little less gain or torque the leg never "reaches" its waypoint and
the supervisor ends the run (docs/RESULTS.md, 2026-12-13). The fix every legged
controller uses is to feed the expected load forward as torque; this module computes
it from what the robot knows (its description, the gait engine's support state and the
joint setpoints), with the same arithmetic for the runtime, which calls it in Python,
and the fast physics evaluator, which compiles it (``jitable``).

The weight splits over the grounded feet so that their vertical forces carry it and
balance its moment about the centre of gravity (SPEC §3's ``OG``): one foot takes it
all; two take it by where the CG's ground projection falls on the segment between them
(clamped to the segment); three or four take the least-squares (smallest) forces that
balance it, clamped at zero and rescaled when the CG lies outside their polygon. A foot
pushed up by ``f`` needs ``tau = -J^T (0, 0, f)`` at its joints, with the leg's forward
model of SPEC §2: ``tau1 = 0``, ``tau2 = f (l2 cos q2 + l3 cos(q2+q3))``,
``tau3 = f l3 cos(q2+q3)``. The body is taken level; a swinging leg gets nothing (its own
weight is small: a motor at the knee).
"""

from __future__ import annotations

import math

import numpy as np

from firmware_tools.model.fitness import grounded_pair
from firmware_tools.model.jit import jitable
from firmware_tools.model.kinematics import feet_and_cg, frame_arrays
from firmware_tools.model.robot import RobotDescription

GRAVITY = 9.81  # m/s²


@jitable
def support_shares(fx: np.ndarray, fy: np.ndarray, cx: float, cy: float,
                   stance: np.ndarray, share: np.ndarray) -> None:
    """The fraction of the weight each foot carries (into ``share``, (4,), summing to 1
    over the stance feet; all zero when none is down)."""
    n = 0
    for leg in range(4):
        share[leg] = 0.0
        if stance[leg]:
            n += 1
    if n == 0:
        return
    if n == 1:
        for leg in range(4):
            if stance[leg]:
                share[leg] = 1.0
        return
    if n == 2:
        a, b = grounded_pair(stance)
        dx, dy = fx[b] - fx[a], fy[b] - fy[a]
        ll = dx * dx + dy * dy
        t = 0.5 if ll <= 0.0 else ((cx - fx[a]) * dx + (cy - fy[a]) * dy) / ll
        t = min(1.0, max(0.0, t))
        share[a] = 1.0 - t
        share[b] = t
        return
    # Three or four: the smallest forces f with sum f = 1 and sum f (p - c) = 0, i.e.
    # f = A^T (A A^T)^-1 (1, 0, 0) with A's columns (1, x - cx, y - cy) per stance foot.
    m00 = 0.0
    m01 = 0.0
    m02 = 0.0
    m11 = 0.0
    m12 = 0.0
    m22 = 0.0
    for leg in range(4):
        if stance[leg]:
            x, y = fx[leg] - cx, fy[leg] - cy
            m00 += 1.0
            m01 += x
            m02 += y
            m11 += x * x
            m12 += x * y
            m22 += y * y
    # (M^-1)'s first column by cofactors (M is symmetric).
    c00 = m11 * m22 - m12 * m12
    c10 = m02 * m12 - m01 * m22
    c20 = m01 * m12 - m02 * m11
    det = m00 * c00 + m01 * c10 + m02 * c20
    total = 0.0
    for leg in range(4):
        if stance[leg]:
            if abs(det) < 1e-18:
                f = 1.0 / n
            else:
                f = (c00 + (fx[leg] - cx) * c10 + (fy[leg] - cy) * c20) / det
            f = max(0.0, f)
            share[leg] = f
            total += f
    if total <= 0.0:
        for leg in range(4):
            share[leg] = 1.0 / n if stance[leg] else 0.0
        return
    for leg in range(4):
        share[leg] /= total


@jitable
def stance_torques(q: np.ndarray, stance: np.ndarray, l1: float, l2: float, l3: float,
                   mounts: np.ndarray, cpsi: np.ndarray, spsi: np.ndarray,
                   mass_ratio: float, load: float, fx: np.ndarray, fy: np.ndarray,
                   fz: np.ndarray, share: np.ndarray, out: np.ndarray) -> None:
    """The joint torques (N·m, into ``out`` (4, 3)) that carry ``load`` newtons on the
    ``stance`` feet at joint setpoints ``q`` (4, 3); scratch ``fx, fy, fz, share`` (4,)."""
    cx, cy, _ = feet_and_cg(q, l1, l2, l3, mounts, cpsi, spsi, mass_ratio, fx, fy, fz)
    support_shares(fx, fy, cx, cy, stance, share)
    for leg in range(4):
        f = load * share[leg]
        q23 = q[leg, 1] + q[leg, 2]
        out[leg, 0] = 0.0
        out[leg, 1] = f * (l2 * math.cos(q[leg, 1]) + l3 * math.cos(q23))
        out[leg, 2] = f * (l3 * math.cos(q23))


def robot_load(robot: RobotDescription) -> float:
    """The weight the stance feet carry (N), times the actuator's ``stance_feedforward``:
    the body, the 12 motors and the links' masses when the description gives them."""
    mass = robot.m_body + 12 * robot.m_motor + 4 * robot.links.per_leg
    return float(robot.actuator.stance_feedforward) * mass * GRAVITY


def load_params(robot: RobotDescription) -> np.ndarray:
    """``[l1, l2, l3, mass_ratio, load]``: what the compiled evaluator passes per run."""
    mass_ratio = robot.m_motor / (12 * robot.m_motor + robot.m_body)
    return np.array([robot.l1, robot.l2, robot.l3, mass_ratio, robot_load(robot)])


class StanceFeedForward:
    """:func:`stance_torques` for one robot, with its arrays made once (the runtime)."""

    def __init__(self, robot: RobotDescription) -> None:
        self.mounts, self.cpsi, self.spsi = frame_arrays(robot)
        self.l1, self.l2, self.l3, self.mass_ratio, self.load = (float(v) for v in
                                                                 load_params(robot))
        self._scratch = [np.zeros(4) for _ in range(4)]

    def __call__(self, q: np.ndarray, stance: np.ndarray) -> np.ndarray:
        """Joint torques (4, 3) for setpoints ``q`` (4, 3) with ``stance`` (4,) feet down."""
        out = np.zeros((4, 3))
        if self.load == 0.0:
            return out
        fx, fy, fz, share = self._scratch
        stance_torques(np.asarray(q, dtype=float), np.asarray(stance, dtype=np.bool_),
                       self.l1, self.l2, self.l3, self.mounts, self.cpsi, self.spsi,
                       self.mass_ratio, self.load, fx, fy, fz, share, out)
        return out
