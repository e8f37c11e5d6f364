"""Plausibility before motion: is what the servos report, through the calibration, a pose
the robot can be in, and is the move to the start pose a short one?

A wrong calibration (an offset off by a turn, a file for another robot, none at all)
or a servo whose multi-turn reading is off by 2π looks, to the runtime, like a joint
far from where it is: the move to the start pose would then drive it through its
limits (issue 16: 11.7 rad of travel, or a full turn, with "faults: none"). Nothing
here moves anything; every refusal is raised before motor mode is entered.

Bounds come from the robot description: its joint limits, the actuator's encodable
position range and its optional ``runtime`` section::

    runtime:
      limit_margin: 0.05     # rad a reading may lie outside the joint limits (default)
      max_start_move: 1.5    # rad a joint may travel to the start pose (default)
      preflight_feet_tol: 0.01  # m: the feet test below (default 1 cm, at most 0.1 m)

The feet test (:func:`check_feet`): readings through the calibration are all the runtime
knows, so the check is physical. Before any motion the robot rests on its four feet on
the floor (or hangs with four legs alike), so the feet that forward kinematics puts at
the calibrated readings must lie below their hips and on one common plane, within
``preflight_feet_tol``. A calibration made for another mounting (a sign flipped, an
offset off by a few tenths of a radian) puts some foot off that plane and is refused
before motor mode; after the start move the feet must be where FK puts them at the
start pose (:func:`check_feet_at_start`). What it cannot see: an offset of a hip joint
q1 (it turns the foot about a vertical axis, on the plane), and errors the four legs
share alike (the plane tilts with them).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from firmware_tools import JOINTS, LEGS
from firmware_tools.calibration.file import Calibration
from firmware_tools.io.errors import UserError
from firmware_tools.io.schema import Reader
from firmware_tools.model import kinematics
from firmware_tools.model.robot import RobotDescription
from firmware_tools.runtime.supervisor import PreflightError

DEFAULT_LIMIT_MARGIN = 0.05  # rad
DEFAULT_MAX_START_MOVE = 1.5  # rad
DEFAULT_FEET_TOL = 0.01  # m
MAX_FEET_TOL = 0.1  # m: a looser feet test would pass any pose
TURN = 2.0 * math.pi


class CalibrationRefused(UserError):
    """A calibration that must not be used with this robot (names the joint and the fix)."""


@dataclass(frozen=True)
class StartBounds:
    """The robot description's plausibility bounds (see the module docstring)."""

    limit_margin: float = DEFAULT_LIMIT_MARGIN
    max_start_move: float = DEFAULT_MAX_START_MOVE
    preflight_feet_tol: float = DEFAULT_FEET_TOL  # m, the feet test (check_feet)
    warn_temperature: float = 70.0  # °C a servo may report before a warning
    warn_missed: float = 0.01  # fraction of replies missed: a warning above ...
    fault_missed: float = 0.10  # ... and a fault above
    warn_overruns: float = 0.01  # fraction of ticks overrun: a warning above ...
    fault_overruns: float = 0.10  # ... and a fault above


def start_bounds(robot: RobotDescription) -> StartBounds:
    """The ``runtime`` section's bounds, each checked (finite, > 0) with a one-line error."""
    sec = robot.extra.get("runtime") or {}
    r = Reader(robot.source)
    sec = r.mapping(sec, "runtime")
    out = {}
    r.only_keys(sec, StartBounds.__dataclass_fields__, "runtime")
    for k in StartBounds.__dataclass_fields__:
        if k in sec:
            out[k] = r.number(sec[k], f"runtime.{k}", positive=True)
    for k in ("warn_missed", "fault_missed", "warn_overruns", "fault_overruns"):
        if out.get(k, 0.0) > 1.0:
            raise r.fail(f"runtime.{k}", f"is a fraction (0-1), got {out[k]}")
    if out.get("limit_margin", 0.0) >= 1.0:
        raise r.fail("runtime.limit_margin", f"must be below 1 rad, got {out['limit_margin']}")
    if out.get("preflight_feet_tol", 0.0) > MAX_FEET_TOL:
        raise r.fail("runtime.preflight_feet_tol",
                     f"must be at most {MAX_FEET_TOL} m, got {out['preflight_feet_tol']}")
    return StartBounds(**out)


def _joint(leg: int, j: int) -> str:
    return f"{LEGS[leg]} {JOINTS[j]}"


def check_calibration(cal: Calibration, robot: RobotDescription) -> None:
    """Refuse a calibration that names no robot, or whose offsets put some joint's range
    (its limits through the calibration) outside what the actuator's frames can encode:
    a run with it would fail mid-stride, or drive a joint where it cannot be."""
    where = str(cal.source) if cal.source else "the calibration"
    if not cal.robot:
        raise CalibrationRefused(
            f"{where}: robot: missing, so it cannot be shown to be made for this robot "
            f"({robot.name}); recalibrate (`firmware-tools calibrate`)")
    lo, hi = robot.actuator.ranges.position
    a = cal.to_raw(robot.q_min_array)  # (4, 3)
    b = cal.to_raw(robot.q_max_array)
    r_lo, r_hi = np.minimum(a, b), np.maximum(a, b)
    bad = (r_lo < lo) | (r_hi > hi) | ~np.isfinite(r_lo) | ~np.isfinite(r_hi)
    if bad.any():
        leg, j = (int(v) for v in np.argwhere(bad)[0])
        raise CalibrationRefused(
            f"{where}: legs.{LEGS[leg]}.offset[{j}]: {_joint(leg, j)} offset "
            f"{cal.offset[leg, j]:.3f} rad puts the joint range [{robot.q_min[j]}, "
            f"{robot.q_max[j]}] at servo angles [{r_lo[leg, j]:.3f}, {r_hi[leg, j]:.3f}] rad "
            f"through the calibration, outside the actuator's encodable range [{lo}, {hi}]; "
            "recalibrate")


@dataclass
class StartPlan:
    """Where the joints are (model angles, (4, 3), within the limits plus the margin) and
    the calibration to run with: the given one, with a whole turn added to the offset of
    each joint whose reading was wrapped by 2π (``turns``, (4, 3) ints)."""

    q_now: np.ndarray
    calibration: Calibration
    turns: np.ndarray
    notes: list[str] = field(default_factory=list)


def plan_start(raw: np.ndarray, cal: Calibration, robot: RobotDescription, start: np.ndarray,
               bounds: StartBounds | None = None) -> StartPlan:
    """Check the servos' readings ``raw`` ((4, 3) or (12,), servo angles) against the joint
    limits and the move to ``start`` (model angles (4, 3)); raises :class:`PreflightError`
    naming the joint, the reading and "recalibrate".

    A reading outside the limits whose equivalent one turn (or more) away lies inside
    them, and is the only one that does, is a multi-turn reading off by 2π: the run then
    uses that equivalent (the servo is driven the short way, in its own frame). Two
    equivalents inside, or none, is refused."""
    b = bounds or start_bounds(robot)
    raw = np.asarray(raw, dtype=float).reshape(4, 3)
    q = cal.to_model(raw)
    lo = robot.q_min_array - b.limit_margin
    hi = robot.q_max_array + b.limit_margin
    turns = np.zeros((4, 3), dtype=int)
    q_now = q.copy()
    notes = []
    for leg in range(4):
        for j in range(3):
            name, reading = _joint(leg, j), raw[leg, j]
            if not math.isfinite(q[leg, j]):
                raise PreflightError(f"{name}: no usable reading ({reading}); check the servo")
            if lo[j] <= q[leg, j] <= hi[j]:
                continue
            ks = [k for k in range(-3, 4)
                  if k and lo[j] <= q[leg, j] + k * TURN <= hi[j]]
            if len(ks) != 1:
                why = ("no whole turn brings it inside" if not ks
                       else "more than one whole turn brings it inside")
                raise PreflightError(
                    f"{name}: servo reading {reading:.3f} rad is {q[leg, j]:.3f} rad through "
                    f"the calibration, outside the joint limits [{robot.q_min[j]}, "
                    f"{robot.q_max[j]}] (margin {b.limit_margin:g}) and {why}: nothing moved; "
                    "check the leg's pose and recalibrate")
            turns[leg, j] = ks[0]
            q_now[leg, j] = q[leg, j] + ks[0] * TURN
            notes.append(f"{name}: servo reading {reading:.3f} rad taken as {ks[0]:+d} turn "
                         f"(joint at {q_now[leg, j]:.3f} rad)")
    move = np.abs(np.asarray(start, dtype=float) - q_now)
    if np.any(move > b.max_start_move):
        leg, j = (int(v) for v in np.unravel_index(np.argmax(move), (4, 3)))
        raise PreflightError(
            f"{_joint(leg, j)}: the move to the start pose would be {move[leg, j]:.3f} rad "
            f"(servo reading {raw[leg, j]:.3f} rad = joint {q_now[leg, j]:.3f} rad, start "
            f"{start[leg, j]:.3f} rad), longer than runtime.max_start_move "
            f"{b.max_start_move:g} rad: nothing moved; place the leg nearer the start pose "
            "or recalibrate")
    adjusted = cal
    if turns.any():
        # sign·(raw − offset') = q + k·2π  <=>  offset' = offset − sign·k·2π
        adjusted = Calibration(cal.offset - cal.sign * turns * TURN, cal.sign, cal.robot,
                               cal.report, cal.source)
        try:
            check_calibration(adjusted, robot)
        except CalibrationRefused as exc:
            raise PreflightError(f"{exc} (after taking a wrapped reading)") from None
    return StartPlan(q_now, adjusted, turns, notes)


def _off_plane(feet: np.ndarray) -> tuple[int, float]:
    """The foot furthest off the plane of the four, and its distance (m) from the plane
    through the other three. Four points have one number of non-planarity (any foot's
    distance from the plane of the others says it), not one per foot: the foot named is
    the one whose height is furthest from the median of the four (the robot stands about
    level at rest, and one wrong joint moves one foot)."""
    z = feet[:, 2]
    leg = int(np.argmax(np.abs(z - np.median(z))))
    a, b, c = (feet[i] for i in range(4) if i != leg)
    n = np.cross(b - a, c - a)
    norm = float(np.linalg.norm(n))
    if not norm > 1e-12:  # the other three in a line: no plane to be off
        return leg, 0.0
    return leg, abs(float(np.dot(feet[leg] - a, n))) / norm


def _feet(q: np.ndarray, robot: RobotDescription) -> np.ndarray:
    return kinematics.feet(np.asarray(q, dtype=float).reshape(4, 3), robot)


def check_feet(q: np.ndarray, robot: RobotDescription, bounds: StartBounds | None = None,
               allowance: float = 0.0, when: str = "at rest") -> np.ndarray:
    """The feet test (module docstring) on joint angles ``q`` (model angles (4, 3), the
    readings through the calibration): every foot below its hip by more than
    ``preflight_feet_tol`` and the four on one plane within it (plus ``allowance``, m:
    the start pose's own distance off a plane). Raises :class:`PreflightError` naming
    the leg, the distance and "recalibrate"; returns the feet (robot frame, (4, 3))."""
    tol = (bounds or start_bounds(robot)).preflight_feet_tol
    feet = _feet(q, robot)
    hips = robot.mounts
    if not np.all(np.isfinite(feet)):
        leg = int(np.argwhere(~np.isfinite(feet))[0][0])
        raise PreflightError(f"{LEGS[leg]} foot: no usable position from the readings; "
                             "check the servos")
    above = feet[:, 2] - hips[:, 2] + tol  # > 0: not below its hip by tol
    if np.any(above > 0):
        leg = int(np.argmax(above))
        h = feet[leg, 2] - hips[leg, 2]
        raise PreflightError(
            f"{LEGS[leg]} foot {when} is {abs(h) * 1000:.0f} mm {'above' if h > 0 else 'below'}"
            f" its hip (FK of the readings through the calibration), not below it by "
            f"runtime.preflight_feet_tol {tol * 1000:g} mm: nothing moved; the robot must rest "
            "on its four feet on the floor; if it does, the calibration does not fit this "
            "robot: recalibrate")
    leg, dist = _off_plane(feet)
    if dist > tol + allowance:
        extra = f" (the start pose itself: {allowance * 1000:.0f} mm)" if allowance else ""
        raise PreflightError(
            f"{LEGS[leg]} foot {when} is {dist * 1000:.0f} mm off the plane of the other three "
            f"feet (FK of the readings through the calibration), more than "
            f"runtime.preflight_feet_tol {tol * 1000:g} mm{extra}: the robot must rest on its "
            "four feet on the floor; if it does, the calibration does not fit this robot: "
            "recalibrate")
    return feet


def check_feet_at_start(q: np.ndarray, start: np.ndarray, robot: RobotDescription,
                        bounds: StartBounds | None = None) -> None:
    """After the move to the start pose: the feet test again (the start pose's own
    distance off a plane allowed, a gait may start with one foot a little high) and
    every foot within ``preflight_feet_tol`` of where FK puts it at the start pose."""
    b = bounds or start_bounds(robot)
    want = _feet(start, robot)
    check_feet(q, robot, b, allowance=_off_plane(want)[1], when="at the start pose")
    got = _feet(q, robot)
    err = np.linalg.norm(got - want, axis=1)
    if np.any(err > b.preflight_feet_tol):
        leg = int(np.argmax(err))
        raise PreflightError(
            f"{LEGS[leg]} foot at the start pose is {err[leg] * 1000:.0f} mm from where FK puts "
            f"it (from the readings through the calibration), more than "
            f"runtime.preflight_feet_tol {b.preflight_feet_tol * 1000:g} mm: its servos did "
            "not get there, or the calibration does not fit this robot: recalibrate")


def check_rate_against_watchdog(rate: float, watchdog: float) -> None:
    """Refuse a loop rate whose period is not well inside the servos' watchdog: with
    ``1/rate >= watchdog/2`` one late tick (or one missed frame) trips it and the
    servos go limp mid-stride."""
    if not rate > 0 or not math.isfinite(rate):
        raise UserError(f"--rate must be a finite number > 0, got {rate}")
    if 1.0 / rate >= watchdog / 2.0:
        raise UserError(
            f"--rate {rate:g} Hz is too slow for the servos' watchdog of {watchdog:g} s "
            f"(actuator.watchdog): the period must be under half of it, so use more than "
            f"{2.0 / watchdog:g} Hz")


#: The emulated servos of ``--bus virtual`` are threads of the runtime's own process: on a
#: loaded machine they miss replies and make the loop overrun as no servo on a real bus
#: would. Runs on them are judged against faults of half the run, not 10 %.
EMULATED_FAULT_FRACTION = 0.5


def emulated_bounds(bounds: StartBounds) -> StartBounds:
    """``bounds`` for a run on the in-process emulated robot (warnings kept as they are)."""
    return dataclasses.replace(
        bounds, fault_missed=max(bounds.fault_missed, EMULATED_FAULT_FRACTION),
        fault_overruns=max(bounds.fault_overruns, EMULATED_FAULT_FRACTION))
