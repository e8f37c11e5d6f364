"""Calibration by the report's method (§2.2): zero pose for the offsets, FK round trip for
the signs.

1. Zero pose: servos limp, legs in the zero-pose jig (q = 0); each joint's raw angle
   sampled over a short window (refused if it moved or is noisy): ``offset = raw``.
2. FK round trip: the foot placed on each mark of the jig (``FK(q_k)``); for each of
   the 8 sign combinations, ``sign·(raw − offset)`` is compared with ``IK(FK(q_k))``
   and its FK with the mark; the best combination is kept, and the calibration is
   refused when its residual is too large or when flipping one joint's sign would
   be nearly as good (the marks do not move that joint enough).
"""

from __future__ import annotations

import datetime as dt
import itertools
import time
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from firmware_tools import JOINTS, LEGS, __version__
from firmware_tools.calibration.file import Calibration
from firmware_tools.calibration.jig import Jig
from firmware_tools.io.errors import UserError
from firmware_tools.model import kinematics
from firmware_tools.model.robot import RobotDescription
from firmware_tools.servos.base import read_answering
from firmware_tools.servos.canbus import ServoBus

SIGN_COMBINATIONS = np.array(list(itertools.product((1, -1), repeat=3)))  # (8, 3)


class CalibrationRefused(UserError):
    """The measurements do not support a calibration; says what to do."""


class ResidualTooLarge(CalibrationRefused):
    """A leg whose best fit leaves a foot residual above ``residual_tol``: the round trip's
    verdict (``calibrate`` exits 1 on it), not a mistake in a file."""


class Operator(Protocol):
    """Whoever places the limp legs: a person at a terminal, or the emulated operator."""

    def zero_pose(self, legs: list[int]) -> None: ...

    def mark(self, leg: int, index: int, q: np.ndarray, foot: np.ndarray) -> None: ...

    def between_samples(self) -> None: ...


@dataclass(frozen=True)
class CalibrationSettings:
    samples: int = 10
    sample_interval: float = 0.01  # s
    retries: int = 5  # cycles retried (over some 0.6 s) when a reply is missing
    max_motion: float = 0.003  # rad, peak to peak over the window
    max_noise: float = 0.001  # rad, standard deviation over the window
    residual_tol: float = 0.003  # m at the foot
    sign_margin: float = 0.010  # m: flipping a joint's sign must move the foot this much


@dataclass
class LegResult:
    leg: int
    offset: np.ndarray  # (3,)
    sign: np.ndarray  # (3,)
    foot_residual: np.ndarray  # (M,) metres
    joint_residual: np.ndarray  # (M, 3) radians
    sign_margin: np.ndarray  # (3,) metres: foot change when that joint's sign flips


@dataclass
class CalibrationResult:
    calibration: Calibration
    legs: list[LegResult] = field(default_factory=list)


def _read_window(bus: ServoBus, operator: Operator, settings: CalibrationSettings,
                 what: str) -> np.ndarray:
    """``settings.samples`` torque-off readings of every servo, (samples, 12)."""
    rows = []
    for i in range(settings.samples):
        if i:
            operator.between_samples()
            time.sleep(settings.sample_interval)
        res = read_answering(bus, settings.retries)  # a lost frame is not a dead servo
        if res.missing:
            raise CalibrationRefused(f"no reply from {bus.describe_missing(res.missing)} "
                                     f"while sampling {what}: check the wiring and power")
        rows.append(res.position)
    return np.array(rows)


def _unsteady(data: np.ndarray, joints: list[int], settings: CalibrationSettings,
              what: str) -> str | None:
    """Why the window cannot be used (a joint moved, or reads noisily), or None."""
    spread = data.max(axis=0) - data.min(axis=0)
    noise = data.std(axis=0)
    for j in joints:
        name = f"{LEGS[j // 3]} {JOINTS[j % 3]}"
        if spread[j] > settings.max_motion:
            return (f"{name} moved {spread[j] * 1000:.1f} mrad while sampling {what} (limit "
                    f"{settings.max_motion * 1000:.1f} mrad): hold the leg still and try again")
        if noise[j] > settings.max_noise:
            return (f"{name} reads too noisily ({noise[j] * 1000:.2f} mrad) while sampling "
                    f"{what}: check the encoder and its wiring")
    return None


def sample_raw(bus: ServoBus, operator: Operator, settings: CalibrationSettings,
               what: str, joints: list[int]) -> np.ndarray:
    """Mean raw angle of every servo over the sampling window (torque off), (12,).

    Refuses if a servo does not answer, or a joint of ``joints`` moved or is noisy in
    two windows in a row (one bad window can be a single late reply, which the
    protocol cannot tell from a fresh one; a leg that is really moving moves in both)."""
    data = _read_window(bus, operator, settings, what)
    if _unsteady(data, joints, settings, what) is not None:
        data = _read_window(bus, operator, settings, what)
        problem = _unsteady(data, joints, settings, what)
        if problem is not None:
            raise CalibrationRefused(problem)
    return data.mean(axis=0)


def solve_signs(robot: RobotDescription, leg: int, marks: np.ndarray, raw: np.ndarray,
                offset: np.ndarray, settings: CalibrationSettings) -> LegResult:
    """Best sign combination for one leg from its mark readings ``raw`` (M, 3)."""
    target_q = kinematics.ik(kinematics.fk(marks, robot), robot, leg=leg)  # IK(FK(q_k))
    target_p = kinematics.fk(marks, robot)
    q_est = SIGN_COMBINATIONS[:, None, :] * (raw - offset)[None]  # (8, M, 3)
    foot_err = np.linalg.norm(kinematics.fk(q_est, robot) - target_p[None], axis=-1)  # (8, M)
    worst = foot_err.max(axis=1)
    best = int(np.argmin(worst))
    sign = SIGN_COMBINATIONS[best]
    margin = np.zeros(3)
    for j in range(3):
        flipped = sign.copy()
        flipped[j] = -flipped[j]
        k = int(np.flatnonzero((SIGN_COMBINATIONS == flipped).all(axis=1))[0])
        margin[j] = worst[k] - worst[best]
    name = LEGS[leg]
    for j in range(3):
        if margin[j] < settings.sign_margin:
            raise CalibrationRefused(
                f"{name} {JOINTS[j]}: the jig's marks do not move it far enough from zero to "
                f"tell its sign (flipping it moves the foot only {margin[j] * 1000:.1f} mm, "
                f"need {settings.sign_margin * 1000:.0f} mm): use a jig with a mark where "
                f"|{JOINTS[j]}| is larger")
    if worst[best] > settings.residual_tol:
        k = int(np.argmax(foot_err[best]))
        raise ResidualTooLarge(
            f"{name}: best residual {worst[best] * 1000:.1f} mm at mark {k} exceeds "
            f"{settings.residual_tol * 1000:.1f} mm: check the zero pose and that the foot "
            "sits on the mark")
    return LegResult(leg, offset.copy(), sign.copy(), foot_err[best],
                     q_est[best] - target_q, margin)


def sample_marks(bus: ServoBus, robot: RobotDescription, jig: Jig, operator: Operator,
                 leg: int, settings: CalibrationSettings,
                 previous: np.ndarray | None = None) -> np.ndarray:
    """The operator puts the foot of ``leg`` on each mark; its raw angles there, (M, 3).

    A foot that did not move since the previous mark (or since the zero pose, for the
    first mark) is refused as such: Enter pressed without moving the leg is not a jig
    whose marks are too close together."""
    feet = jig.mark_feet(robot)
    joints = [3 * leg + j for j in range(3)]
    raws: list[np.ndarray] = []
    for k in range(jig.marks.shape[1]):
        operator.mark(leg, k, jig.marks[leg, k], feet[leg, k])
        raw = sample_raw(bus, operator, settings, f"{LEGS[leg]} mark {k}",
                         joints).reshape(4, 3)[leg]
        before = raws[-1] if raws else previous
        if before is not None and np.all(np.abs(raw - before) <= settings.max_motion):
            since = f"mark {LEGS[leg]} {k - 1}" if raws else "the zero pose"
            raise CalibrationRefused(
                f"the {LEGS[leg]} foot did not move since {since} (every joint within "
                f"{settings.max_motion * 1000:.0f} mrad): place it on mark {LEGS[leg]} {k} "
                "before pressing Enter, and run the calibration again")
        raws.append(raw)
    return np.array(raws)


def calibrate(bus: ServoBus, robot: RobotDescription, jig: Jig, operator: Operator,
              legs: list[int], settings: CalibrationSettings | None = None,
              previous: Calibration | None = None) -> CalibrationResult:
    """The whole procedure for ``legs``; other legs keep ``previous``'s values."""
    settings = settings or CalibrationSettings()
    if len(legs) < 4 and previous is None:
        raise CalibrationRefused("calibrating only some legs needs an existing calibration for "
                                 "the others: calibrate all legs first")
    bus.exit_motor_mode()  # torque off: the servos are limp for the operator
    joints = [3 * leg + j for leg in legs for j in range(3)]
    operator.zero_pose(legs)
    zero = sample_raw(bus, operator, settings, "the zero pose", joints).reshape(4, 3)
    results = []
    for leg in legs:
        raws = sample_marks(bus, robot, jig, operator, leg, settings, zero[leg])
        results.append(solve_signs(robot, leg, jig.marks[leg], raws, zero[leg], settings))
    offset = previous.offset.copy() if previous is not None else np.zeros((4, 3))
    sign = previous.sign.copy() if previous is not None else np.ones((4, 3), dtype=int)
    for res in results:
        offset[res.leg], sign[res.leg] = res.offset, res.sign
    report = {
        "date": dt.datetime.now(dt.UTC).replace(microsecond=0).isoformat(),
        "tool": f"firmware-tools {__version__}",
        "jig": jig.name,
        "legs_calibrated": [LEGS[r.leg] for r in results],
        "residuals": {LEGS[r.leg]: {
            "foot_mm": [round(float(v) * 1000, 3) for v in r.foot_residual],
            "joints_mrad": [[round(float(v) * 1000, 3) for v in row] for row in r.joint_residual],
            "sign_margin_mm": [round(float(v) * 1000, 1) for v in r.sign_margin],
        } for r in results},
    }
    cal = Calibration(offset, sign, robot.calibration_reference(), report)
    return CalibrationResult(cal, results)


def verify(bus: ServoBus, robot: RobotDescription, jig: Jig, operator: Operator,
           legs: list[int], calibration: Calibration,
           settings: CalibrationSettings | None = None) -> list[LegResult]:
    """The round trip only, against an existing calibration: residuals, nothing written."""
    settings = settings or CalibrationSettings()
    bus.exit_motor_mode()
    out = []
    for leg in legs:
        raw = sample_marks(bus, robot, jig, operator, leg, settings)
        full = np.repeat(calibration.offset[None], len(raw), axis=0)  # (M, 4, 3)
        full[:, leg] = raw
        q_est = calibration.to_model(full)[:, leg]  # the calibration's own conversion
        target_q = kinematics.ik(kinematics.fk(jig.marks[leg], robot), robot, leg=leg)
        err = np.linalg.norm(kinematics.fk(q_est, robot) - kinematics.fk(jig.marks[leg], robot),
                             axis=-1)
        out.append(LegResult(leg, calibration.offset[leg], calibration.sign[leg], err,
                             q_est - target_q, np.full(3, np.nan)))
    return out


def calibration_verdict(results: list[LegResult], settings: CalibrationSettings,
                        verified: bool = False) -> tuple[bool, str]:
    """The FK round trip's verdict as one line: ``(passed, "verdict: PASS (exit 0): …")``.
    It passes when every foot residual at the jig's marks is within ``residual_tol``; a
    new calibration also states its smallest sign margin against ``sign_margin`` (the
    procedure refuses a leg that breaks either bound before it gets here)."""
    worst, where = -1.0, ""
    for r in results:
        k = int(np.argmax(r.foot_residual))
        if float(r.foot_residual[k]) > worst:
            worst, where = float(r.foot_residual[k]), f"{LEGS[r.leg]} mark {k}"
    passed = worst <= settings.residual_tol
    text = (f"largest foot residual {worst * 1000:.2f} mm ({where}), "
            f"{'within' if passed else 'above'} --residual-tol "
            f"{settings.residual_tol * 1000:.1f} mm")
    if not verified:
        margin, at = min((float(r.sign_margin[j]), f"{LEGS[r.leg]} {JOINTS[j]}")
                         for r in results for j in range(3))
        text += (f"; smallest sign margin {margin * 1000:.1f} mm ({at}), at least "
                 f"{settings.sign_margin * 1000:.0f} mm")
    return passed, f"verdict: {'PASS (exit 0)' if passed else 'FAIL (exit 1)'}: {text}"


def format_table(results: list[LegResult]) -> str:
    """Per joint: offset, sign, and the residual at each mark (mrad), then the foot (mm)."""
    if not results:
        return ""
    m = results[0].foot_residual.shape[0]
    head = f"{'joint':8s} {'offset rad':>11s} {'sign':>5s} " + " ".join(
        f"{'mark ' + str(k):>9s}" for k in range(m))
    lines = [head + "   (residuals: joints mrad, foot mm)"]
    for r in results:
        for j in range(3):
            cells = " ".join(f"{r.joint_residual[k, j] * 1000:9.2f}" for k in range(m))
            lines.append(f"{LEGS[r.leg] + ' ' + JOINTS[j]:8s} {r.offset[j]:+11.5f} "
                         f"{int(r.sign[j]):+5d} {cells}")
        cells = " ".join(f"{r.foot_residual[k] * 1000:9.2f}" for k in range(m))
        lines.append(f"{LEGS[r.leg] + ' foot':8s} {'':11s} {'':5s} {cells}")
    return "\n".join(lines)
