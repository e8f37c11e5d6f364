"""The reference simulator: SPEC §5 time stepping and §6 / §6b fitness, step by step.

This is the executable form of the SPEC, written for reading, one gait at a
time. The batched evaluator (:mod:`firmware_tools.sim.batch`) must agree with it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from firmware_tools import LEGS
from firmware_tools.model import kinematics
from firmware_tools.model.engine import EngineEvent, GaitEngine
from firmware_tools.model.events import EVENTS
from firmware_tools.model.fitness import (
    FITNESSES,
    cycle_travel,
    ground_level,
    ground_slip,
    stability_penalty,
    support_distance,
    swing_foot_below,
)
from firmware_tools.model.gait import GaitTable
from firmware_tools.model.kinematics import feet_and_cg
from firmware_tools.model.motor import MOTIONS, legs_reached, move_motors, retarget
from firmware_tools.model.robot import RobotDescription

REASON_SWING_BELOW = "swing foot below stance feet"
REASON_DEAD = "cycle not complete within t_max"


@dataclass
class Evaluation:
    """The result of one evaluation (SPEC §6): what ``evaluate --json`` prints.

    ``score`` is None when not valid. For a gait that did not complete a valid
    cycle, ``cycle_time`` is the simulated time when the evaluation stopped and
    ``speed`` is 0.
    """

    event: str
    fitness: str
    valid: bool
    score: float | None
    speed: float
    penalty: float
    stability_penalty: float
    ground_penalty: float
    cycle_time: float
    reason: str | None
    max_level: float
    max_slip: float
    steps: int
    report_score: float | None = None
    grounded_score: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return {k: (float(v) if isinstance(v, np.floating) else v) for k, v in asdict(self).items()}

    @property
    def score_value(self) -> float:
        """The score as a number (``-inf`` when not valid), for sorting."""
        return -math.inf if self.score is None else self.score


@dataclass
class StepRecord:
    """One simulated step, for loggers (``simulate --log``) and tests."""

    n: int
    t: float
    q: np.ndarray  # (4, 3) joints after the step
    target: np.ndarray  # (4, 3) motor targets
    k: np.ndarray  # (4,) target waypoint index
    grounded: np.ndarray  # (4,)
    feet: np.ndarray  # (4, 3) robot frame
    cg: np.ndarray  # (3,)
    support_distance: float
    level: float
    slip: float
    events: list[EngineEvent] = field(default_factory=list)


def simulate(
    gait: GaitTable,
    robot: RobotDescription,
    event: str | None = None,
    fitness: str = "grounded",
    on_step: Callable[[StepRecord], None] | None = None,
) -> Evaluation:
    """Run one cycle of ``gait`` on the ideal-motor model and score it (SPEC §5-§6b)."""
    event = event or gait.event
    if event not in EVENTS:
        raise ValueError(f"unknown event {event!r}")
    if fitness not in FITNESSES:
        raise ValueError(f"unknown fitness {fitness!r}")
    W = gait.waypoints  # (4, K, 3)
    rp = gait.rp_array
    q_min, q_max = robot.q_min_array, robot.q_max_array
    dt, max_step = robot.dt, robot.v_m * robot.dt

    l1, l2, l3 = robot.l1, robot.l2, robot.l3
    mounts, cpsi, spsi = kinematics.frame_arrays(robot)
    mass_ratio = robot.m_motor / robot.total_mass

    engine = GaitEngine.for_gait(gait)
    motion = MOTIONS[gait.motion]
    legs = np.arange(4)
    q = W[legs, engine.k].copy()
    target = q.copy()
    at_target = np.zeros(4, dtype=bool)
    pair_ref = np.zeros((4, 4))
    pair_together = np.zeros((4, 4), dtype=bool)
    stab_pen = ground_pen = 0.0
    max_level = max_slip = 0.0
    n = 0

    def stop(valid: bool, reason: str | None, t: float) -> Evaluation:
        speed = 0.0
        report = grounded = None
        if valid:
            wp_feet = kinematics.waypoint_feet(W, robot)  # (4, K, 3)
            speed = cycle_travel(wp_feet, rp, EVENTS[event].travel, gait.phases) / t
            report = speed - stab_pen
            grounded = report - ground_pen
        score = grounded if fitness == "grounded" else report
        penalty = stab_pen + (ground_pen if fitness == "grounded" else 0.0)
        return Evaluation(event, fitness, valid, score, speed, penalty, stab_pen, ground_pen,
                          t, reason, max_level, max_slip, n, report, grounded)

    while True:
        # 1-2. Snapshot, then legs that reached their targets move on (lift-offs gated).
        legs_reached(q, target, at_target)
        events = engine.advance(at_target)
        retarget(W, engine.k, engine.moved(), q_min, q_max, target)
        # 3. Every motor takes one step.
        move_motors(q, target, max_step, motion)
        n += 1
        t = n * dt
        # 4. Touch-down.
        legs_reached(q, target, at_target)
        events += engine.touch_down(at_target)
        # 5. Checks on the new state: feet (robot frame) and CG by the SPEC §2 models.
        grounded = engine.grounded
        p = np.empty((4, 3))
        c = np.array(feet_and_cg(q, l1, l2, l3, mounts, cpsi, spsi, mass_ratio, p[:, 0],
                                 p[:, 1], p[:, 2]))
        below = swing_foot_below(p[:, 2], grounded, robot.z_tol)
        if below >= 0:
            z_hi = float(p[grounded, 2].max())
            depth = (z_hi - p[below, 2]) * 1000
            return stop(False, f"{REASON_SWING_BELOW} ({LEGS[below]} {depth:.1f} mm below"
                               f" at t = {t:.3f} s)", t)
        d = support_distance(c[0], c[1], p[:, 0], p[:, 1], grounded)
        stab_pen += stability_penalty(d, robot.d_zs, robot.r_e, dt)
        level = ground_level(p[:, 2], grounded)
        slip = ground_slip(p[:, 0], p[:, 1], grounded, pair_ref, pair_together)
        max_level, max_slip = max(max_level, level), max(max_slip, slip)
        if level > robot.level_tol or slip > robot.slip_tol:
            ground_pen += 20.0 * dt
        if on_step is not None:
            on_step(StepRecord(n, t, q.copy(), target.copy(), engine.k.copy(), grounded.copy(),
                               p, c, d, level, slip, events))
        # 6. Cycle complete, or dead.
        if engine.complete:
            return stop(True, None, t)
        if t >= robot.t_max:
            return stop(False, f"{REASON_DEAD} ({robot.t_max:g} s)", t)


def nominal_stance_steps(gait: GaitTable, robot: RobotDescription) -> int:
    """The longest time (in steps of ``dt``) a group of the gait's phase structure stays
    wholly grounded during the model's cycle: what the runtime's livelock watch measures a
    group against. A gait that does not complete a valid cycle gets the steps it ran."""
    group = gait.phases.group_of
    longest = [0] * gait.phases.n_groups
    run = [0] * gait.phases.n_groups

    def on_step(s: StepRecord) -> None:
        for g in range(len(run)):
            run[g] = run[g] + 1 if bool(np.all(s.grounded[group == g])) else 0
            longest[g] = max(longest[g], run[g])

    ev = simulate(gait, robot, on_step=on_step)
    return max(max(longest), 1) if ev.valid else max(ev.steps, 1)


#: Cycles the model runs to find the period a gait settles into (the first two are the
#: start's transient and are not counted).
STEADY_CYCLES = 6


def steady_cycle_time(gait: GaitTable, robot: RobotDescription,
                      cycles: int = STEADY_CYCLES) -> float:
    """The period (s) the gait settles into on ideal motors when it runs on: the engine of
    SPEC §5 as :func:`simulate` steps it, for ``cycles`` cycles, the mean period of the
    cycles after the first two; NaN when it does not complete them in ``cycles · t_max``.

    Why: SPEC §6 scores one cycle from the start state (both groups grounded, group B
    dephased), which the running gait never returns to. Once it runs on, a group that
    reached its lift-off waypoint waits for the other group to land, and the period
    settles longer: 0.49 s against 0.40 s for the sprint trot, 0.49 against 0.415 for the
    shipped sprint, 0.43 against 0.36 for the rotation (2026-12-13). A physics run of 20
    cycles is compared with this, what the model predicts for the same run."""
    W = gait.waypoints
    q_min, q_max = robot.q_min_array, robot.q_max_array
    engine = GaitEngine.for_gait(gait)
    motion = MOTIONS[gait.motion]
    q = W[np.arange(4), engine.k].copy()
    target = q.copy()
    at_target = np.zeros(4, dtype=bool)
    step = robot.v_m * robot.dt
    ends: list[int] = []
    limit = int(math.ceil(cycles * robot.t_max / robot.dt))
    n = 0
    while len(ends) < cycles and n < limit:
        legs_reached(q, target, at_target)
        engine.advance(at_target)
        retarget(W, engine.k, engine.moved(), q_min, q_max, target)
        move_motors(q, target, step, motion)
        n += 1
        legs_reached(q, target, at_target)
        engine.touch_down(at_target)
        while engine.cycles > len(ends):
            ends.append(n)
    if len(ends) < cycles or cycles < 3:
        return math.nan
    return (ends[-1] - ends[1]) / (cycles - 2) * robot.dt
