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
(kp = 0, small kd) for a moment, then exit motor mode on every servo, retried
(send errors included) until ``exit_deadline``. A controlled stop (end of the
last cycle, or a first Ctrl-C) finishes with four feet down first.

Before anything moves, the readings must be a pose the robot can be in
(:mod:`~firmware_tools.runtime.plausibility`). While running, a gap between two
commands longer than the servos' watchdog (the host stalled: the servos have
gone limp) ends the run in the safe stop; motor mode is never re-entered.

Late replies: MIT replies carry no sequence number, so a reply taken in a
tick's window may be a late answer to an earlier command. Two rules catch a
servo that answers late: a servo that falls silent for ``late_gap`` ticks or
more and then answers again is a judged warning (its replies may be that many
ticks late); and after the exits, the runtime listens for ``quiet_time``: with
nothing being sent, a servo that still replies (beyond the acks of retried
exits) was answering late all along, which is a fault.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Protocol

import numpy as np

from firmware_tools import JOINTS, LEGS
from firmware_tools.calibration.file import Calibration
from firmware_tools.io.errors import UserError
from firmware_tools.model import kinematics
from firmware_tools.model.engine import EngineEvent, GaitEngine
from firmware_tools.model.events import event_spec
from firmware_tools.model.fingerprint import match_robot
from firmware_tools.model.fitness import cycle_travel
from firmware_tools.model.gait import GaitTable
from firmware_tools.model.load import StanceFeedForward
from firmware_tools.model.motor import MOTIONS, clamp_target, motion_step, motor_step
from firmware_tools.model.robot import RobotDescription
from firmware_tools.runtime.plausibility import (
    CalibrationRefused,
    check_calibration,
    check_feet,
    check_feet_at_start,
    check_rate_against_watchdog,
    plan_start,
    start_bounds,
)
from firmware_tools.runtime.settings import RuntimeSettings
from firmware_tools.runtime.stop import StopResult, safe_stop
from firmware_tools.runtime.summary import (
    EXIT_FAULT,
    EXIT_OK,
    EXIT_PREFLIGHT,
    EXIT_UNACKED,
    Judged,
    RunSummary,
)
from firmware_tools.runtime.supervisor import (
    LivelockWatch,
    PreflightError,
    SafetyFault,
    ServoHealth,
    Supervisor,
    nominal_stance_ticks,
)
from firmware_tools.servos.base import CycleResult, Servos, SetpointError
from firmware_tools.sim.reference import nominal_stance_steps

__all__ = ["EXIT_FAULT", "EXIT_OK", "EXIT_PREFLIGHT", "EXIT_UNACKED", "NullRecorder",
           "PreflightError",
           "Recorder", "RunSummary", "Runtime", "RuntimeSettings", "SafetyFault"]


class Recorder(Protocol):
    """Where a run is logged (rerun, or nothing): called from the loop, must be cheap."""

    def tick(self, tick: int, t: float, setpoint: np.ndarray, feedback: np.ndarray,
             grounded: np.ndarray, targets: np.ndarray) -> None: ...

    def event(self, t: float, text: str, level: str = "info") -> None: ...

    def close(self) -> None: ...

    # Optional: ``motion(t, setpoint, feedback, phase)``, a tick outside the gait (the
    # start-pose move, the safe stop's damping, the exit's replies); a recorder without
    # it gets only the gait's ticks and the events.


class NullRecorder:
    def tick(self, *args: object) -> None:
        pass

    def event(self, *args: object, **kwargs: object) -> None:
        pass

    def close(self) -> None:
        pass


class Runtime:
    """One run of one gait on the servos (see the module docstring)."""

    def __init__(self, gait: GaitTable, robot: RobotDescription, calibration: Calibration,
                 bus: Servos, settings: RuntimeSettings | None = None,
                 recorder: Recorder | None = None,
                 clock: Callable[[], float] = time.perf_counter,
                 realtime: bool = True, feet_check: bool = False) -> None:
        self.gait = gait
        # The robot rests on its four feet on a floor before the run (the real robot, the
        # emulated one): pre-flight runs the feet test (plausibility.check_feet) before
        # anything moves and again at the start pose. Off where the transport places the
        # robot itself (the physics starts it at the gait's start pose).
        self.feet_check = feet_check
        self.robot = robot
        self.cal = calibration
        self.bus = bus
        self.s = settings or RuntimeSettings()
        self.rec = recorder or NullRecorder()
        self.clock = clock
        self.realtime = realtime  # False: the bus is a simulation that keeps the time itself
        self.period = 1.0 / self.s.rate
        self.step = robot.v_m * self.period
        self._motion_code = MOTIONS[gait.motion]  # how the references move (SPEC §3)
        self.q_min, self.q_max = robot.q_min_array, robot.q_max_array
        act = robot.actuator
        self.kp, self.kd, self.damping_kd = act.run_kp, act.run_kd, act.damping_kd
        # The stance legs' load as the law's feed-forward torque (model/load.py).
        self._feedforward = StanceFeedForward(robot)
        self._all_down = np.ones(4, dtype=bool)
        self._stop_requested: str | None = None
        self._abort: str | None = None
        self.summary = RunSummary(gait.name, gait.event)
        feet_wp = kinematics.waypoint_feet(gait.waypoints, robot)
        self.summary.travel_per_cycle = cycle_travel(feet_wp, gait.rp_array,
                                                     event_spec(gait.event).travel,
                                                     gait.phases)
        self.supervisor = Supervisor(self.s, bus.map.describe)
        # A live view of the run (the CLI's status line): called every ``status_every``
        # ticks with :meth:`status`; must be cheap.
        self.on_status: Callable[[dict], None] | None = None
        self.status_every = max(1, round(0.25 * self.s.rate))
        self.bounds = start_bounds(robot)
        self.health = ServoHealth(bus.map.describe, bus.describe_faults,
                                  self.bounds.warn_temperature)
        stance = nominal_stance_ticks(nominal_stance_steps(gait, robot), robot.dt, self.s.rate)
        self.livelock = LivelockWatch(stance, self.s.livelock_factor, gait.phases)
        self._ref_on_target = np.ones(4, dtype=bool)
        self._fresh = np.ones((4, 3), dtype=bool)
        # Optional timing of every gait tick's work (the wait for replies excluded): (wall
        # start, thread CPU of the work, thread CPU of it inside the bus send, wall duration);
        # benchmarks set it to a list.
        self.tick_stats: list[tuple[float, float, float, float]] | None = None
        self._bus_cpu = 0.0
        self._t0 = 0.0
        self._gait_t0: float | None = None
        self._fb = np.zeros((4, 3))
        self.watchdog = act.watchdog
        self._last_send: float | None = None
        self._start: np.ndarray | None = None
        # The last gait setpoint sent whose tick is not recorded yet: a fault found in its
        # replies puts it in the recording from the safe stop.
        self._unrecorded: np.ndarray | None = None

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

        Returns the current joint positions (model angles, (4, 3)). Also: the rate is
        well above the servos' watchdog, the calibration names this robot and keeps
        every joint range encodable, and the readings are a plausible pose a short move
        from the start pose (a reading wrapped by a turn is taken the short way: the
        calibration used from here on is the adjusted one). A refusal leaves the servos
        limp (they are told to exit motor mode) and nothing moved."""
        self.bus.check_rate(self.s.rate)
        check_rate_against_watchdog(self.s.rate, self.watchdog)
        match = match_robot(self.cal.robot, self.robot, "calibration")
        if not match.ok:  # (loading it said so already; a calibration built in code too)
            raise UserError(f"{self.cal.source or 'the calibration'}: {match.field}: "
                            f"{match.problem}")
        try:
            check_calibration(self.cal, self.robot)
        except CalibrationRefused as exc:
            raise PreflightError(str(exc)) from None
        try:
            res = self.bus.read_positions()
            for _ in range(2):
                if not res.missing:
                    break
                res = self.bus.read_positions()
        except Exception as exc:  # noqa: BLE001 - a send error: nothing moved, say so
            self._limp()
            raise PreflightError(f"cannot read the servos: {type(exc).__name__}: {exc}"
                                 ) from None
        if res.missing:
            self._limp()  # leave none in motor mode
            raise PreflightError(f"no reply from {self.bus.describe_missing(res.missing)}")
        try:
            plan = plan_start(res.position, self.cal, self.robot, self._start_pose())
            if self.feet_check:
                check_feet(plan.q_now, self.robot, self.bounds)
        except PreflightError:
            self._limp()
            raise
        for note in plan.notes:
            self._event(self.clock() - self._t0, note, "warn")
            self.summary.warnings.append(note)
        self.cal = plan.calibration
        return plan.q_now

    def _start_pose(self) -> np.ndarray:
        if self._start is None:
            engine = GaitEngine.for_gait(self.gait)
            self._start = self.gait.waypoints[np.arange(4), engine.k].copy()
        return self._start

    def _limp(self) -> None:
        """Exit motor mode on every servo, whatever the bus says (pre-flight refusals)."""
        try:
            self.bus.exit_motor_mode()
        except Exception:  # noqa: BLE001, S110 - nothing was moved; the refusal is the news
            pass

    def _motion(self, setpoint: np.ndarray | None, feedback: np.ndarray | None,
                phase: str) -> None:
        """A tick outside the gait to the recorder (if it takes them); never raises."""
        motion = getattr(self.rec, "motion", None)
        if motion is None:
            return
        try:
            motion(self.clock() - self._t0, setpoint, feedback, phase)
        except Exception:  # noqa: BLE001, S110 - logging must never stop the robot
            pass

    def _event(self, t: float, text: str, level: str = "info") -> None:
        """An event to the recorder; a recorder that fails must not stop the safe stop."""
        try:
            self.rec.event(t, text, level)
        except Exception:  # noqa: BLE001, S110 - logging must never stop the robot
            pass

    # -------------------------------------------------------------- one tick
    def _outside(self, q: np.ndarray) -> np.ndarray:
        return np.maximum(np.maximum(self.q_min - q, q - self.q_max), 0.0)

    def _send(self, ref: np.ndarray, prev: np.ndarray, kp: float, kd: float,
              stance: np.ndarray | None = None) -> None:
        """Setpoints ``ref`` (model angles) to the servos, with the ``stance`` legs' share
        of the weight as feed-forward torque (all four when None: the robot stands on
        its feet before the gait); :meth:`_wait` collects the replies into ``_fb``.

        A setpoint that would leave the joint limits (further out than the last one:
        the move to the start pose may begin outside them) is a fault."""
        out = self._outside(ref)
        worse = (out > 1e-9) & (out > self._outside(prev) + 1e-12)
        if worse.any():
            leg, j = (int(v) for v in np.argwhere(worse)[0])
            raise SafetyFault(f"setpoint {LEGS[leg]} {JOINTS[j]} = {ref[leg, j]:.4f} rad would "
                              f"leave its joint limits [{self.q_min[j]}, {self.q_max[j]}]")
        now = self.clock()
        if self._last_send is not None and now - self._last_send > self.watchdog:
            raise SafetyFault(
                f"host stall: {now - self._last_send:.3f} s without a command, longer than "
                f"the servos' watchdog ({self.watchdog:g} s): they may have gone limp; "
                "motor mode is not re-entered")
        vel = (ref - prev) * self.s.rate
        raw = self.cal.to_raw(ref).reshape(12)
        raw_v = self.cal.velocity_to_raw(vel).reshape(12)
        tau = self.cal.torque_to_raw(
            self._feedforward(ref, self._all_down if stance is None else stance)).reshape(12)
        c0 = time.thread_time() if self.tick_stats is not None else 0.0
        try:
            self.bus.send(raw, raw_v, kp, kd, tau)
        except SetpointError as exc:
            raise SafetyFault(f"setpoint not encodable: {exc}") from None
        except Exception as exc:
            raise SafetyFault(f"send error: {type(exc).__name__}: {exc}") from None
        self._last_send = self.clock()
        if self.tick_stats is not None:
            self._bus_cpu = time.thread_time() - c0

    def _feedback(self, res: CycleResult) -> None:
        got = np.isfinite(res.position)
        self.summary.missed_replies += len(res.missing)
        self._fresh = got.reshape(4, 3)
        fb = self.cal.to_model(np.where(got, res.position, np.nan).reshape(4, 3))
        self._fb = np.where(np.isfinite(fb), fb, self._fb)  # keep the last known value
        self.supervisor.replies(got)
        self.health.check(res.temperature, res.faults, self._warn)

    def status(self, elapsed: float) -> dict:
        """How the run goes: cycle, achieved rate, overruns, missed replies, the worst
        tracking error, the hottest servo, the time left (when it is known)."""
        summ, s = self.summary, self.s
        left = None
        if s.duration is not None:
            left = max(0.0, s.duration - elapsed)
        elif s.cycles is not None and summ.cycles:
            left = max(0.0, (s.cycles - summ.cycles) * elapsed / summ.cycles)
        hot = self.health.hottest
        return {"cycle": summ.cycles, "elapsed": elapsed,
                "rate": summ.ticks / elapsed if elapsed > 0 else 0.0,
                "overruns": summ.overruns, "missed": summ.missed_replies,
                "worst_tracking": self.supervisor.max_tracking_error, "left": left,
                "hottest": (self.bus.map.joint_name(hot[0]), hot[1]) if hot else None}

    def _warn(self, text: str) -> None:
        """A judged warning: in the summary and the recording, the run goes on."""
        if text not in self.summary.warnings:
            self.summary.warnings.append(text)
            self._event(self.clock() - self._t0, text, "warn")

    def _judge(self) -> None:
        """A run that completed is judged on its whole-run fractions of missed replies and
        overruns against the robot description's ``runtime`` thresholds (``self.bounds``):
        a warning above ``warn_*``, a fault (exit 3) above ``fault_*``. The figures and
        their thresholds go into the summary, whose verdict line states them."""
        summ, b = self.summary, self.bounds
        summ.track_limit = (self.s.track_tol, self.s.track_time)
        if summ.ticks == 0:
            return
        robots = start_bounds(self.robot)  # the robot's own, when these were loosened
        for what, frac, warn, fault, own in (
                ("missed replies", summ.missed_replies / (12 * summ.ticks), b.warn_missed,
                 b.fault_missed, robots.fault_missed),
                ("overruns", summ.overruns / summ.ticks, b.warn_overruns, b.fault_overruns,
                 robots.fault_overruns)):
            note = (f"the emulated bus's; {own:.0%} on a real one" if fault > own else "")
            judged = Judged(what, frac, warn, fault, note)
            summ.judged.append(judged)
            if judged.level == "fault":
                msg = (f"{what}: {frac:.1%} of the run, above the fault threshold {fault:.0%} "
                       f"({note or 'runtime section of the robot description'})")
                summ.faults.append(msg)
                summ.fail(EXIT_FAULT)
                self._event(self.clock() - self._t0, msg, "error")
            elif judged.level == "warning":
                self._warn(f"{what}: {frac:.1%} of the run, above the warning level {warn:.0%} "
                           f"(a fault above {fault:.0%}{', ' + note if note else ''})")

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
        self.supervisor.overrun(late)
        if late:
            self.summary.overruns += 1
            return deadline + math.floor((now - deadline) / self.period) * self.period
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
            self._event(0.0, f"pre-flight failed: {exc}", "error")
            self._event(self.clock() - self._t0, f"run ended: {summ.stop}", "error")
            return summ
        in_motor_mode = False
        try:
            in_motor_mode = True  # from the first enter frame on, a stop must exit
            self.bus.enter_motor_mode()
            self._last_send = self.clock()
            self.rec.event(self.clock() - self._t0, "motor mode on")
            self._fb = q_now
            engine = GaitEngine.for_gait(self.gait)
            start = self._start_pose()
            self._move_to(q_now, start)
            if self.feet_check:
                try:
                    check_feet_at_start(self._fb, start, self.robot, self.bounds)
                except PreflightError as exc:
                    raise SafetyFault(f"pre-flight at the start pose: {exc}") from None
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
            summ.warnings[:0] = [w for w in self.supervisor.warnings if w not in summ.warnings]
            if summ.exit_code in (EXIT_OK, EXIT_UNACKED):
                self._judge()  # before the end is timed: "run ended" stays the last event
            end = self.clock()
            summ.total_time = end - self._t0
            if self._gait_t0 is not None:
                summ.gait_time = end - self._gait_t0
                summ.achieved_rate = summ.ticks / summ.gait_time if summ.gait_time > 0 else 0.0
            ended = f"run ended: {summ.stop}"
            if summ.exit_code != EXIT_OK and summ.faults and summ.faults[-1] not in ended:
                ended += f" ({summ.faults[-1]})"
            self._event(summ.total_time, ended, "error" if summ.exit_code else "info")
        return summ

    def _move_to(self, q_from: np.ndarray, q_to: np.ndarray) -> None:
        """Bounded-speed move to the start pose, then hold ``settle_time``."""
        ref = np.array(q_from, dtype=float)
        step = self.s.start_speed * self.period
        deadline = self.clock()
        hold = int(self.s.settle_time * self.s.rate)
        far = np.abs(np.asarray(q_to) - ref)
        leg, j = np.unravel_index(int(np.argmax(far)), far.shape)
        self._event(self.clock() - self._t0,
                    f"start-pose move: largest {far.max():.3f} rad ({LEGS[leg]} {JOINTS[j]}) "
                    f"at {self.s.start_speed:g} rad/s, then hold {self.s.settle_time:g} s")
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
            self._motion(ref, self._fb, "start")

    def _run_gait(self, engine: GaitEngine, ref: np.ndarray) -> None:
        s, summ = self.s, self.summary
        W = self.gait.waypoints
        legs = np.arange(4)
        target = ref.copy()
        tol = s.reach_tol
        gait_t0 = self._gait_t0 = self.clock()
        summ.overruns = self.supervisor.overrun_run = 0  # overruns and missed replies are
        summ.missed_replies = 0  # counted over the gait (the ticks they are judged against)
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
                self._unrecorded = None
                self.supervisor.tracking(self._fb, ref, self._fresh)
                summ.max_tracking_error = self.supervisor.max_tracking_error
                self.supervisor.reach(self._ref_on_target, at_target, self._fb, target)
                if stopping is None:  # a controlled stop holds four feet down on purpose
                    self.livelock.tick(engine.grounded, at_target, s.rate,
                                       self._ref_on_target & ~at_target)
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
            events = engine.advance(at_target, hold=stopping is not None)
            moved = engine.moved()
            if moved.any():
                target[moved] = clamp_target(W[legs[moved], engine.k[moved]], self.q_min,
                                             self.q_max)
            # 3. references take one motor-model step, and go to the servos
            prev = ref
            ref = motion_step(ref, target, self.step, self._motion_code)
            self._send(ref, prev, self.kp, self.kd, engine.grounded)
            t_sent = self.clock() - self._t0
            self._unrecorded = ref  # until its replies are recorded with it
            tick = summ.ticks = tick + 1
            if self.on_status is not None and tick % self.status_every == 0:
                self.on_status(self.status(now - gait_t0))
            if self.tick_stats is not None:
                self.tick_stats.append((now, time.thread_time() - cpu0, self._bus_cpu,
                                        self.clock() - now))
            # 4. the replies come in while waiting for the next release
            deadline = self._wait(deadline + self.period)

    # ------------------------------------------------------------- stopping
    def _safe_stop(self, reason: str, in_motor_mode: bool) -> None:
        """Damping (kp = 0, small kd) for a moment, then exit motor mode on every servo
        (:func:`~firmware_tools.runtime.stop.safe_stop`, the one ``servos jog`` ends in)."""
        summ = self.summary
        summ.faults.append(reason)
        summ.stop = f"safe stop: {reason}"
        summ.fail(EXIT_FAULT)
        self._event(self.clock() - self._t0, f"FAULT: {reason}; safe stop", "error")
        if self._unrecorded is not None:
            self._motion(self._unrecorded, self._fb, "fault")
            self._unrecorded = None
        if in_motor_mode:
            held = self._fb.copy()
            self._stop(self.cal.to_raw(held).reshape(12), held)
        else:
            self._stop(None, None)

    def _stop(self, hold: np.ndarray | None, held: np.ndarray | None) -> None:
        """The safe stop on the bus (damping at ``hold`` unless None, then the exits),
        recorded, and what it left judged into the summary."""
        def on_reply(res: CycleResult | None, phase: str) -> None:
            self._motion(held if phase == "damping" else None, self._model_feedback(res),
                         phase)

        safe_stop(self.bus, self.s, hold, self.damping_kd, self.clock, self.realtime,
                  on_reply=on_reply, say=lambda text: self._event(self.clock() - self._t0, text),
                  on_result=self._judge_stop)

    def _model_feedback(self, res: CycleResult | None) -> np.ndarray | None:
        """Model angles (4, 3) of a reply set (NaN where none), for the recording."""
        if res is None or res.position is None:
            return None
        try:
            return self.cal.to_model(np.asarray(res.position, dtype=float).reshape(4, 3))
        except Exception:  # noqa: BLE001 - only for the recording
            return None

    def _exit_motor_mode(self) -> None:
        """Exit motor mode on every servo, no damping (the end of a controlled stop)."""
        self._stop(None, None)

    def _judge_stop(self, result: StopResult) -> None:
        """What the stop left, into the summary: the servos still silent at
        ``exit_deadline`` are named and the exit code says so (5); servos that kept
        replying ``quiet_time`` after the last command were late all along (a fault;
        see the module docstring)."""
        s, summ = self.s, self.summary
        pending, late, last = result.unacknowledged, result.late, result.error
        t = self.clock() - self._t0
        if late:
            msg = (f"late replies from {self.bus.describe_missing(late)}: replies kept "
                   f"coming {s.quiet_time:g} s after the last command, so its feedback "
                   "during the run was old (a reply taken as current was a late one)")
            summ.faults.append(msg)
            summ.fail(EXIT_FAULT)
            self._event(t, msg, "error")
        if pending:
            summ.unacknowledged = list(pending)
            msg = (f"no acknowledgement of exit motor mode from "
                   f"{self.bus.describe_missing(pending)} within {s.exit_deadline:g} s")
            if last:
                msg += f" (last send error: {last})"
            msg += ": it may still be in motor mode; check the robot"
            summ.faults.append(msg)
            summ.fail(EXIT_UNACKED)
            if not summ.stop.startswith("safe stop"):
                summ.stop = f"{summ.stop or 'stopped'}, exit motor mode not acknowledged"
            self._event(t, msg, "error")
        else:
            self._event(t, "motor mode off on all 12 servos")
