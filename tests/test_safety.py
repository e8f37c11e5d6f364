"""Safety under faults and bad input (issue 16, items 1-2): plausibility before motion,
every way a run ends is safe, exit codes that do not lie, late replies.

Most runs are on simulated time (``hil.faults.SimServos``: ideal servos, deterministic,
milliseconds a run); the CAN send-error path runs the real ``ServoBus`` over python-can's
virtual bus with ``hil.faults.FlakyBus``.
"""

from __future__ import annotations

import subprocess
import sys
import time

import can
import numpy as np
import pytest

from firmware_tools.calibration.file import Calibration, random_mounting
from firmware_tools.cli import main
from firmware_tools.io.errors import FileFormatError, UserError
from firmware_tools.runtime.loop import (
    EXIT_FAULT,
    EXIT_OK,
    EXIT_PREFLIGHT,
    EXIT_UNACKED,
    Runtime,
    RuntimeSettings,
)
from firmware_tools.runtime.plausibility import (
    TURN,
    CalibrationRefused,
    check_calibration,
    check_rate_against_watchdog,
    plan_start,
    start_bounds,
)
from firmware_tools.runtime.store import check_gait_for_upload
from firmware_tools.runtime.supervisor import PreflightError
from firmware_tools.servos.canbus import ServoBus
from hil.emulator import EmulatedRobot
from hil.faults import FlakyBus, SimClock, SimServos
from tests.conftest import GAITS, REPO_ROOT, robot_with

FOLDED = np.tile((0.0, 0.6, 1.6), (4, 1))  # the emulators' limp starting pose


class Hook:
    """A recorder that calls ``action(tick)`` at gait tick ``at`` (once)."""

    def __init__(self, at=None, action=None):
        self.at, self.action, self.events = at, action, []

    def tick(self, tick, *args):
        if self.at is not None and tick == self.at:
            self.action(tick)

    def event(self, t, text, level="info"):
        self.events.append(text)

    def close(self):
        pass


def sim_run(robot, gait, settings=None, mounting=None, cal=None, q=FOLDED, before=None,
            hook=None, bus_cls=SimServos):
    """A run on simulated time; returns (summary, bus, hook)."""
    settings = settings or RuntimeSettings(cycles=1)
    mounting = mounting if mounting is not None else random_mounting(
        np.random.default_rng(5), robot)
    clock = SimClock()
    bus = bus_cls(robot.servo_map, mounting, q, 1.0 / settings.rate, clock,
                  watchdog=robot.actuator.watchdog)
    hook = hook or Hook()
    if before is not None:
        before(bus, hook, clock)
    rt = Runtime(gait, robot, cal if cal is not None else mounting, bus, settings, hook,
                 clock=clock, realtime=False)
    return rt.run(), bus, hook


def all_exited(bus):
    return bus.last_frames() == ["exit"] * 12 and not any(bus.in_motor_mode())


# ---------------------------------------------------------------- plausibility


def test_calibration_offsets_outside_the_encodable_range_are_refused(robot):
    cal = random_mounting(np.random.default_rng(7), robot)
    off = cal.offset.copy()
    off[0, 1] = 12.4  # the calibration: servo id 2 driven to 12.1 rad
    bad = Calibration(off, cal.sign, cal.robot)
    with pytest.raises(CalibrationRefused, match=r"legs\.FL\.offset\[1\]: FL q2 offset 12\.400 "
                       r"rad .* outside the actuator's encodable range \[-12\.5, 12\.5\]; "
                       "recalibrate"):
        check_calibration(bad, robot)
    check_calibration(cal, robot)  # the true one passes


def test_a_calibration_naming_no_robot_is_refused_by_run_and_upload(robot, trot_sprint):
    anonymous = Calibration(np.zeros((4, 3)), np.ones((4, 3), dtype=int), None)
    with pytest.raises(CalibrationRefused, match="robot: missing.*recalibrate"):
        check_gait_for_upload(trot_sprint, robot, anonymous)
    summary, bus, _ = sim_run(robot, trot_sprint, mounting=Calibration.identity(robot),
                              cal=anonymous)
    assert summary.exit_code == EXIT_PREFLIGHT and "robot: missing" in summary.stop
    assert all("enter" not in s.frames for s in bus.servos)


def test_a_reading_outside_the_limits_is_refused_naming_joint_and_reading(robot, trot_sprint):
    truth = random_mounting(np.random.default_rng(7), robot)
    off = truth.offset.copy()
    off[0, 1] += 2.0  # a wrong offset that still encodes: FL q2 reads 2 rad off
    wrong = Calibration(off, truth.sign, truth.robot)
    summary, bus, _ = sim_run(robot, trot_sprint, mounting=truth, cal=wrong)
    raw = truth.to_raw(FOLDED)[0, 1]
    assert summary.exit_code == EXIT_PREFLIGHT
    assert "FL q2: servo reading" in summary.stop and f"{raw:.3f} rad" in summary.stop
    assert "outside the joint limits" in summary.stop and "recalibrate" in summary.stop
    # nothing moved: no servo was ever enabled or commanded after the readings, all limp
    for s in bus.servos:
        assert "enter" not in s.frames and s.frames[-1] == "exit"
    assert not any(bus.in_motor_mode())
    np.testing.assert_allclose(bus.model_angles(), FOLDED, atol=1e-12)


def test_a_reading_wrapped_by_a_turn_moves_the_short_way(robot, trot_sprint):
    truth = random_mounting(np.random.default_rng(7), robot)
    raw0 = {}

    def wrap(bus, hook, clock):
        bus.servos[1].raw += TURN  # servo id 2's multi-turn count is one turn off
        raw0["v"] = bus.servos[1].raw

    summary, bus, hook = sim_run(robot, trot_sprint, mounting=truth, before=wrap)
    assert summary.exit_code == EXIT_OK, summary.stop
    travel = abs(bus.servos[1].raw - raw0["v"])
    # the joint went to the start pose (a fraction of a radian), not a full turn round
    assert travel < 0.5, travel
    assert any("FL q2: servo reading" in w and " turn (joint at" in w for w in summary.warnings)
    assert all_exited(bus)


def test_unwrapping_is_refused_when_no_turn_brings_the_joint_inside(robot):
    cal = Calibration.identity(robot)
    raw = cal.to_raw(FOLDED)
    raw[2, 2] = 4.0  # RL q3 at 4 rad: neither 4 nor 4 - 2π is in [0.2, 2.6]
    with pytest.raises(PreflightError, match=r"RL q3: servo reading 4\.000 rad .* no whole "
                       "turn brings it inside.*recalibrate"):
        plan_start(raw, cal, robot, FOLDED)


def test_a_start_move_longer_than_the_robot_bound_is_refused(trot_sprint):
    robot = robot_with(runtime={"max_start_move": 0.2})
    assert start_bounds(robot).max_start_move == 0.2
    summary, bus, _ = sim_run(robot, trot_sprint, mounting=Calibration.identity(robot))
    assert summary.exit_code == EXIT_PREFLIGHT
    assert "the move to the start pose would be" in summary.stop
    assert "longer than runtime.max_start_move 0.2 rad" in summary.stop
    assert "recalibrate" in summary.stop and "servo reading" in summary.stop
    assert all("enter" not in s.frames for s in bus.servos) and not any(bus.in_motor_mode())


def test_runtime_bounds_are_checked_one_line():
    robot = robot_with(runtime={"max_start_move": -1})
    with pytest.raises(FileFormatError, match=r"runtime\.max_start_move: must be > 0"):
        start_bounds(robot)


# --------------------------------------------------------- rate and watchdog


def test_the_watchdog_is_in_the_robot_description():
    assert robot_with().actuator.watchdog == 0.25
    assert robot_with(actuator={"watchdog": 0.025}).actuator.watchdog == 0.025
    with pytest.raises(FileFormatError, match=r"actuator\.watchdog: must be >= 0|"
                       r"actuator\.watchdog: must be > 0"):
        robot_with(actuator={"watchdog": 0.0}).actuator  # noqa: B018


def test_a_rate_below_the_watchdog_is_refused():
    with pytest.raises(UserError, match=r"--rate 3 Hz is too slow for the servos' watchdog "
                       r"of 0\.25 s .* more than 8 Hz"):
        check_rate_against_watchdog(3.0, 0.25)
    check_rate_against_watchdog(200.0, 0.25)
    with pytest.raises(UserError):
        check_rate_against_watchdog(80.0, 0.025)  # a real MIT servo's 25 ms default


@pytest.fixture(scope="module")
def cal_file(tmp_path_factory, robot):
    d = tmp_path_factory.mktemp("safety")
    cal = d / "cal.yaml"
    random_mounting(np.random.default_rng(7), robot).save(cal)  # = --emulator-seed 7
    return cal


def test_run_rate_3_is_refused_in_one_line(cal_file, capsys):
    code = main(["run", str(GAITS / "trot-sprint.yaml"), "--bus", "virtual",
                 "--emulator-seed", "7", "--calibration", str(cal_file), "--rate", "3"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "too slow for the servos' watchdog" in err


def test_a_closed_stdout_keeps_the_exit_code(tmp_path, robot):
    """`run ... | head -1` after a refusal: the summary cannot be printed, the code stays."""
    truth = random_mounting(np.random.default_rng(7), robot)
    off = truth.offset.copy()
    off[1, 2] += 2.0
    bad = tmp_path / "bad.yaml"
    Calibration(off, truth.sign, truth.robot).save(bad)
    p = subprocess.Popen([sys.executable, "-m", "firmware_tools", "run",
                          str(GAITS / "trot-sprint.yaml"), "--bus", "virtual", "--emulator-seed",
                          "7", "--calibration", str(bad), "--cycles", "1", "--force"],
                         cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    p.stdout.close()  # the reader went away before anything was printed
    err = p.stderr.read()
    assert p.wait(timeout=60) == EXIT_PREFLIGHT, err
    assert "Traceback" not in err and "FR q3: servo reading" in err


# ------------------------------------------------------ send errors, stalls


def test_a_short_send_error_ends_in_the_safe_stop_with_every_exit_sent(robot, trot_sprint):
    hook = Hook(at=30)

    def before(bus, h, clock):
        h.action = lambda tick: bus.fail_sends(0.02)

    summary, bus, _ = sim_run(robot, trot_sprint, RuntimeSettings(cycles=5), before=before,
                              hook=hook)
    assert summary.exit_code == EXIT_FAULT
    assert "safe stop: send error: OSError: [Errno 105] No buffer space" in summary.stop
    assert all_exited(bus) and not summary.unacknowledged


def test_a_send_error_past_the_deadline_names_the_servos_not_told(robot, trot_sprint):
    hook = Hook(at=30)

    def before(bus, h, clock):
        h.action = lambda tick: bus.fail_sends(30.0)

    summary, bus, _ = sim_run(robot, trot_sprint, RuntimeSettings(cycles=5), before=before,
                              hook=hook)
    assert summary.exit_code == EXIT_FAULT and summary.unacknowledged == list(range(12))
    msg = summary.faults[-1]
    assert "no acknowledgement of exit motor mode from FL q1 (id 1 on can0)" in msg
    assert "RR q3 (id 12 on can0) within 1 s" in msg and "No buffer space" in msg
    assert "run ended: safe stop: send error" in hook.events[-1]


def test_a_host_stall_beyond_the_watchdog_is_a_safe_stop_without_reentry(robot, trot_sprint):
    hook = Hook(at=30)

    def before(bus, h, clock):
        h.action = lambda tick: clock.advance(0.4)  # SIGSTOP for 0.4 s, say

    summary, bus, _ = sim_run(robot, trot_sprint, RuntimeSettings(cycles=5), before=before,
                              hook=hook)
    assert summary.exit_code == EXIT_FAULT
    assert "host stall: 0.40" in summary.stop and "watchdog (0.25 s)" in summary.stop
    assert "motor mode is not re-entered" in summary.stop
    for s in bus.servos:
        assert s.frames.count("enter") == 1  # never re-entered
    assert all_exited(bus)


def test_a_stall_within_the_watchdog_is_not_a_fault(robot, trot_sprint):
    hook = Hook(at=30)

    def before(bus, h, clock):
        h.action = lambda tick: clock.advance(0.1)

    summary, bus, _ = sim_run(robot, trot_sprint, RuntimeSettings(cycles=1), before=before,
                              hook=hook)
    assert summary.exit_code == EXIT_OK, summary.stop


def test_servobus_retries_exits_through_send_errors_and_raises_on_commands(robot):
    mounting = random_mounting(np.random.default_rng(3), robot)
    with EmulatedRobot(robot.servo_map, robot.actuator, mounting) as emu:
        inner = can.Bus(interface="virtual", channel=emu.bus_channels()["can0"])
        flaky = FlakyBus(inner)
        with ServoBus(robot.servo_map, robot.actuator, {"can0": flaky}) as bus:
            assert not bus.enter_motor_mode().missing
            flaky.fail_for(0.2)
            res = bus.exit_motor_mode()  # refused by the adapter: missing, never raised
            assert res.missing == list(range(12)) and bus.send_errors == 24  # tried twice
            with pytest.raises(can.CanOperationError):
                bus.send(np.zeros(12))
            time.sleep(0.25)
            missing = bus.exit_motor_mode().missing
            for _ in range(5):  # replies may miss the 4 ms window on a loaded host
                missing = missing and bus.exit_motor_mode(missing).missing
            assert not missing and flaky.refused == 48  # 2 x 12 exits, 2 x 12 commands
        deadline = time.time() + 2.0
        while any(emu.in_motor_mode()) and time.time() < deadline:
            time.sleep(0.01)
        assert not any(emu.in_motor_mode())


# ------------------------------------------------------------- exit codes


class ExitDeaf(SimServos):
    """Servo FL q1 takes every frame but never answers an exit frame."""

    def _frame(self, joint, kind, position=None):
        if joint == 0 and kind == "exit":
            self.servos[0].frames.append("exit")
            self.servos[0].motor_mode = False
            return
        super()._frame(joint, kind, position)


def test_a_controlled_stop_with_an_unacknowledged_exit_is_not_0(robot, trot_sprint):
    summary, bus, hook = sim_run(robot, trot_sprint, bus_cls=ExitDeaf)
    assert summary.exit_code == EXIT_UNACKED == 5
    assert "exit motor mode not acknowledged" in summary.stop
    assert "no acknowledgement of exit motor mode from FL q1 (id 1 on can0)" in summary.faults[-1]
    assert "faults: none" not in summary.format()
    assert hook.events[-1].startswith("run ended: controlled stop")
    assert "no acknowledgement" in hook.events[-1]


def test_a_complete_run_is_0(robot, trot_sprint):
    summary, bus, _ = sim_run(robot, trot_sprint)
    assert summary.exit_code == EXIT_OK and "faults: none" in summary.format()
    assert all_exited(bus)


# ------------------------------------------------------------- late replies


def test_a_servo_answering_20ms_late_at_200hz_is_a_fault(robot, trot_sprint):
    """The late servo's replies arrive, one per window, as if current (no sequence numbers);
    the runtime warns when it resumes after a gap, and after the exits it listens: replies
    that keep coming with nothing sent were late ones: a fault, never "faults: none"."""
    hook = Hook(at=30)

    def before(bus, h, clock):
        h.action = lambda tick: bus.inject(4, "late", delay=0.020)

    summary, bus, _ = sim_run(robot, trot_sprint, RuntimeSettings(cycles=2), before=before,
                              hook=hook)
    assert summary.exit_code == EXIT_FAULT
    assert any(f.startswith("late replies from FR q2 (id 5 on can0)") for f in summary.faults)
    assert any("FR q2 (id 5 on can0) answered again after 4 missing replies" in w
               for w in summary.warnings)
    assert "faults: none" not in summary.format()
    assert all_exited(bus)


def test_a_prompt_servo_with_lost_replies_is_not_called_late(robot, trot_sprint):
    hook = Hook(at=30)

    def before(bus, h, clock):
        h.action = lambda tick: bus.inject(4, "intermittent", every=3)

    summary, bus, _ = sim_run(robot, trot_sprint, RuntimeSettings(cycles=2), before=before,
                              hook=hook)
    assert summary.exit_code == EXIT_OK, summary.faults
    # lost replies are judged as such (a warning above 1 %), never called late
    assert summary.missed_replies > 0 and not any("late" in w for w in summary.warnings)


# ---------------------------------------------------------------- the one safe stop


def _sim_servos(robot, rate=200.0):
    mounting = random_mounting(np.random.default_rng(5), robot)
    clock = SimClock()
    bus = SimServos(robot.servo_map, mounting, FOLDED, 1.0 / rate, clock,
                    watchdog=robot.actuator.watchdog)
    return bus, clock


def test_safe_stop_damps_the_held_servos_then_exits_all_12(robot):
    from firmware_tools.runtime.stop import safe_stop

    bus, clock = _sim_servos(robot)
    bus.enter_motor_mode()
    sent = []
    bus.send = (lambda orig: lambda *a, **k: (sent.append(np.asarray(a[3])), orig(*a, **k))
                )(bus.send)
    kd = np.zeros(12)
    kd[4] = 0.7
    said = []
    settings = RuntimeSettings(rate=200.0)
    res = safe_stop(bus, settings, np.zeros(12), kd, clock, realtime=False, say=said.append)
    assert len(sent) == settings.ticks(settings.damping_time) == 60
    assert all(np.array_equal(k, kd) for k in sent)  # kd only where asked, kp 0
    assert all_exited(bus) and res.unacknowledged == [] and res.late == []
    assert said[0].startswith("damping: kp 0, kd 0.7 for 60 ticks")
    assert said[1].startswith("exit motor mode on all 12 servos")


def test_a_hook_that_raises_never_cuts_the_safe_stop_short(robot):
    """The caller's recording and event hooks may fail (a full disk, a dead viewer): the
    damping still runs every tick and the exits still reach all 12."""
    from firmware_tools.runtime.stop import safe_stop

    bus, clock = _sim_servos(robot)
    bus.enter_motor_mode()
    sent = []
    bus.send = (lambda orig: lambda *a, **k: (sent.append(1), orig(*a, **k)))(bus.send)
    calls = []

    def broken(*args: object) -> None:
        calls.append(args)
        raise OSError("no space left on device")

    settings = RuntimeSettings(rate=200.0)
    res = safe_stop(bus, settings, np.zeros(12), 0.5, clock, realtime=False,
                    on_reply=broken, say=broken)
    assert len(sent) == settings.ticks(settings.damping_time)  # every damping tick
    assert all_exited(bus) and res.unacknowledged == [] and res.error is None
    assert len(calls) == len(sent) + 3  # each damping reply, the exit's, and two events


def test_safe_stop_without_hold_only_exits_and_names_the_silent(robot):
    from firmware_tools.runtime.stop import safe_stop

    bus, clock = _sim_servos(robot)
    bus.enter_motor_mode()
    bus.inject(7, "dead")
    n_sent = bus.counters.sent
    res = safe_stop(bus, RuntimeSettings(), None, 0.0, clock, realtime=False)
    assert res.unacknowledged == [7]
    assert res.tries[7] >= 3 and res.tries[0] == 1  # retried until the deadline, bounded
    assert clock() >= RuntimeSettings().exit_deadline
    assert bus.counters.sent - n_sent == 11 + res.tries[7]  # exits only, no commands


def test_servos_without_reply_accounting_skip_the_late_check(robot):
    """The interface's defaults: no stray count, listen hears nothing, no send error
    kept; the stop then judges acknowledgements only."""
    from firmware_tools.runtime.stop import safe_stop
    from hil.ideal import IdealServos

    servos = IdealServos(robot, 200.0)
    assert servos.stray is None and servos.listen(0.05) is None
    assert servos.last_send_error is None
    res = safe_stop(servos, RuntimeSettings(), np.zeros(12), 0.5, servos.clock,
                    realtime=False)
    assert res.late == [] and res.unacknowledged == [] and res.error is None
    assert servos.last_frames() == ["exit"] * 12


def test_safe_stop_calls_a_servo_still_replying_after_the_exits_late(robot):
    from firmware_tools.runtime.stop import safe_stop

    bus, clock = _sim_servos(robot)
    real_listen = bus.listen

    def listen(duration):
        heard = real_listen(duration)
        heard[2] += 3  # three replies with nothing sent: answers to commands long gone
        return heard

    bus.listen = listen
    res = safe_stop(bus, RuntimeSettings(), None, 0.0, clock, realtime=False)
    assert res.late == [2]
    assert safe_stop(bus, RuntimeSettings(), None, 0.0, clock, realtime=False,
                     listen=False).late == []


def test_a_ctrl_c_in_the_damping_still_exits_all_12_and_reports(robot):
    from firmware_tools.runtime.stop import safe_stop

    bus, clock = _sim_servos(robot)
    bus.enter_motor_mode()
    sends = {"n": 0}

    def interrupt_once(b):
        sends["n"] += 1
        if sends["n"] == 5:
            raise KeyboardInterrupt

    bus.on_send = interrupt_once
    got = []
    with pytest.raises(KeyboardInterrupt):
        safe_stop(bus, RuntimeSettings(), np.zeros(12), 0.5, clock, realtime=False,
                  on_result=got.append)
    assert all_exited(bus)
    assert len(got) == 1 and got[0].unacknowledged == []
