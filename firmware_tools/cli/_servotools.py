"""The servo tools behind ``servos jog`` and ``servos zero``: one joint at a time, on any
:class:`~firmware_tools.servos.base.Servos` (the CAN bus, or the ideal servos of the tests
on simulated time).

``jog`` reads the joint (torque off), refuses a target outside the robot's joint limits,
enters motor mode on that one servo only, moves its reference at a bounded speed with a
gain below the gait's, checks that the joint arrived, optionally holds it, and releases
it through the runtime's safe stop: damping (kp = 0, ``damping_kd``) for
``damping_time``, then exit motor mode on every servo, retried until ``exit_deadline``.
A fault reported by the servo, ``missed_ticks`` replies missed in a row, a joint that
does not follow, a host stall longer than the servos' watchdog, Ctrl-C or a signal
during the move, and any exception end in that same safe stop. The other 11 servos are
sent torque-off commands only (kp = kd = torque = 0) and never enter motor mode.

Exit codes, as ``run``'s: 0 done (a ``--hold`` ended by Ctrl-C or its time is done), 3 a
safety stop (fault, signal, not arrived), 5 a servo did not acknowledge its exit from
motor mode, 130 Ctrl-C during the move (released through the safe stop); refusals
before anything moved are one line and exit 2 (:class:`~firmware_tools.io.errors.UserError`).
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from firmware_tools import JOINTS, LEGS
from firmware_tools.calibration.file import Calibration
from firmware_tools.cli._signals import handling
from firmware_tools.io.errors import UserError
from firmware_tools.model.robot import RobotDescription
from firmware_tools.runtime.plausibility import start_bounds
from firmware_tools.runtime.settings import RuntimeSettings
from firmware_tools.runtime.stop import safe_stop
from firmware_tools.runtime.summary import EXIT_FAULT, EXIT_OK, EXIT_UNACKED
from firmware_tools.servos.base import CycleResult, Servos, read_answering

EXIT_INTERRUPTED = 130  # Ctrl-C during a move: released through the safe stop

#: Jog speed: by default this fraction of the planning speed v_m, at most MAX_SPEED_FRACTION.
DEFAULT_SPEED_FRACTION = 0.1
MAX_SPEED_FRACTION = 0.5
#: Jog gain: by default this fraction of the gait's run_kp, never above run_kp.
DEFAULT_KP_FRACTION = 0.25


class ServoToolFault(Exception):
    """Something that ends a jog in the safe stop (the message names the joint)."""

    def __init__(self, message: str, code: int = EXIT_FAULT) -> None:
        super().__init__(message)
        self.code = code


@dataclass
class StopFlag:
    """Set from signal handlers: ``interrupt`` (Ctrl-C) and ``abort`` (SIGTERM, SIGHUP,
    SIGQUIT). The loops look at it every tick; nothing is raised inside the bus code."""

    interrupt: bool = False
    abort: str | None = None

    def request(self) -> None:
        self.interrupt = True


@contextlib.contextmanager
def stop_signals(stop: StopFlag) -> Iterator[StopFlag]:
    """Ctrl-C and the abort signals set ``stop`` instead of raising, while inside."""
    def on_signal(name: str, n: int) -> None:
        if name == "SIGINT":
            stop.interrupt = True
        else:
            stop.abort = name

    with handling(on_signal):
        yield stop


def parse_joint(text: str, robot: RobotDescription, ids: bool = False) -> int:
    """A joint as the user names it: ``FL.q2`` (or ``FL q2``, ``fl.q2``), and with ``ids``
    also a CAN id (``5``, or ``can0:5`` where ids repeat across channels): index 0-11."""
    t = text.strip()
    leg, sep, joint = t.replace(" ", ".").partition(".")
    if sep and leg.upper() in LEGS and joint.lower() in JOINTS:
        return LEGS.index(leg.upper()) * 3 + JOINTS.index(joint.lower())
    if ids:
        ch, sep, sid = t.rpartition(":")
        if sid.isdigit():
            hits = [k for k, (c, i) in enumerate(robot.servo_map.joints)
                    if i == int(sid) and (not sep or c == ch)]
            if len(hits) == 1:
                return hits[0]
            if len(hits) > 1:
                chans = ", ".join(f"{robot.servo_map.joints[k][0]}:{sid}" for k in hits)
                raise UserError(f"servo id {sid} is on more than one channel ({chans}): "
                                "name it as CHANNEL:ID or as a joint (e.g. FL.q2)")
            raise UserError(f"no servo with id {t} in the robot description's servos.joints")
    names = ", ".join(f"{leg}.{j}" for leg in LEGS[:1] for j in JOINTS)
    raise UserError(f"{text!r} is not a joint: give LEG.JOINT with LEG one of "
                    f"{', '.join(LEGS)} and JOINT one of {', '.join(JOINTS)} (e.g. {names})"
                    + (", or a CAN id" if ids else ""))


def read_all(bus: Servos, tries: int = 4) -> CycleResult:
    """Torque-off read of every servo; a lost frame is not a dead servo: ask again."""
    return read_answering(bus, tries - 1)


JOG_TOL = 0.03  # rad: a jog's arrival tolerance by default


@dataclass(frozen=True)
class JogOptions:
    """How a jog moves: speed (rad/s), gains, arrival tolerance (rad), hold (s; 0 release
    at once, inf until Ctrl-C), loop rate (Hz)."""

    speed: float
    kp: float
    kd: float
    tol: float = JOG_TOL
    hold: float = 0.0
    rate: float = 200.0


def jog_options(robot: RobotDescription, speed: float | None = None, kp: float | None = None,
                kd: float | None = None, tol: float | None = None, hold: float = 0.0,
                rate: float = 200.0) -> JogOptions:
    """Check the user's options against the robot description, with bounded defaults:
    speed 0.1·v_m (at most 0.5·v_m), kp 0.25·run_kp (at most run_kp), kd run_kd (within
    the actuator's kd range), tolerance :data:`JOG_TOL` (at most 0.2 rad): an unloaded
    joint moved by hand is held to less than a gait's ``reach_tol``, which allows for the
    droop of a loaded stance leg."""
    act = robot.actuator
    vmax = MAX_SPEED_FRACTION * robot.v_m
    speed = DEFAULT_SPEED_FRACTION * robot.v_m if speed is None else speed
    if not (speed > 0 and speed <= vmax):
        raise UserError(f"--speed must be above 0 and at most {MAX_SPEED_FRACTION:g}·v_m = "
                        f"{vmax:g} rad/s (motor.v_m {robot.v_m:g}), got {speed}")
    kp = DEFAULT_KP_FRACTION * act.run_kp if kp is None else kp
    if not (kp > 0 and kp <= act.run_kp):
        raise UserError(f"--kp must be above 0 and at most the gait's actuator.run_kp "
                        f"{act.run_kp:g} N·m/rad, got {kp}")
    kd = act.run_kd if kd is None else kd
    lo, hi = act.ranges.kd
    if not (lo <= kd <= hi):
        raise UserError(f"--kd must be within the actuator's kd range [{lo:g}, {hi:g}] "
                        f"N·m·s/rad, got {kd}")
    tol = JOG_TOL if tol is None else tol
    if not (0 < tol <= 0.2):
        raise UserError(f"--tol must be above 0 and at most 0.2 rad, got {tol}")
    if not (hold >= 0) or math.isnan(hold):
        raise UserError(f"--hold must be a number of seconds >= 0, got {hold}")
    return JogOptions(float(speed), float(kp), float(kd), float(tol), float(hold), float(rate))


@dataclass
class JogResult:
    code: int
    message: str
    start: float  # model angle before the move (rad)
    target: float
    final: float | None = None  # last model angle read (rad)
    unacknowledged: tuple[int, ...] = ()


class Jog:
    """One jog of one joint (see the module docstring); :meth:`run` does it all."""

    def __init__(self, bus: Servos, robot: RobotDescription, cal: Calibration, joint: int,
                 opts: JogOptions, stop: StopFlag | None = None,
                 clock: Callable[[], float] = time.perf_counter, realtime: bool = True,
                 say: Callable[[str], None] = print,
                 settings: RuntimeSettings | None = None) -> None:
        self.bus, self.robot, self.cal, self.k, self.o = bus, robot, cal, joint, opts
        self.stop = stop or StopFlag()
        self.clock, self.realtime, self.say = clock, realtime, say
        self.s = settings or RuntimeSettings(rate=opts.rate)
        self.leg, self.j = divmod(joint, 3)
        self.name = bus.map.describe(joint)
        self.period = 1.0 / opts.rate
        self.raw0 = np.zeros(12)
        self.fb = math.nan  # model angle of the joint, last reply
        self._last_send: float | None = None

    # ------------------------------------------------------------ angles
    def _to_model(self, raw: float) -> float:
        return float(self.cal.sign[self.leg, self.j] * (raw - self.cal.offset[self.leg, self.j]))

    def _to_raw(self, q: float) -> float:
        return float(self.cal.sign[self.leg, self.j] * q + self.cal.offset[self.leg, self.j])

    # ------------------------------------------------------------ the steps
    def plan(self, by: float | None = None, to: float | None = None) -> tuple[float, float]:
        """Read every servo (torque off) and check the jog: (start, target) model angles.
        Raises :class:`UserError` (nothing moved) on a refusal."""
        res = read_all(self.bus)
        if self.k in res.missing or not math.isfinite(res.position[self.k]):
            raise UserError(f"no reply from {self.name}: nothing moved; check its power, "
                            "wiring and id (`firmware-tools servos`)")
        faults = self._faults(res)
        if faults:
            raise UserError(f"{self.name} reports {faults}: nothing moved; clear the fault "
                            "(power-cycle the servo) first")
        self.raw0 = np.where(np.isfinite(res.position), res.position, 0.0)
        q0 = self._to_model(float(res.position[self.k]))
        lo, hi = float(self.robot.q_min[self.j]), float(self.robot.q_max[self.j])
        margin = start_bounds(self.robot).limit_margin
        where = f"{LEGS[self.leg]} {JOINTS[self.j]}"
        if not lo - margin <= q0 <= hi + margin:
            raw = float(res.position[self.k])
            raise UserError(
                f"{where} reads {q0:.4f} rad through the calibration (servo {raw:.4f} rad), "
                f"outside its joint limits [{lo:g}, {hi:g}]: nothing moved; check the "
                "leg and the calibration (recalibrate)")
        target = q0 + by if by is not None else float(to)  # type: ignore[arg-type]
        if not math.isfinite(target) or not lo <= target <= hi:
            side = "q_min" if target < lo else "q_max"
            raise UserError(
                f"{where}: target {target:.4f} rad is outside its joint limits [{lo:g}, {hi:g}]"
                f" (motor.{side} of the robot description; it reads {q0:.4f} rad): nothing moved")
        self.fb = q0
        return q0, target

    def _faults(self, res: CycleResult) -> str:
        if res.faults is None or not int(res.faults[self.k]):
            return ""
        return ", ".join(self.bus.describe_faults(int(res.faults[self.k]), joint=self.k)) or \
            f"fault bits {int(res.faults[self.k]):#x}"

    def _check_signals(self, moving: bool) -> bool:
        """True when the user asked to stop (Ctrl-C); an abort signal is a fault."""
        if self.stop.abort:
            raise ServoToolFault(f"{self.stop.abort} received", EXIT_FAULT)
        if self.stop.interrupt and moving:
            raise ServoToolFault("Ctrl-C during the move", EXIT_INTERRUPTED)
        return self.stop.interrupt

    def _tick(self, ref: float, prev: float, kp: float, kd: float) -> CycleResult:
        """One command to the 12 servos (the jogged one at ``ref``; the others torque off)
        and the replies, at the loop rate."""
        now = self.clock()
        if self._last_send is not None and now - self._last_send > self.robot.actuator.watchdog:
            raise ServoToolFault(
                f"host stall: {now - self._last_send:.3f} s without a command, longer than "
                f"the servos' watchdog ({self.robot.actuator.watchdog:g} s)")
        pos = self.raw0.copy()
        vel = np.zeros(12)
        kps, kds = np.zeros(12), np.zeros(12)
        pos[self.k] = self._to_raw(ref)
        vel[self.k] = self.cal.sign[self.leg, self.j] * (ref - prev) * self.o.rate
        kps[self.k], kds[self.k] = kp, kd
        release = now + self.period
        self.bus.send(pos, vel, kps, kds, 0.0)
        self._last_send = self.clock()
        if not self.realtime:
            return self.bus.collect()
        res = self.bus.collect(time.perf_counter() + (release - self.clock()))
        while (left := release - self.clock()) > 0:
            time.sleep(left if left > 0.002 else 0)
        return res

    def _feedback(self, res: CycleResult, state: dict) -> None:
        if self.k in res.missing or not math.isfinite(res.position[self.k]):
            state["missed"] += 1
            if state["missed"] >= self.s.missed_ticks:
                raise ServoToolFault(f"no reply from {self.name} for {state['missed']} "
                                     "commands in a row")
            return
        state["missed"] = 0
        self.fb = self._to_model(float(res.position[self.k]))
        faults = self._faults(res)
        if faults:
            raise ServoToolFault(f"{self.name} reports {faults}")

    def move(self, start: float, target: float) -> None:
        """Enter motor mode on the joint, move the reference to ``target``, wait for the
        joint to arrive within the tolerance (the runtime's reach_timeout), then hold."""
        res = self.bus.enter_motor_mode([self.k])
        for _ in range(2):
            if self.k not in res.missing:
                break
            res = self.bus.enter_motor_mode([self.k])
        if self.k in res.missing:
            raise ServoToolFault(f"{self.name} did not acknowledge enter motor mode")
        step = self.o.speed * self.period
        ref = start
        state = {"missed": 0}
        track_ticks = self.s.ticks(self.s.track_time)
        off_track = 0
        settle_left = self.s.ticks(self.s.reach_timeout)
        while True:
            self._check_signals(moving=True)
            prev = ref
            d = target - ref
            ref = target if abs(d) <= step else ref + math.copysign(step, d)
            self._feedback(self._tick(ref, prev, self.o.kp, self.o.kd), state)
            err = abs(self.fb - ref)
            off_track = off_track + 1 if err > self.s.track_tol else 0
            if off_track >= track_ticks:
                raise ServoToolFault(
                    f"{self.name} does not follow: at {self.fb:.4f} rad, {err:.3f} rad from "
                    f"its reference {ref:.4f} rad for {self.s.track_time:g} s")
            if ref == target:
                if abs(self.fb - target) <= self.o.tol and state["missed"] == 0:
                    break
                settle_left -= 1
                if settle_left <= 0:
                    raise ServoToolFault(
                        f"{self.name} did not arrive: at {self.fb:.4f} rad, target "
                        f"{target:.4f} rad, error {abs(self.fb - target):.4f} rad above the "
                        f"tolerance {self.o.tol:g} rad after {self.s.reach_timeout:g} s")
        self.say(f"{self.name}: arrived at {self.fb:.4f} rad (target {target:.4f}, error "
                 f"{abs(self.fb - target) * 1000:.1f} mrad)")
        if self.o.hold <= 0:
            return
        ticks = math.inf if math.isinf(self.o.hold) else self.s.ticks(self.o.hold)
        self.say(f"{self.name}: holding at {target:.4f} rad "
                 + ("until Ctrl-C" if math.isinf(ticks) else f"for {self.o.hold:g} s "
                    "(Ctrl-C releases it sooner)"))
        n = 0
        while n < ticks and not self._check_signals(moving=False):
            self._feedback(self._tick(target, target, self.o.kp, self.o.kd), state)
            n += 1

    def safe_stop(self) -> tuple[int, ...]:
        """The runtime's safe stop (:func:`~firmware_tools.runtime.stop.safe_stop`):
        damping (kp = 0, damping_kd) on the jogged servo only for ``damping_time``, then
        exit motor mode on all 12, the unacknowledged ones told again until
        ``exit_deadline``; returns those still silent."""
        hold = self._to_raw(self.fb) if math.isfinite(self.fb) else float(self.raw0[self.k])
        pos = self.raw0.copy()
        pos[self.k] = hold
        kds = np.zeros(12)
        kds[self.k] = self.robot.actuator.damping_kd
        result = safe_stop(self.bus, self.s, pos, kds, self.clock, self.realtime,
                           window=self.period, listen=False)
        return tuple(result.unacknowledged)

    def run(self, by: float | None = None, to: float | None = None) -> JogResult:
        """Plan (refusals raise :class:`UserError`, nothing moved), move, hold, release."""
        start, target = self.plan(by, to)
        self.say(f"{self.name}: {start:.4f} -> {target:.4f} rad at {self.o.speed:g} rad/s, "
                 f"kp {self.o.kp:g}, kd {self.o.kd:g} (the other 11 torque off)")
        code, msg = EXIT_OK, ""
        try:
            self.move(start, target)
        except ServoToolFault as exc:
            code, msg = exc.code, str(exc)
        except BaseException as exc:
            code, msg = EXIT_FAULT, f"exception: {type(exc).__name__}: {exc}"
            unacked = self.safe_stop()
            if not isinstance(exc, Exception):
                raise
            return JogResult(code, msg, start, target, self.fb, unacked)
        unacked = self.safe_stop()
        released = f"{self.name}: released (damping, then motor mode off) at {self.fb:.4f} rad"
        if code != EXIT_OK:
            msg = f"{msg}; safe stop: {released}"
        else:
            msg = released
        if unacked:
            msg += (f"; no acknowledgement of exit motor mode from "
                    f"{self.bus.describe_missing(unacked)}: it may still be in motor mode; "
                    "check the robot")
            if code == EXIT_OK:
                code = EXIT_UNACKED
        return JogResult(code, msg, start, target, self.fb, unacked)


def exit_all(bus: Servos, tries: int = 3) -> list[int]:
    """Exit motor mode on every servo (torque off), retrying the silent ones; never raises."""
    pending = list(range(12))
    for _ in range(tries):
        try:
            res = bus.exit_motor_mode(pending)
            pending = [j for j in pending if j in res.missing]
        except Exception:  # noqa: BLE001, S110 - a read-only tool: report, do not raise
            pass
        if not pending:
            break
    return pending
