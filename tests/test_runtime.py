"""The runtime: parity with the simulator, every safety stop, pre-flight, signals.

Everything that can runs on simulated time through the ideal servos of
``hil/ideal.py`` (the clock moves one period per command, the servos are where
they were told): the same ticks on every machine, loaded or not, so the
assertions are exact (the tick a fault fires at, its reason) and nothing is
retried. The threaded emulator (``hil/emulator.py``, real time, real CAN frames)
keeps a small smoke set, with bounds loose enough that a loaded host cannot
trip them: a run completes, a dead servo ends in the safe stop with exit frames
for all 12, and the signals of the command line.

Tick arithmetic used below (the servos start on the gait's start pose):

* the move to the start pose is ``MOVE = int(settle_time * rate)`` commands (the
  first lands on the pose, then it is held), so gait tick ``g``'s command is
  the ideal servos' tick ``MOVE + g``;
* gait tick ``g`` is the ``g``-th command of the gait (``summary.ticks`` counts
  them); its replies are judged at the start of the next loop pass, where the
  recorder logs it as tick ``g``;
* the safe stop sends ``int(damping_time * rate)`` damping commands (kp = 0).
"""

from __future__ import annotations

import copy
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import can
import numpy as np
import pytest
import yaml

import firmware_tools.runtime.loop as runtime_mod
import firmware_tools.sim.reference as reference_mod
from firmware_tools.calibration.file import random_mounting
from firmware_tools.cli import main as cli_main
from firmware_tools.cli.run import _with_signals
from firmware_tools.model.gait import load_gait, stance_run
from firmware_tools.model.robot import DEFAULT_ROBOT_PATH, robot_from_dict
from firmware_tools.recording.rerun import RunRecorder, read_rrd, scalar_series, text_log
from firmware_tools.runtime.loop import (
    EXIT_FAULT,
    EXIT_OK,
    EXIT_PREFLIGHT,
    Runtime,
    RuntimeSettings,
)
from firmware_tools.runtime.plausibility import emulated_bounds
from firmware_tools.servos import factory
from firmware_tools.servos.canbus import CanTrace, ServoBus
from firmware_tools.servos.mit import EXIT_MOTOR_MODE
from firmware_tools.sim.reference import simulate
from hil.emulator import EmulatedRobot
from hil.ideal import IdealServos, SimulatedClockStall
from tests.conftest import GAITS, REPO_ROOT

EXIT_ALL = ["exit"] * 12
# A controlled stop's and a fault's moments are reported in simulated seconds: sums of
# periods, equal to tick * period within float rounding.
T_TOL = 1e-9


class Log:
    """A recorder that keeps everything in memory (and passes it on to ``inner``)."""

    def __init__(self, inner=None):
        self.inner = inner
        self.ticks: list[tuple[int, float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        self.events: list[tuple[float, str, str]] = []

    def tick(self, tick, t, setpoint, feedback, grounded, targets):
        self.ticks.append((tick, t, setpoint.copy(), feedback.copy(), grounded.copy(),
                           targets.copy()))
        if self.inner is not None:
            self.inner.tick(tick, t, setpoint, feedback, grounded, targets)

    def event(self, t, text, level="info"):
        self.events.append((t, text, level))
        if self.inner is not None:
            self.inner.event(t, text, level)

    def close(self):
        if self.inner is not None:
            self.inner.close()

    @property
    def texts(self) -> list[str]:
        return [t for _, t, _ in self.events]


def start_pose(gait):
    """Where the engine starts each leg (SPEC §5: group A at s0, group B at s1)."""
    s0, s1 = stance_run(gait.rp)
    return gait.waypoints[np.arange(4), np.where(np.array([0, 1, 1, 0]) == 0, s0, s1)]


def move_ticks(settings: RuntimeSettings) -> int:
    return int(settings.settle_time * settings.rate)


def damping_ticks(settings: RuntimeSettings) -> int:
    return max(1, int(settings.damping_time * settings.rate))


def ideal_run(robot, gait, settings, setup=None, recorder=None, seed=3, realtime=False):
    """Run ``gait`` on ideal servos (a random mounting: replies are raw servo units) that
    start on its start pose. ``setup(servos, runtime)`` injects faults first.

    ``realtime=False`` as for the MuJoCo bus: the loop takes the transport's time as it
    comes. ``realtime=True`` (the overrun tests) has the loop compare its deadlines with
    the simulated clock: it never sleeps (the clock is on the deadline after every
    command: the same sum of periods) and counts overruns when the clock jumps."""
    cal = random_mounting(np.random.default_rng(seed), robot)
    servos = IdealServos(robot, settings.rate, initial=cal.to_raw(start_pose(gait)).reshape(12))
    log = Log(recorder)
    rt = Runtime(gait, robot, cal, servos, settings, log, clock=servos.clock,
                 realtime=realtime)
    if setup is not None:
        setup(servos, rt)
    summary = rt.run()
    log.close()
    return summary, servos, log


def assert_safe_stop(summary, servos, log, settings, reason, ticks):
    """The run ended in the safe stop for ``reason`` after ``ticks`` gait commands: exit 3,
    that many commands, then the damping ones (kp = 0), then every servo told to exit
    motor mode last; the log ends with the reason."""
    assert summary.stop == f"safe stop: {reason}"
    assert summary.exit_code == EXIT_FAULT and summary.faults[0] == reason
    assert summary.ticks == ticks
    n_damp = damping_ticks(settings)
    assert len(servos.commands) == move_ticks(settings) + ticks + n_damp
    damping = servos.commands[-n_damp:]
    kd = servos.actuator.damping_kd
    assert all(np.all(c.kp == 0.0) and np.all(c.kd == kd) and np.all(c.velocity == 0.0)
               for c in damping)
    assert servos.last_frames() == EXIT_ALL and not servos.motor_mode.any()
    fault = next(i for i, (_, t, _) in enumerate(log.events) if t.startswith("FAULT"))
    assert log.events[fault][1:] == (f"FAULT: {reason}; safe stop", "error")
    # the last event is the end, with the reason (and a later fault, such as an exit not
    # acknowledged, after it in brackets)
    end, level = log.events[-1][1:]
    assert level == "error" and end.startswith(f"run ended: safe stop: {reason}"), end


def sim_steps(gait, robot):
    """The reference simulator's steps; ``q(n)`` is the joints after step n (q(0): start)."""
    steps = []
    ev = simulate(gait, robot, on_step=steps.append)
    assert ev.valid and [s.n for s in steps] == list(range(1, len(steps) + 1))
    start = start_pose(gait)
    return ev, steps, (lambda n: start if n == 0 else steps[n - 1].q)


# ---------------------------------------------------------- the ideal servos


def test_ideal_servos_keep_simulated_time_and_answer_as_told(robot):
    sv = IdealServos(robot, 200.0, initial=np.arange(12.0))
    np.testing.assert_array_equal(sv.read_positions().position, np.arange(12.0))
    sv.enter_motor_mode()
    assert sv.clock() == 0.0 and sv.ticks == 0 and sv.motor_mode.all()  # no time passed
    sv.inject(1, "late", ticks=2)
    sv.inject(2, "stuck", at=2)
    sv.inject(3, "dead", at=3)
    for k in range(1, 5):
        res = sv.cycle(np.full(12, 10.0 * k), kp=1.0)
        assert sv.ticks == k and sv.clock() == pytest.approx(k * 0.005, abs=1e-15)
        assert res.position[0] == 10.0 * k  # ideal: the commanded position
        assert res.position[1] == (10.0 * (k - 2) if k > 2 else 1.0)  # two commands back
        assert res.position[2] == (10.0 if k >= 2 else 10.0 * k)  # froze where it was
        assert (3 in res.missing) == (k >= 3) and np.isnan(res.position[3]) == (k >= 3)
    assert sv.exit_motor_mode().missing == [3]  # it got the frame; only its reply is lost
    t_lost = 4 * 0.005 + robot.actuator.reply_timeout  # waited for the lost reply
    assert sv.clock() == pytest.approx(t_lost, abs=1e-15)
    assert sv.last_frames() == EXIT_ALL and not sv.motor_mode.any()
    assert sv.frames[0] == ["read", "enter", "command", "exit"]
    sv.jump(5, 1.5)
    sv.send(np.zeros(12))
    assert sv.clock() == pytest.approx(t_lost + 0.005 + 1.5 * 0.005, abs=1e-15)
    with pytest.raises(SimulatedClockStall):  # a loop waiting for wall-clock time
        for _ in range(IdealServos.max_reads_between_sends + 1):
            sv.clock()


# ------------------------------------------------------------------ parity


@pytest.mark.parametrize("name", ["trot-sprint", "trot-rotation", "sprint", "rotation",
                                  "sprint-dynamic", "rotation-dynamic"])
def test_parity_with_the_simulator_tick_for_tick(robot, name):
    """On ideal servos at the simulator's rate (1 / dt) the run's engine events are the
    simulator's, event for event and tick for tick, through the first cycle.

    The mapping: the simulator's step n advances on ``reached(q(n-1))``, moves, then
    decides touch-downs on ``reached(q(n))``. The runtime's n-th command carries q(n) (the
    same motor-model step from the same targets); its replies (ideal: q(n) again) are
    judged at the start of the next loop pass, which decides the touch-downs of step n and
    the advances of step n+1 on the same mask, and logs both with tick n. So the runtime's
    events of tick n are the simulator's events of step n, in the same order (advances,
    then touch-downs, then "cycle"). "reached" is exact equality in the simulator and
    "reference on target (exact) and feedback within reach_tol" in the runtime: with ideal
    feedback (equal up to the calibration's round trip, ~1e-16 rad) they agree.
    """
    gait = load_gait(GAITS / f"{name}.yaml", robot)
    ev, steps, _ = sim_steps(gait, robot)
    sim = [(s.n, e.kind, e.leg, e.waypoint) for s in steps for e in s.events]
    rate = 1.0 / robot.dt
    assert rate == 200.0
    summary, servos, _ = ideal_run(robot, gait, RuntimeSettings(rate=rate, cycles=1))
    assert summary.exit_code == EXIT_OK and summary.stop == "controlled stop (completed 1 cycles)"
    run = [(n, e.kind, e.leg, e.waypoint) for n, e in summary.events]
    cycle_tick = next(n for n, kind, _, _ in run if kind == "cycle")
    assert cycle_tick == ev.steps == len(steps)
    assert [x for x in run if x[0] <= cycle_tick] == sim
    assert summary.missed_replies == 0 and summary.max_tracking_error < 1e-12
    # the loop timing itself on the simulated clock: the same run, and never late
    timed, _, _ = ideal_run(robot, gait, RuntimeSettings(rate=rate, cycles=1), realtime=True)
    assert timed.events == summary.events and timed.overruns == 0
    assert servos.last_frames() == EXIT_ALL and not servos.motor_mode.any()


def test_runs_at_another_rate_are_deterministic(robot, trot_sprint):
    """At 400 Hz the simulator is not the reference any more (its dt is 5 ms), but the run
    is still deterministic: two runs (two mountings) give the same events and ticks. A
    cycle takes a little under twice the ticks of the 200 Hz one: half the motor step per
    tick, and the one tick a leg waits for its feedback at each waypoint is half as long
    (trot-sprint: 82 against 43)."""
    a, _, _ = ideal_run(robot, trot_sprint, RuntimeSettings(rate=400.0, cycles=2))
    b, _, _ = ideal_run(robot, trot_sprint, RuntimeSettings(rate=400.0, cycles=2), seed=9)
    assert a.exit_code == EXIT_OK and a.events == b.events and a.cycles == 2
    c200 = next(n for n, e in ideal_run(robot, trot_sprint, RuntimeSettings(cycles=1))[0].events
                if e.kind == "cycle")
    c400 = next(n for n, e in a.events if e.kind == "cycle")
    assert 1.8 * c200 <= c400 < 2 * c200


# ------------------------------------------------------------ safety stops


def test_dead_servo_is_a_safe_stop_after_missed_ticks(robot, trot_sprint):
    s = RuntimeSettings(cycles=20)
    g = 30
    summary, servos, log = ideal_run(
        robot, trot_sprint, s, lambda sv, rt: sv.inject(4, "dead", at=move_ticks(s) + g))
    reason = f"servo FR q2 (id 5 on can0) missed {s.missed_ticks} replies in a row"
    # the replies to gait ticks g, g+1, ... are missing: the missed_ticks-th is g + 19's
    assert_safe_stop(summary, servos, log, s, reason, g + s.missed_ticks - 1)
    nack = "no acknowledgement of exit motor mode from FR q2 (id 5 on can0)"
    assert len(summary.faults) == 2 and summary.faults[1].startswith(nack), summary.faults
    assert log.events[-2][1].startswith(nack) and log.events[-2][2] == "error"
    # told again and again until the exit deadline; it never acknowledged
    assert servos.frames[4][-3:] == ["exit"] * 3
    assert summary.missed_replies == s.missed_ticks  # the damping's replies are not judged


def first_wait(steps, q, leg, j, g, tol):
    """With joint (leg, j) frozen from gait tick g at q(g-1): the first tick n >= g whose
    reference sits on the leg's target while the frozen joint is not within ``tol`` of it
    (before that the run is the simulator's). Returns n, the frozen value and the target."""
    p = q(g - 1)[leg, j]
    for s in steps[g - 1:]:
        if np.array_equal(s.q[leg], s.target[leg]) and abs(p - s.target[leg, j]) >= tol:
            return s.n, p, s.target[leg, j]
    raise AssertionError("the frozen joint reaches every waypoint of the first cycle")


def test_stuck_joint_is_a_safe_stop_after_the_reach_timeout(robot, trot_sprint):
    s = RuntimeSettings(cycles=20, track_tol=10.0)  # only the reach check can fire
    g, leg, j = 20, 0, 0  # FL q1
    _, steps, q = sim_steps(trot_sprint, robot)
    n, p, target = first_wait(steps, q, leg, j, g, s.reach_tol)
    summary, servos, log = ideal_run(
        robot, trot_sprint, s, lambda sv, rt: sv.inject(3 * leg + j, "stuck", at=move_ticks(s) + g))
    m = re.fullmatch(r"safe stop: tracking error: FL did not reach its waypoint within 1 s "
                     r"\(q1 off by (\d\.\d{3}) rad\)", summary.stop)
    assert m, summary.stop
    assert float(m[1]) == pytest.approx(abs(p - target), abs=5e-4)
    # waiting from tick n; the reach_timeout-th tick of it is n + 199
    assert_safe_stop(summary, servos, log, s, summary.stop[len("safe stop: "):],
                     n + s.ticks(s.reach_timeout) - 1)
    assert np.all(servos.position[0] == servos.commands[move_ticks(s) + g - 2].position[0])


def test_tracking_error_above_its_bound_for_its_time_is_a_safe_stop(robot, trot_sprint):
    s = RuntimeSettings(cycles=20, track_tol=0.04, track_time=0.05, reach_timeout=100.0)
    g, leg, j = 20, 0, 2  # FL q3
    _, steps, q = sim_steps(trot_sprint, robot)
    n, p, target = first_wait(steps, q, leg, j, g, s.reach_tol)
    # the error of tick i is |frozen - reference|: the simulator's q(i) until the leg waits
    # at tick n, then its target; the fault comes on the track_time-th tick in a row above
    bad, fire = 0, None
    for i in range(g, n + 1000):
        ref = q(i)[leg, j] if i <= n else target
        bad = bad + 1 if abs(p - ref) > s.track_tol else 0
        if bad >= s.ticks(s.track_time):
            fire = i
            break
    assert fire is not None
    summary, servos, log = ideal_run(
        robot, trot_sprint, s, lambda sv, rt: sv.inject(3 * leg + j, "stuck", at=move_ticks(s) + g))
    assert_safe_stop(summary, servos, log, s, "tracking error of FL q3 above 0.04 rad for 0.05 s",
                     fire)
    assert summary.max_tracking_error > s.track_tol


def test_overrun_streak_is_a_safe_stop(robot, trot_sprint):
    """The clock jumps 2.5 periods at gait tick g: that tick ends past its deadline (an
    overrun; the two slots wholly missed are skipped) and, since simulated time moves only
    on a command, the loop stays half a period behind its grid: every tick after is an
    overrun too, and the overrun_streak-th in a row is the fault. (A jump of whole periods
    would put the clock back on the grid only through floor() of a quotient that rounding
    may put either side of an integer, so no test relies on one.)"""
    s = RuntimeSettings(cycles=20, overrun_streak=5)
    g = 10
    summary, servos, log = ideal_run(robot, trot_sprint, s,
                                     lambda sv, rt: sv.jump(move_ticks(s) + g, 2.5), realtime=True)
    assert_safe_stop(summary, servos, log, s, "5 overruns in a row at 200 Hz", g + 4)


def test_setpoint_beyond_joint_limits_is_a_safe_stop(robot, trot_sprint, monkeypatch):
    """A swing waypoint past q2's limit, with the target clamp off (defence in depth): the
    setpoint that would cross the limit is refused before it is sent. The simulator, with
    its clamp off too, says when the reference crosses: at its step n, so the runtime
    refuses its n-th command and has sent n - 1."""
    w = trot_sprint.waypoints.copy()
    w[1, 5, 1] = robot.q_max[1] + 0.05
    bad = trot_sprint.with_waypoints(w)
    monkeypatch.setattr(runtime_mod, "clamp_target", lambda t, lo, hi: t)
    def unclamped(W, k, went, lo, hi, target):  # the reference's retarget without the clamp
        for leg in range(4):
            if went[leg]:
                target[leg] = W[leg, k[leg]]

    monkeypatch.setattr(reference_mod, "retarget", unclamped)
    crossed = []
    simulate(bad, robot, on_step=lambda st: crossed.append((st.n, st.q[1, 1])))
    n, value = next((n, v) for n, v in crossed if v > robot.q_max[1] + 1e-9)
    s = RuntimeSettings(cycles=5)
    summary, servos, log = ideal_run(robot, bad, s)
    m = re.fullmatch(rf"setpoint FR q2 = (-?\d+\.\d{{4}}) rad would leave its joint limits "
                     rf"\[{robot.q_min[1]}, {robot.q_max[1]}\]", summary.faults[0])
    assert m, summary.stop
    assert float(m[1]) == pytest.approx(value, abs=1e-4)
    assert_safe_stop(summary, servos, log, s, summary.faults[0], n - 1)
    sent_q2 = [c.position[4] for c in servos.commands]
    cal = random_mounting(np.random.default_rng(3), robot)
    model_q2 = cal.sign[1, 1] * (np.array(sent_q2) - cal.offset[1, 1])
    assert model_q2.max() <= robot.q_max[1] + 1e-9


class Boom:
    """A recorder that fails when the loop logs gait tick ``at``."""

    def __init__(self, at):
        self.at = at

    def tick(self, tick, *args):
        if tick == self.at:
            raise RuntimeError("disk on fire")

    def event(self, *args, **kwargs):
        pass

    def close(self):
        pass


def test_exception_in_the_loop_is_a_safe_stop(robot, trot_sprint):
    s = RuntimeSettings(cycles=5)
    summary, servos, log = ideal_run(robot, trot_sprint, s, recorder=Boom(15))
    # raised where the loop logs tick 15, before its next command: 15 went out
    assert_safe_stop(summary, servos, log, s, "exception: RuntimeError: disk on fire", 15)


def test_abort_is_a_safe_stop_at_the_next_tick(robot, trot_sprint):
    s = RuntimeSettings(cycles=50)
    summary, servos, log = ideal_run(
        robot, trot_sprint, s,
        lambda sv, rt: sv.at(move_ticks(s) + 25, lambda _: rt.abort("test abort")))
    assert_safe_stop(summary, servos, log, s, "test abort", 25)


def test_controlled_stop_lands_and_holds_four_feet_down(robot, trot_sprint):
    """request_stop during gait tick g: the run is the simulator's up to tick g, then the
    swinging legs land, the grounded ones hold, and it ends after settle_time with four
    feet down (the first settle-long stretch of them), then motor mode off."""
    s = RuntimeSettings(cycles=50)
    g = 25
    m = move_ticks(s)
    summary, servos, log = ideal_run(
        robot, trot_sprint, s, lambda sv, rt: sv.at(m + g, lambda _: rt.request_stop("test")))
    assert summary.exit_code == EXIT_OK and summary.stop == "controlled stop (test)"
    assert summary.faults == [] and summary.cycles == 0
    _, steps, _ = sim_steps(trot_sprint, robot)
    sim = [(st.n, e) for st in steps for e in st.events if st.n <= g]
    assert [(n, e) for n, e in summary.events if n <= g] == sim
    stopping = next((t, txt) for t, txt, _ in log.events if txt.startswith("stopping"))
    assert stopping[1] == "stopping: test; four feet down"
    assert stopping[0] == pytest.approx((m + g) / s.rate, abs=T_TOL)
    down = [bool(gr.all() and np.array_equal(sp, tg_ref))
            for _, _, sp, _, gr, tg_ref in _targets_as_refs(log, trot_sprint, robot)]
    settle = max(1, int(s.settle_time * s.rate))
    # the loop pass that ends the run judges the last logged tick: the last `settle` ones
    # are four feet down, the one before is not
    assert all(down[-settle:]) and not down[-settle - 1]
    assert summary.ticks == log.ticks[-1][0]
    assert servos.last_frames() == EXIT_ALL and not servos.motor_mode.any()
    assert log.texts[-2:] == ["motor mode off on all 12 servos",
                              "run ended: controlled stop (test)"]


def _targets_as_refs(log, gait, robot):
    """The logged ticks with each leg's target as joint angles (the recorder gets the
    target waypoint indices)."""
    W = gait.waypoints
    lo, hi = robot.q_min_array, robot.q_max_array
    for tick, t, sp, fb, gr, k in log.ticks:
        yield tick, t, sp, fb, gr, np.minimum(np.maximum(W[np.arange(4), k], lo), hi)


def test_preflight_with_a_missing_servo_moves_nothing(robot, trot_sprint):
    s = RuntimeSettings(cycles=1)
    summary, servos, log = ideal_run(robot, trot_sprint, s,
                                     lambda sv, rt: sv.inject(10, "dead"))
    reason = "no reply from RR q2 (id 11 on can0)"
    assert summary.exit_code == EXIT_PREFLIGHT and summary.stop == f"pre-flight failed: {reason}"
    assert servos.commands == [] and servos.ticks == 0
    # no time passed but the reply timeouts of the exchanges that lost a reply
    assert servos.clock() == pytest.approx(4 * robot.actuator.reply_timeout, abs=1e-12)
    assert servos.frames == [["read", "exit"]] * 12  # read (three tries), then all told to exit
    assert not servos.motor_mode.any()
    assert log.events[0] == (0.0, f"pre-flight failed: {reason}", "error")
    assert log.events[-1][1].endswith(f"pre-flight failed: {reason}")


def test_intermittent_missing_and_garbage_replies_are_ridden_out(robot, trot_sprint):
    """A seeded pattern drops about half of one servo's replies and mangles a third of
    another's: the run completes (the last known feedback stands in), and the runtime
    counts exactly the replies to the gait's commands the servos did not give (missed
    replies are counted over the gait, the ticks they are judged against)."""
    s = RuntimeSettings(cycles=2)

    def setup(sv, rt):
        sv.inject(7, "missing", fraction=0.5, seed=1)
        sv.inject(2, "garbage", fraction=0.3, seed=2)

    summary, servos, _ = ideal_run(robot, trot_sprint, s, setup)
    assert summary.exit_code == EXIT_OK and summary.cycles == 2
    lost = [len(c.missing) for c in servos.commands if c.tick > move_ticks(s)]
    assert summary.missed_replies == sum(lost) > 0
    assert any(w.startswith("missed replies: ") for w in summary.warnings)  # judged: > 1 %
    assert servos.counters.malformed == sum(2 in c.missing for c in servos.commands) > 0
    again, servos2, _ = ideal_run(robot, trot_sprint, s, setup)
    assert again.events == summary.events  # the same pattern on every run


def test_late_replies_are_replies(robot, trot_sprint):
    """A servo whose replies are those to the command 10 ticks before: nothing is missed,
    the legs wait for the feedback, so the cycle takes longer than the simulator's. (At
    v_m 3 and 200 Hz a reply k ticks late lags 0.015 k rad; within ``reach_tol`` (0.05)
    that is about k - 3 ticks of waiting per waypoint, which the legs' waits for their
    pair absorb up to 6 ticks late: 10 ticks, 0.15 rad, under ``track_tol``.)"""
    s = RuntimeSettings(cycles=1)
    summary, _, _ = ideal_run(robot, trot_sprint, s,
                              lambda sv, rt: sv.inject(4, "late", ticks=10))
    assert summary.exit_code == EXIT_OK and summary.missed_replies == 0
    ev = simulate(trot_sprint, robot)
    cycle = next(n for n, e in summary.events if e.kind == "cycle")
    assert cycle > ev.steps
    assert summary.max_tracking_error > 0.0


# --------------------------------------------------- signals, on simulated time


@pytest.mark.parametrize(
    ("signals", "code", "stop"),
    [
        ([signal.SIGINT], EXIT_OK, "controlled stop (Ctrl-C)"),
        ([signal.SIGINT, signal.SIGINT], EXIT_FAULT, "safe stop: second Ctrl-C"),
        ([signal.SIGTERM], EXIT_FAULT, "safe stop: SIGTERM"),
    ],
)
def test_signal_handlers_mid_gait(robot, trot_sprint, capsys, signals, code, stop):
    """The command line's handlers, in this process, with the signals raised at gait
    ticks 20 (and 21). ``raise_signal`` sends it to this thread (the main one), so its C
    handler runs at once and the Python one before the next bytecode, inside that send.
    (``os.kill`` to the process may be taken by another thread, which a loaded host can
    leave waiting while the loop runs on: the tick would then depend on the host.)"""
    s = RuntimeSettings(cycles=50)
    cal = random_mounting(np.random.default_rng(3), robot)
    servos = IdealServos(robot, s.rate, initial=cal.to_raw(start_pose(trot_sprint)).reshape(12))
    rt = Runtime(trot_sprint, robot, cal, servos, s, clock=servos.clock, realtime=False)
    for i, sig in enumerate(signals):
        servos.at(move_ticks(s) + 20 + i, lambda _, sig=sig: signal.raise_signal(sig))
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    summary = _with_signals(rt)
    assert summary.exit_code == code and summary.stop == stop
    if code == EXIT_FAULT:
        assert summary.ticks == 20 + len(signals) - 1  # the last one, at the next loop pass
    assert servos.last_frames() == EXIT_ALL and not servos.motor_mode.any()
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before
    err = capsys.readouterr().err
    assert err.count("stopping at the next point") == (signals[0] == signal.SIGINT)


# ------------------------------------------------------------------ the log


def test_the_log_holds_what_the_loop_sent(tmp_path, robot, trot_sprint):
    log_path = tmp_path / "run.rrd"
    s = RuntimeSettings(cycles=2)
    summary, _, log = ideal_run(robot, trot_sprint, s,
                                recorder=RunRecorder(log_path, robot, trot_sprint, s.rate))
    assert summary.exit_code == EXIT_OK
    data = read_rrd(log_path)
    sent = {tick: sp for tick, _, sp, _, _, _ in log.ticks}
    fed = {tick: fb for tick, _, _, fb, _, _ in log.ticks}
    assert sorted(sent) == list(range(1, summary.ticks + 1))
    for leg_i, leg in enumerate(("FL", "FR", "RL", "RR")):
        for j, jn in enumerate(("q1", "q2", "q3")):
            ticks, vals = scalar_series(data[f"/joints/{leg}/{jn}/setpoint"])
            assert list(ticks) == sorted(sent)  # one row per tick
            np.testing.assert_array_equal(vals, [sent[t][leg_i, j] for t in ticks])
            fticks, fvals = scalar_series(data[f"/joints/{leg}/{jn}/feedback"])
            assert list(fticks) == list(ticks)
            np.testing.assert_array_equal(fvals, [fed[t][leg_i, j] for t in ticks])
    logged = [t for _, t in text_log(data["/events"])]
    run_events = [e.describe() for _, e in summary.events if e.kind != "advance"]
    assert [t for t in logged if "->" in t or t == "cycle complete"] == run_events
    assert logged == log.texts
    assert logged[-2:] == ["motor mode off on all 12 servos",
                           "run ended: controlled stop (completed 2 cycles)"]


def test_the_log_of_a_fault_ends_with_the_reason(tmp_path, robot, trot_sprint):
    log_path = tmp_path / "run.rrd"
    s = RuntimeSettings(cycles=20)
    summary, _, _ = ideal_run(robot, trot_sprint, s,
                              lambda sv, rt: sv.inject(0, "dead", at=move_ticks(s) + 5),
                              recorder=RunRecorder(log_path, robot, trot_sprint, s.rate))
    reason = "servo FL q1 (id 1 on can0) missed 20 replies in a row"
    assert summary.stop == f"safe stop: {reason}"
    texts = [t for _, t in text_log(read_rrd(log_path)["/events"])]
    assert f"FAULT: {reason}; safe stop" in texts
    assert texts[-1].startswith(f"run ended: safe stop: {reason}")  # (+ the unacked exit)


# ------------------------------------------------------ rates and channels


def test_two_channels_carry_500_hz(robot):
    data = copy.deepcopy(yaml.safe_load(DEFAULT_ROBOT_PATH.read_text()))
    data["servos"]["channels"] = {"front": {}, "rear": {}}
    for leg, base in (("FL", 1), ("FR", 4), ("RL", 7), ("RR", 10)):
        data["servos"]["joints"][leg] = [["front" if leg[0] == "F" else "rear", base + j]
                                         for j in range(3)]
    factory.check_rate(robot_from_dict(data), 500.0)
    with pytest.raises(Exception, match="333 Hz"):
        factory.check_rate(robot, 500.0)


# ----------------------------------------- the threaded emulator: a smoke set
# Real time, real frames: bounds a loaded host cannot trip (the emulator's watchdog, the
# missed-reply count of the servos that are not dead, reach and stop timeouts) so these
# show the wiring, not the host's timing. Timing is what the tests above pin down.

LOOSE = dict(track_tol=10.0, reach_timeout=600.0, overrun_streak=10**9, stop_timeout=600.0)


def exit_frames(trace):
    return {m.arbitration_id for m in can.LogReader(str(trace))
            if bytes(m.data) == EXIT_MOTOR_MODE}


def run_on_emulator(robot, gait, settings, dead_at=None):
    """Run ``gait`` on the emulated robot (servo 4 dead from gait tick ``dead_at``).
    Returns the summary, the servo ids sent the exit frame (from a CAN trace of the run),
    and the servos left in motor mode."""
    mounting = random_mounting(np.random.default_rng(5), robot)
    with tempfile.TemporaryDirectory() as tmp:
        trace_path = Path(tmp) / "trace.log"
        trace = CanTrace(trace_path)
        with EmulatedRobot(robot.servo_map, robot.actuator, mounting, watchdog=600.0) as emu:
            log = Log()
            if dead_at is not None:
                def tick(t, *a, _tick=log.tick):
                    if t == dead_at:
                        emu.inject(4, "dead")
                    _tick(t, *a)
                log.tick = tick
            with ServoBus.open(robot.servo_map, robot.actuator, interface="virtual",
                               channels=emu.bus_channels(), trace=trace) as bus:
                rt = Runtime(gait, robot, mounting, bus, settings, log)
                rt.bounds = emulated_bounds(rt.bounds)  # the emulator shares this process
                summary = rt.run()
            trace.close()
            deadline = time.monotonic() + 30.0  # the emulator threads may still be catching up
            while any(emu.in_motor_mode()) and time.monotonic() < deadline:
                time.sleep(0.01)
            motor = emu.in_motor_mode()
        told = exit_frames(trace_path)
    return summary, told, motor, log


def test_emulator_smoke_a_run_completes(robot, trot_sprint):
    s = RuntimeSettings(rate=100.0, cycles=1, missed_ticks=10**6, **LOOSE)
    summary, told, motor, log = run_on_emulator(robot, trot_sprint, s)
    assert summary.exit_code == EXIT_OK, summary.stop
    assert summary.stop == "controlled stop (completed 1 cycles)" and summary.cycles == 1
    assert told == set(range(1, 13)) and not any(motor)
    assert log.texts[-1] == "run ended: controlled stop (completed 1 cycles)"


def test_emulator_smoke_a_dead_servo_is_a_safe_stop(robot, trot_sprint):
    s = RuntimeSettings(rate=100.0, cycles=50, **LOOSE)
    summary, told, motor, log = run_on_emulator(robot, trot_sprint, s, dead_at=30)
    assert summary.exit_code == EXIT_FAULT
    assert re.fullmatch(r"safe stop: servo .* missed 20 replies in a row", summary.stop)
    assert told == set(range(1, 13))  # the exit frame went to all 12, the dead one too
    assert not any(motor)
    assert log.texts[-1].startswith(f"run ended: {summary.stop}")


# ------------------------------------------------------------- the command line


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory, robot):
    d = tmp_path_factory.mktemp("rt")
    cal = d / "cal.yaml"
    random_mounting(np.random.default_rng(7), robot).save(cal)  # = --emulator-seed 7's truth
    from tests.test_upload import with_report

    with_report(d, robot)  # d / "rob.yaml": a gait file `run` plays without --force
    return d, cal


def start_run(d, cal, *extra):
    """``firmware-tools run`` on the virtual bus; returns once it printed that it runs (its
    signal handlers are in place then)."""
    cmd = [sys.executable, "-m", "firmware_tools", "run", str(d / "rob.yaml"), "--bus",
           "virtual", "--emulator-seed", "7", "--calibration", str(cal), "--duration", "60",
           "--rate", "100", "--can-log", str(d / "trace.log"), "--log", str(d / "run.rrd"),
           *extra]
    p = subprocess.Popen(cmd, cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    line = p.stdout.readline()
    assert line.startswith("running"), line + p.stderr.read()
    return p


@pytest.mark.parametrize(
    ("signals", "code", "words"),
    [
        ([signal.SIGINT], EXIT_OK, "controlled stop (Ctrl-C)"),
        ([signal.SIGINT, signal.SIGINT], EXIT_FAULT, "safe stop: second Ctrl-C"),
        ([signal.SIGTERM], EXIT_FAULT, "safe stop: SIGTERM"),
    ],
)
def test_signals(calibrated, signals, code, words):
    """Real signals to a real process. They come as soon as it says it runs (pre-flight or
    the move to the start pose, whichever the host got to: no guess of its speed); the
    handlers' effect mid-gait is pinned down on simulated time above."""
    d, cal = calibrated
    p = start_run(d, cal)
    for i, sig in enumerate(signals):
        p.send_signal(sig)
        if sig == signal.SIGINT and i + 1 < len(signals):
            # wait until the first Ctrl-C was handled: signals sent together can merge
            assert "stopping at the next point" in p.stderr.readline()
    out, err = p.communicate(timeout=120)
    assert p.returncode == code, out + err
    assert words in out
    assert exit_frames(d / "trace.log") == set(range(1, 13))  # all 12 told to exit
    texts = [t for _, t in text_log(read_rrd(d / "run.rrd")["/events"])]
    assert texts[-1].startswith("run ended") and words in texts[-1]


def test_rate_beyond_the_bus_is_refused(calibrated, capsys):
    """Refused before any bus opens (so in this process: no emulator starts)."""
    d, cal = calibrated
    code = cli_main(["run", str(GAITS / "trot-sprint.yaml"), "--bus", "virtual",
                     "--calibration", str(cal), "--rate", "500"])
    err = capsys.readouterr().err
    assert code == 2 and "carries at most 333 Hz" in err and len(err.strip().splitlines()) == 1
