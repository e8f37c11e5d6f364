"""The constant-speed motor model of SPEC §3 (report §3.1.1), and the beat motion.

Each motor moves at ``v_m`` toward its wanted position and lands on it exactly,
so "reached" is an exact equality. The runtime uses the same model to make the
reference trajectory it streams to the servos.

A gait names its motion (``motion:``, SPEC §3): ``joints``, the report's (each motor on its
own at ``v_m``), or ``beat`` (project rule, for the crawls' beats): the twelve motors move
together along the straight line in joint space to their targets, the farthest at ``v_m``,
so all arrive on the same step. Under ``joints`` a leg whose move is short stops early
while the others go on, so the stance feet's mutual distances change during a beat (up
to 15 mm for the crawl template) and the body rocks off a foot in the physics; along one
line they change only by the line's curvature (docs/DECISIONS.md, "The beat motion").
"""

from __future__ import annotations

import numpy as np

from firmware_tools.model.jit import jitable


def motor_step(q: np.ndarray, target: np.ndarray, max_step: float) -> np.ndarray:
    """One step of every motor toward ``target``; ``max_step = v_m·dt``. Any shape.

    ``q_v`` if ``v_m·dt >= |d|``, else ``q ± v_m·dt`` in the direction of ``d = q_v - q``.
    """
    d = target - q
    return np.where(max_step >= np.abs(d), target, np.where(d > 0, q + max_step, q - max_step))


#: Motions (SPEC §3), by name and by the code the compiled loops take.
MOTION_JOINTS, MOTION_BEAT = 0, 1
MOTIONS: dict[str, int] = {"joints": MOTION_JOINTS, "beat": MOTION_BEAT}
DEFAULT_MOTION = "joints"


def motion_step(q: np.ndarray, target: np.ndarray, max_step: float, motion: int) -> np.ndarray:
    """:func:`motor_step` or the beat motion's step (a new (4, 3) array)."""
    if motion == MOTION_JOINTS:
        return motor_step(q, target, max_step)
    out = np.array(q, dtype=float)
    step_beat(out, np.asarray(target, dtype=float), max_step)
    return out


def reached(q: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Per leg: all three motors exactly on target (the model lands on it).

    ``(..., 4, 3) -> (..., 4)``.
    """
    return np.all(q == target, axis=-1)


def clamp_target(target: np.ndarray, q_min: np.ndarray, q_max: np.ndarray) -> np.ndarray:
    """Targets are clamped to the joint limits when set (SPEC §3)."""
    return np.minimum(np.maximum(target, q_min), q_max)


# ------------------------------------------------ compilable forms (reference and kernel)
# The reference simulator calls these as plain Python; the batched evaluator compiles the
# same source with numba: one motor model, written once.


@jitable
def step_motors(q: np.ndarray, target: np.ndarray, max_step: float) -> None:
    """One SPEC §3 step of the 12 motors, in place on ``q`` (4, 3): land on the target when
    within ``max_step = v_m·dt``, else move ``max_step`` toward it."""
    for leg in range(4):
        for j in range(3):
            d = target[leg, j] - q[leg, j]
            if max_step >= abs(d):
                q[leg, j] = target[leg, j]
            elif d > 0:
                q[leg, j] = q[leg, j] + max_step
            else:
                q[leg, j] = q[leg, j] - max_step


@jitable
def step_beat(q: np.ndarray, target: np.ndarray, max_step: float) -> None:
    """One step of the beat motion, in place on ``q`` (4, 3): every motor moves toward its
    target in proportion to what it has left, the farthest by ``max_step``; all land on
    their targets on the same step."""
    r = 0.0
    for leg in range(4):
        for j in range(3):
            d = abs(target[leg, j] - q[leg, j])
            if d > r:
                r = d
    if max_step >= r:
        for leg in range(4):
            for j in range(3):
                q[leg, j] = target[leg, j]
        return
    f = max_step / r
    for leg in range(4):
        for j in range(3):
            q[leg, j] = q[leg, j] + (target[leg, j] - q[leg, j]) * f


@jitable
def move_motors(q: np.ndarray, target: np.ndarray, max_step: float, motion: int) -> None:
    """One step of the gait's motion: :func:`step_motors` or :func:`step_beat`."""
    if motion == MOTION_BEAT:
        step_beat(q, target, max_step)
    else:
        step_motors(q, target, max_step)


@jitable
def legs_reached(q: np.ndarray, target: np.ndarray, out: np.ndarray) -> None:
    """``out[leg]``: all three motors of the leg exactly on target (the model lands on it)."""
    for leg in range(4):
        out[leg] = q[leg, 0] == target[leg, 0] and q[leg, 1] == target[leg, 1] and \
            q[leg, 2] == target[leg, 2]


@jitable
def retarget(W: np.ndarray, k: np.ndarray, went: np.ndarray, q_min: np.ndarray,
             q_max: np.ndarray, target: np.ndarray) -> None:
    """Legs that moved on (``went[leg]`` non-zero) get the motors' targets of their new
    waypoint ``W[leg, k[leg]]``, clamped to the joint limits when set (SPEC §3)."""
    for leg in range(4):
        if went[leg] != 0:
            for j in range(3):
                target[leg, j] = min(max(W[leg, k[leg], j], q_min[j]), q_max[j])
