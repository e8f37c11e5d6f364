"""The runtime synchroniser: a gait table, through the calibration, as a setpoint stream.

Each tick of a fixed-rate loop (absolute deadlines, overruns counted):

1. a leg whose reference has reached its waypoint *and* whose three servos report
   being within ``reach_tol`` of it moves on (the gait engine of SPEC §5, the same
   code the simulator runs, lift-offs gated on the other group being grounded);
2. every joint's reference takes one step of the SPEC §3 motor model (``v_m``);
3. the references go to the servos as position setpoints (with the reference
   velocity, and kp / kd from the robot description);
4. the loop waits for the next release *by collecting the servos' replies*: the
   reply window is the whole period and the loop's work never blocks on the bus;
5. at the release, touch-downs are decided on that feedback, the safety supervisor
   checks, and the next tick goes on from 1.

Any fault, timeout, signal or exception ends in the same safe stop: damping
(kp = 0, small kd) for a moment, then exit motor mode on every servo. A
controlled stop (end of the last cycle, or a first Ctrl-C) finishes with four
feet down first.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from firmware_tools import JOINTS, LEGS, kinematics
from firmware_tools.bus.mit import CodecRangeError
from firmware_tools.bus.servobus import CycleResult, Servos, bus_load
from firmware_tools.calibration_file import Calibration
from firmware_tools.engine import EngineEvent, GaitEngine
from firmware_tools.errors import UserError
from firmware_tools.fitness import cycle_travel
from firmware_tools.gait import GaitTable
from firmware_tools.motor import clamp_target, motor_step
from firmware_tools.robot import RobotDescription

EXIT_OK, EXIT_FAULT, EXIT_PREFLIGHT = 0, 3, 4


class SafetyFault(Exception):
    """Something that must end the run in the safe stop; the message is the reason."""


class PreflightError(Exception):
    """The robot is not ready to run (a servo does not answer); nothing was moved."""


class Recorder(Protocol):
    """Where a run is logged (rerun, or nothing): called from the loop, must be cheap."""

    def tick(self, tick: int, t: float, setpoint: np.ndarray, feedback: np.ndarray,
             grounded: np.ndarray, targets: np.ndarray) -> None: ...

    def event(self, t: float, text: str, level: str = "info") -> None: ...

    def close(self) -> None: ...


class NullRecorder:
    def tick(self, *args: object) -> None:
        pass

    def event(self, *args: object, **kwargs: object) -> None:
        pass

    def close(self) -> None:
        pass


@dataclass(frozen=True)
class RuntimeSettings:
    rate: float = 200.0  # Hz
    cycles: int | None = None  # stop after this many gait cycles ...
    duration: float | None = None  # ... or this many seconds of gait
    reach_tol: float = 0.03  # rad: feedback this close to a waypoint counts as reached
    start_speed: float = 1.0  # rad/s, the move to the start pose
    settle_time: float = 0.2  # s held at the start pose, and four feet down at the end
    missed_ticks: int = 20  # a servo missing this many replies in a row is a fault
    track_tol: float = 0.25  # rad: tracking error above this ...
    track_time: float = 0.1  # s: ... for this long is a fault
    overrun_streak: int = 20  # this many overruns in a row is a fault
    reach_timeout: float = 1.0  # s a leg may wait for its servos to reach a waypoint
    damping_time: float = 0.3  # s of damping in the safe stop
    stop_timeout: float = 3.0  # s allowed to get four feet down in a controlled stop


@dataclass
class RunSummary:
    gait: str
    event: str
    cycles: int = 0
    gait_time: float = 0.0  # s running the gait
    total_time: float = 0.0
    ticks: int = 0
    achieved_rate: float = 0.0
    overruns: int = 0
    max_tracking_error: float = 0.0  # rad
    travel_per_cycle: float = 0.0  # m or rad
    faults: list[str] = field(default_factory=list)
    stop: str = ""  # how it ended
    exit_code: int = EXIT_OK
    events: list[tuple[int, EngineEvent]] = field(default_factory=list)  # (gait tick, event)
    missed_replies: int = 0

    @property
    def estimate(self) -> float:
        """Estimated distance (m, sprint) or angle (rad, rotation) covered."""
        return self.travel_per_cycle * self.cycles

    def format(self) -> str:
        unit = "m" if self.event == "sprint" else "rad"
        what = "distance" if self.event == "sprint" else "angle"
        lines = [
            f"run of {self.gait!r} ({self.event}): {self.stop}",
            f"  cycles {self.cycles}, gait time {self.gait_time:.2f} s, "
            f"total {self.total_time:.2f} s",
            f"  estimated {what} {self.estimate:.3f} {unit} "
            f"({self.travel_per_cycle:.4f} {unit} per cycle)",
            f"  achieved rate {self.achieved_rate:.1f} Hz over {self.ticks} ticks, "
            f"{self.overruns} overruns, {self.missed_replies} missed replies",
            f"  largest tracking error {self.max_tracking_error * 1000:.1f} mrad",
            f"  faults: {', '.join(self.faults) if self.faults else 'none'}",
        ]
        return "\n".join(lines)


def check_rate(robot: RobotDescription, rate: float) -> None:
    """Refuse a rate a channel cannot carry (worst-case bit stuffing)."""
    for ld in bus_load(robot.servo_map):
        if ld.max_rate < rate:
            raise UserError(
                f"--rate {rate:g} Hz: channel {ld.channel} carries at most {ld.max_rate:.0f} Hz "
                f"({ld.servos} servos, {ld.bits_per_cycle} bits per cycle at {ld.bitrate} bit/s);"
                " spread the servos over more channels or lower the rate")


class Runtime:
    """One run of one gait on the servos (see the module docstring)."""

    def __init__(self, gait: GaitTable, robot: RobotDescription, calibration: Calibration,
                 bus: Servos, settings: RuntimeSettings | None = None,
                 recorder: Recorder | None = None,
                 clock: Callable[[], float] = time.perf_counter,
                 realtime: bool = True) -> None:
        self.gait = gait
        self.robot = robot
        self.cal = calibration
        self.bus = bus
        self.s = settings or RuntimeSettings()
        self.rec = recorder or NullRecorder()
        self.clock = clock
        self.realtime = realtime  # False: the bus is a simulation that keeps the time itself
        self.period = 1.0 / self.s.rate
        self.step = robot.v_m * self.period
        self.q_min, self.q_max = robot.q_min_array, robot.q_max_array
        act = robot.actuator
        self.kp, self.kd, self.damping_kd = act.run_kp, act.run_kd, act.damping_kd
        self._stop_requested: str | None = None
        self._abort: str | None = None
        self.summary = RunSummary(gait.name, gait.event)
        feet_wp = kinematics.waypoint_feet(gait.waypoints, robot)
        self.summary.travel_per_cycle = cycle_travel(feet_wp, gait.rp_array,
                                                     gait.event == "rotation")
        self._missed = np.zeros(12, dtype=int)
        self._track_bad = 0
        self._waiting = np.zeros(4, dtype=int)
        self._ref_on_target = np.ones(4, dtype=bool)
        self._fresh = np.ones((4, 3), dtype=bool)
        # Optional timing of every gait tick's work (the wait for replies excluded): (wall
        # start, thread CPU of the work, thread CPU of it inside the bus send, wall duration);
        # benchmarks set it to a list.
        self.tick_stats: list[tuple[float, float, float, float]] | None = None
        self._bus_cpu = 0.0
        self._overrun_run = 0
        self._t0 = 0.0
        self._gait_t0: float | None = None
        self._fb = np.zeros((4, 3))

    # ---------------------------------------------------------------- control
    def request_stop(self, why: str = "stop requested") -> None:
        """A controlled stop: finish with four feet down, exit motor mode (first Ctrl-C)."""
        if self._stop_requested is None:
            self._stop_requested = why

    def abort(self, why: str) -> None:
        """The immediate safe stop (second Ctrl-C, SIGTERM)."""
        self._abort = why

    # ------------------------------------------------------------- pre-flight
    def preflight(self) -> np.ndarray:
        """Rate fits the bus, every servo answers, calibration is for this robot.

        Returns the current joint positions (model angles, (4, 3))."""
        check_rate(self.robot, self.s.rate)
        if self.cal.robot is not None and self.cal.robot.get("sha256") != self.robot.sha256:
            raise UserError("the calibration was made for another robot "
                            f"({self.cal.robot.get('name')!r})")
        res = self.bus.read_positions()
        for _ in range(2):
            if not res.missing:
                break
            res = self.bus.read_positions()
        if res.missing:
            self.bus.exit_motor_mode()  # leave none in motor mode
            raise PreflightError(f"no reply from {self.bus.describe_missing(res.missing)}")
        return self.cal.to_model(res.position.reshape(4, 3))

    # -------------------------------------------------------------- one tick
    def _outside(self, q: np.ndarray) -> np.ndarray:
        return np.maximum(np.maximum(self.q_min - q, q - self.q_max), 0.0)

    def _send(self, ref: np.ndarray, prev: np.ndarray, kp: float, kd: float) -> None:
        """Setpoints ``ref`` (model angles) to the servos; :meth:`_wait` collects the
        replies into ``_fb``.

        A setpoint that would leave the joint limits (further out than the last one:
        the move to the start pose may begin outside them) is a fault."""
        out = self._outside(ref)
        worse = (out > 1e-9) & (out > self._outside(prev) + 1e-12)
        if worse.any():
            leg, j = (int(v) for v in np.argwhere(worse)[0])
            raise SafetyFault(f"setpoint {LEGS[leg]} {JOINTS[j]} = {ref[leg, j]:.4f} rad would "
                              f"leave its joint limits [{self.q_min[j]}, {self.q_max[j]}]")
        vel = (ref - prev) * self.s.rate
        raw = self.cal.to_raw(ref).reshape(12)
        raw_v = self.cal.velocity_to_raw(vel).reshape(12)
        c0 = time.thread_time() if self.tick_stats is not None else 0.0
        try:
            self.bus.send(raw, raw_v, kp, kd, 0.0)
        except CodecRangeError as exc:
            raise SafetyFault(f"setpoint not encodable: {exc}") from None
        if self.tick_stats is not None:
            self._bus_cpu = time.thread_time() - c0

    def _feedback(self, res: CycleResult) -> None:
        got = np.isfinite(res.position)
        self._missed = np.where(got, 0, self._missed + 1)
        self.summary.missed_replies += len(res.missing)
        self._fresh = got.reshape(4, 3)
        fb = self.cal.to_model(np.where(got, res.position, np.nan).reshape(4, 3))
        self._fb = np.where(np.isfinite(fb), fb, self._fb)  # keep the last known value
        worst = int(np.argmax(self._missed))
        if self._missed[worst] >= self.s.missed_ticks:
            raise SafetyFault(f"servo {self.bus.map.describe(worst)} missed "
                              f"{self._missed[worst]} replies in a row")

    def _check_tracking(self, ref: np.ndarray) -> None:
        """Tracking error above ``track_tol`` for ``track_time`` (counted in ticks, so a
        stalled process does not look like a stalled joint) is a fault. Only joints that
        replied this tick count: a missing reply is the missed-reply check's business."""
        err = np.where(self._fresh, np.abs(self._fb - ref), 0.0)
        worst = float(err.max())
        self.summary.max_tracking_error = max(self.summary.max_tracking_error, worst)
        self._track_bad = self._track_bad + 1 if worst > self.s.track_tol else 0
        if self._track_bad >= max(1, round(self.s.track_time * self.s.rate)):
            leg, j = (int(v) for v in np.unravel_index(np.argmax(err), (4, 3)))
            raise SafetyFault(f"tracking error of {LEGS[leg]} {JOINTS[j]} above "
                              f"{self.s.track_tol} rad for {self.s.track_time} s")

    def _check_reach(self, ref: np.ndarray, target: np.ndarray, at_target: np.ndarray) -> None:
        """A leg whose reference sits on its waypoint but whose servos do not get there
        within ``reach_timeout`` (in ticks) is a fault: a stuck or blocked joint."""
        waiting = self._ref_on_target & ~at_target
        self._waiting = np.where(waiting, self._waiting + 1, 0)
        late = self._waiting >= max(1, round(self.s.reach_timeout * self.s.rate))
        if late.any():
            leg = int(np.argmax(late))
            j = int(np.argmax(np.abs(self._fb[leg] - target[leg])))
            raise SafetyFault(
                f"tracking error: {LEGS[leg]} did not reach its waypoint within "
                f"{self.s.reach_timeout:g} s ({JOINTS[j]} off by "
                f"{abs(self._fb[leg, j] - target[leg, j]):.3f} rad)")

    def _wait(self, deadline: float) -> float:
        """Collect the servos' replies to this tick's setpoints until the absolute deadline
        ``deadline`` (the next tick's release), then sleep what is left of it; returns the
        release the next tick counts from. A reply not in by then is missing this tick.

        A tick whose work ends past its deadline is an overrun: counted, the replies that
        have arrived are taken, the next tick starts at once, slots wholly missed are
        skipped (the grid stays: no catch-up burst), and an unbroken streak of overruns
        is a fault."""
        if not self.realtime:
            self._feedback(self.bus.collect())
            return deadline
        now = self.clock()
        late = now > deadline
        self._feedback(self.bus.collect(time.perf_counter() + (deadline - now)))
        if late:
            self.summary.overruns += 1
            self._overrun_run += 1
            if self._overrun_run >= self.s.overrun_streak:
                raise SafetyFault(f"{self._overrun_run} overruns in a row at {self.s.rate:g} Hz")
            return deadline + math.floor((now - deadline) / self.period) * self.period
        self._overrun_run = 0
        while (left := deadline - self.clock()) > 0:
            time.sleep(left if left > 0.002 else left / 2 if left > 0.0002 else 0)
        return deadline

    def _check_signals(self) -> None:
        if self._abort is not None:
            raise SafetyFault(self._abort)

    # ------------------------------------------------------------------- run
    def run(self) -> RunSummary:
        """Pre-flight, move to the start pose, run the gait, stop; always ends safe."""
        summ = self.summary
        self._t0 = self.clock()
        try:
            q_now = self.preflight()
        except PreflightError as exc:
            summ.stop, summ.exit_code = f"pre-flight failed: {exc}", EXIT_PREFLIGHT
            summ.faults.append(str(exc))
            self.rec.event(0.0, f"pre-flight failed: {exc}", "error")
            return summ
        in_motor_mode = False
        try:
            self.bus.enter_motor_mode()
            in_motor_mode = True
            self.rec.event(self.clock() - self._t0, "motor mode on")
            self._fb = q_now
            engine = GaitEngine(self.gait.rp)
            legs = np.arange(4)
            start = self.gait.waypoints[legs, engine.k]
            self._move_to(q_now, start)
            self.rec.event(self.clock() - self._t0, "at start pose, four feet down")
            self._run_gait(engine, start.copy())
            summ.stop = summ.stop or "completed"
        except SafetyFault as exc:
            self._safe_stop(str(exc), in_motor_mode)
        except BaseException as exc:  # any exception in the loop: the same safe stop
            self._safe_stop(f"exception: {type(exc).__name__}: {exc}", in_motor_mode)
            if not isinstance(exc, Exception):
                raise
        else:
            self._exit_motor_mode()
        finally:
            end = self.clock()
            summ.total_time = end - self._t0
            if self._gait_t0 is not None:
                summ.gait_time = end - self._gait_t0
                summ.achieved_rate = summ.ticks / summ.gait_time if summ.gait_time > 0 else 0.0
            self.rec.event(summ.total_time, f"run ended: {summ.stop}",
                           "error" if summ.exit_code else "info")
        return summ

    def _move_to(self, q_from: np.ndarray, q_to: np.ndarray) -> None:
        """Bounded-speed move to the start pose, then hold ``settle_time``."""
        ref = np.array(q_from, dtype=float)
        step = self.s.start_speed * self.period
        deadline = self.clock()
        hold = int(self.s.settle_time * self.s.rate)
        while True:
            self._check_signals()
            prev = ref
            ref = motor_step(ref, q_to, step)
            self._send(ref, prev, self.kp, self.kd)
            if np.array_equal(ref, q_to):
                hold -= 1
                if hold <= 0:
                    return
            deadline = self._wait(deadline + self.period)

    def _run_gait(self, engine: GaitEngine, ref: np.ndarray) -> None:
        s, summ = self.s, self.summary
        W = self.gait.waypoints
        legs = np.arange(4)
        target = ref.copy()
        tol = s.reach_tol
        gait_t0 = self._gait_t0 = self.clock()
        summ.overruns = self._overrun_run = 0  # overruns are counted over the gait
        deadline = gait_t0
        tick = 0
        stopping: str | None = None
        stop_since = 0.0
        settle = 0
        t_sent = 0.0
        events: list[EngineEvent] = []
        while True:
            self._check_signals()
            now = self.clock()
            cpu0 = time.thread_time() if self.tick_stats is not None else 0.0
            # Reached: the reference on its waypoint and the servos' replies (collected
            # while waiting for this release) within tol of it. Touch-downs, the supervisor
            # and the engine's advance all go on this one mask.
            self._ref_on_target = np.all(ref == target, axis=1)
            at_target = self._ref_on_target & np.all(np.abs(self._fb - target) < tol, axis=1)
            if tick:
                # 5. the last tick's touch-downs
                events += engine.touch_down(at_target)
                for ev in events:
                    summ.events.append((tick, ev))
                    if ev.kind != "advance":
                        self.rec.event(t_sent, ev.describe())
                summ.cycles = engine.cycles
                self.rec.tick(tick, t_sent, ref, self._fb, engine.grounded, engine.k)
                self._check_tracking(ref)
                self._check_reach(ref, target, at_target)
                if stopping is not None:
                    down = engine.all_grounded() and bool(np.all(at_target))
                    settle = settle + 1 if down else 0
                    if settle >= max(1, int(s.settle_time * s.rate)):
                        summ.stop = f"controlled stop ({stopping})"
                        break
                    if now - stop_since > s.stop_timeout:
                        raise SafetyFault(f"four feet not down {s.stop_timeout:g} s after "
                                          "the stop")
            if stopping is None:
                if self._stop_requested is not None:
                    stopping = self._stop_requested
                elif s.cycles is not None and engine.cycles >= s.cycles:
                    stopping = f"completed {engine.cycles} cycles"
                elif s.duration is not None and now - gait_t0 >= s.duration:
                    stopping = f"duration {s.duration:g} s reached"
                if stopping is not None:
                    stop_since = now
                    self.rec.event(now - self._t0, f"stopping: {stopping}; four feet down")
            # 1-2. the engine, on reference + feedback
            if stopping is not None:
                at_target = at_target & ~engine.grounded  # grounded legs hold; swinging land
            events = engine.advance(at_target)
            moved = engine.moved()
            if moved.any():
                target[moved] = clamp_target(W[legs[moved], engine.k[moved]], self.q_min,
                                             self.q_max)
            # 3. references take one motor-model step, and go to the servos
            prev = ref
            ref = motor_step(ref, target, self.step)
            self._send(ref, prev, self.kp, self.kd)
            t_sent = self.clock() - self._t0
            tick = summ.ticks = tick + 1
            if self.tick_stats is not None:
                self.tick_stats.append((now, time.thread_time() - cpu0, self._bus_cpu,
                                        self.clock() - now))
            # 4. the replies come in while waiting for the next release
            deadline = self._wait(deadline + self.period)

    # ------------------------------------------------------------- stopping
    def _safe_stop(self, reason: str, in_motor_mode: bool) -> None:
        """Damping (kp = 0, small kd) for a moment, then exit motor mode on every servo."""
        summ = self.summary
        summ.faults.append(reason)
        summ.stop = f"safe stop: {reason}"
        summ.exit_code = EXIT_FAULT
        self.rec.event(self.clock() - self._t0, f"FAULT: {reason}; safe stop", "error")
        try:
            if in_motor_mode:
                n = max(1, int(self.s.damping_time * self.s.rate))
                deadline = self.clock()
                hold = self.cal.to_raw(self._fb).reshape(12)
                for _ in range(n):
                    try:
                        self.bus.cycle(hold, 0.0, 0.0, self.damping_kd, 0.0)
                    except Exception:  # noqa: BLE001 - keep damping whatever the bus says
                        pass
                    deadline += self.period
                    while self.realtime and (left := deadline - self.clock()) > 0:
                        time.sleep(min(left, 0.002))
        finally:
            self._exit_motor_mode()

    def _exit_motor_mode(self) -> None:
        """Exit motor mode on every servo; retry those that did not acknowledge."""
        pending = list(range(12))
        for _ in range(3):
            res = self.bus.exit_motor_mode(pending)
            pending = [j for j in pending if j in res.missing]
            if not pending:
                break
        if pending:
            msg = f"no acknowledgement of exit motor mode from {self.bus.describe_missing(pending)}"
            self.summary.faults.append(msg)
            self.rec.event(self.clock() - self._t0, msg, "error")
        else:
            self.rec.event(self.clock() - self._t0, "motor mode off on all 12 servos")


