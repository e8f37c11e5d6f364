"""The fault campaign (issue 16, item 6) as a test suite, with its N/N table.

Every case ends with its documented exit code, every servo's last frame is exit motor
mode (and every servo that answers acknowledged it), and the run's recording reads back
with the reason in its last event. Where they can, cases run on simulated time
(``hil.faults.SimServos``); the CAN send-error and stall cases also run the real
``ServoBus`` over python-can's virtual bus against the threaded emulator, and the
signal cases run ``firmware-tools run --bus virtual`` in a subprocess.

The table is printed by the last test (it also runs any case that was deselected).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import can
import numpy as np
import pytest

from firmware_tools.calibration.file import random_mounting
from firmware_tools.recording.rerun import RunRecorder, read_rrd, text_log
from firmware_tools.runtime.loop import EXIT_FAULT, EXIT_OK, Runtime, RuntimeSettings
from firmware_tools.servos.canbus import CanTrace, ServoBus
from firmware_tools.servos.mit import EXIT_MOTOR_MODE
from hil.emulator import EmulatedRobot
from hil.faults import FlakyBus, SimClock, SimServos
from tests.conftest import GAITS, REPO_ROOT

FOLDED = np.tile((0.0, 0.6, 1.6), (4, 1))


@dataclass
class Case:
    name: str
    kind: str  # "sim", "can" or "cli"
    code: int  # the documented exit code
    reason: str  # words the stop reason (and the recording's last event) must contain
    setup: Callable | None = None  # sim / can: (bus or flaky, clock or emulator) -> action
    silent: tuple[int, ...] = ()  # joints that cannot acknowledge (they do not answer)
    signals: tuple[int, ...] = ()  # cli


@dataclass
class Result:
    case: Case
    code: int | None = None
    stop: str = ""
    problems: list[str] = field(default_factory=list)
    faults: list[str] = field(default_factory=list)
    inconclusive: bool = False  # the fault was never injected: the trial says nothing
    attempts: int = 1

    @property
    def ok(self) -> bool:
        return not self.problems and not self.inconclusive


def _inject(joint, fault, **kw):
    return lambda bus, clock: (lambda tick: bus.inject(joint, fault, **kw))


CASES = [
    Case("dead servo", "sim", EXIT_FAULT, "FR q2 (id 5 on can0) missed 20 replies in a row",
         _inject(4, "dead"), silent=(4,)),
    Case("late servo (20 ms at 200 Hz)", "sim", EXIT_FAULT,
         "late replies from FR q2 (id 5 on can0)", _inject(4, "late", delay=0.020)),
    # A stuck FL joint keeps FL from its waypoint: the reach timeout (1 s) names it (the
    # livelock watch pauses while a leg waits for its servos).
    Case("stuck servo", "sim", EXIT_FAULT, "tracking error: FL did not reach its waypoint",
         _inject(1, "stuck")),
    Case("garbage servo", "sim", EXIT_FAULT, "RR q3 (id 12 on can0) missed 20 replies",
         _inject(11, "garbage"), silent=(11,)),
    Case("intermittent servo (1 reply in 3 lost)", "sim", EXIT_OK, "controlled stop (completed",
         _inject(7, "intermittent", every=3)),
    Case("CAN send error 20 ms", "sim", EXIT_FAULT, "send error: OSError",
         lambda bus, clock: (lambda tick: bus.fail_sends(0.020))),
    Case("CAN send error 1 s", "sim", EXIT_FAULT, "send error: OSError",
         lambda bus, clock: (lambda tick: bus.fail_sends(1.0))),
    Case("host stall 0.4 s (watchdog 0.25 s)", "sim", EXIT_FAULT, "host stall: 0.40",
         lambda bus, clock: (lambda tick: clock.advance(0.4))),
    Case("exception in the recorder", "sim", EXIT_FAULT, "exception: RuntimeError: disk full",
         "recorder"),
    Case("CAN send error 20 ms (ServoBus, emulator)", "can", EXIT_FAULT,
         "send error: CanOperationError", lambda flaky, emu: (lambda tick: flaky.fail_for(0.02))),
    Case("CAN send error 1 s (ServoBus, emulator)", "can", EXIT_FAULT,
         "send error: CanOperationError", lambda flaky, emu: (lambda tick: flaky.fail_for(1.0))),
    Case("host stall 0.4 s (ServoBus, emulator)", "can", EXIT_FAULT, "host stall",
         lambda flaky, emu: (lambda tick: time.sleep(0.4))),
    Case("SIGINT once", "cli", EXIT_OK, "controlled stop (Ctrl-C)", signals=(signal.SIGINT,)),
    Case("SIGINT twice", "cli", EXIT_FAULT, "safe stop: second Ctrl-C",
         signals=(signal.SIGINT, signal.SIGINT)),
    Case("SIGTERM", "cli", EXIT_FAULT, "safe stop: SIGTERM", signals=(signal.SIGTERM,)),
    Case("SIGHUP", "cli", EXIT_FAULT, "safe stop: SIGHUP", signals=(signal.SIGHUP,)),
    Case("SIGQUIT", "cli", EXIT_FAULT, "safe stop: SIGQUIT", signals=(signal.SIGQUIT,)),
]
RESULTS: dict[str, Result] = {}


class Hook:
    """Forwards to the RunRecorder; at gait tick ``at`` does ``action`` (or raises)."""

    def __init__(self, inner, at=30):
        self.inner, self.at, self.action, self.raise_at = inner, at, None, None
        self.fired = False

    def tick(self, tick, *args):
        if tick == self.raise_at:
            raise RuntimeError("disk full")
        if tick == self.at and self.action is not None:
            self.fired = True
            self.action(tick)
        self.inner.tick(tick, *args)

    def event(self, t, text, level="info"):
        self.inner.event(t, text, level)

    def close(self):
        self.inner.close()


def _check_log(log: Path, reason: str, problems: list[str]) -> None:
    try:
        texts = [t for _, t in text_log(read_rrd(log)["/events"])]
    except Exception as exc:  # noqa: BLE001 - reported in the table
        problems.append(f"recording unreadable: {type(exc).__name__}: {exc}")
        return
    if not texts or not texts[-1].startswith("run ended") or reason not in texts[-1]:
        problems.append(f"last event {texts[-1] if texts else None!r} lacks {reason!r}")


def _check_common(res: Result, summary_unacked: list[int]) -> None:
    case, problems = res.case, res.problems
    if res.code != case.code:
        problems.append(f"exit code {res.code}, documented {case.code}")
    if case.reason not in res.stop and not any(case.reason in f for f in res.faults):
        problems.append(f"reason {res.stop!r} lacks {case.reason!r}")
    if sorted(summary_unacked) != sorted(case.silent):
        problems.append(f"unacknowledged exits {summary_unacked}, expected {list(case.silent)}")


def run_sim(case: Case, tmp: Path) -> Result:
    tmp.mkdir(parents=True, exist_ok=True)
    robot, gait = _robot_gait()
    settings = RuntimeSettings(cycles=2)
    mounting = random_mounting(np.random.default_rng(5), robot)
    clock = SimClock()
    bus = SimServos(robot.servo_map, mounting, FOLDED, 1.0 / settings.rate, clock,
                    watchdog=robot.actuator.watchdog)
    log = tmp / "run.rrd"
    hook = Hook(RunRecorder(log, robot, gait, settings.rate))
    if case.setup == "recorder":
        hook.raise_at = 30
    else:
        hook.action = case.setup(bus, clock)
    rt = Runtime(gait, robot, mounting, bus, settings, hook, clock=clock, realtime=False)
    summary = rt.run()
    hook.close()
    res = Result(case, summary.exit_code, summary.stop, [])
    res.faults = summary.faults
    _check_common(res, summary.unacknowledged)
    if bus.last_frames() != ["exit"] * 12:
        res.problems.append(f"last frames {bus.last_frames()}")
    if any(bus.in_motor_mode()):
        res.problems.append("servos left in motor mode")
    _check_log(log, case.reason, res.problems)
    return res


def _last_frames(trace: Path, ids: list[int]) -> dict[int, bytes]:
    last: dict[int, bytes] = {}
    for m in can.LogReader(str(trace)):
        if m.arbitration_id in ids and len(m.data) == 8:
            last[m.arbitration_id] = bytes(m.data)
    return last


def run_can(case: Case, tmp: Path) -> Result:
    tmp.mkdir(parents=True, exist_ok=True)
    robot, gait = _robot_gait()
    settings = RuntimeSettings(cycles=20)
    mounting = random_mounting(np.random.default_rng(5), robot)
    log, trace_path = tmp / "run.rrd", tmp / "trace.log"
    hook = Hook(RunRecorder(log, robot, gait, settings.rate))
    trace = CanTrace(trace_path)
    with EmulatedRobot(robot.servo_map, robot.actuator, mounting) as emu:
        flaky = FlakyBus(can.Bus(interface="virtual", channel=emu.bus_channels()["can0"]))
        hook.action = case.setup(flaky, emu)
        with ServoBus(robot.servo_map, robot.actuator, {"can0": flaky}, trace) as bus:
            summary = Runtime(gait, robot, mounting, bus, settings, hook).run()
        trace.close()
        deadline = time.time() + 2.0
        while any(emu.in_motor_mode()) and time.time() < deadline:
            time.sleep(0.01)
        motor = emu.in_motor_mode()
    hook.close()
    res = Result(case, summary.exit_code, summary.stop, [])
    res.faults = summary.faults
    res.inconclusive = not hook.fired  # the run ended (host load) before the injection
    _check_common(res, summary.unacknowledged)
    ids = [sid for _, sid in robot.servo_map.joints]
    last = _last_frames(trace_path, ids)
    if [last.get(i) for i in ids] != [EXIT_MOTOR_MODE] * 12:
        res.problems.append(f"last frame not exit for ids "
                            f"{[i for i in ids if last.get(i) != EXIT_MOTOR_MODE]}")
    if any(motor):
        res.problems.append("emulated servos left in motor mode")
    _check_log(log, case.reason, res.problems)
    return res


def _robot_gait():
    from firmware_tools.model.gait import load_gait
    from firmware_tools.model.robot import load_robot

    robot = load_robot(GAITS / "robot.yaml")
    return robot, load_gait(GAITS / "trot-sprint.yaml", robot)


def run_cli(case: Case, tmp: Path) -> Result:
    """``firmware-tools run --bus virtual`` in a subprocess, signalled once into the gait.
    (One at a time: several emulated robots at once starve each other on 2 cores.)"""
    tmp.mkdir(parents=True, exist_ok=True)
    robot, _ = _robot_gait()
    cal = tmp / "cal.yaml"
    random_mounting(np.random.default_rng(7), robot).save(cal)  # = --emulator-seed 7
    from tests.test_upload import with_report

    gait = with_report(tmp, robot)  # a gait file that passes upload's gate: no warning line
    cmd = [sys.executable, "-m", "firmware_tools", "run", str(gait),
           "--bus", "virtual", "--emulator-seed", "7", "--calibration", str(cal),
           "--duration", "30", "--can-log", str(tmp / "trace.log"), "--log",
           str(tmp / "run.rrd")]
    p = subprocess.Popen(cmd, cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        assert p.stdout.readline().startswith("running")
        time.sleep(1.5)  # past the move to the start pose (~0.5 s), into the gait
        ended_early = p.poll() is not None
        for k, sig in enumerate(case.signals):
            p.send_signal(sig)
            if sig == signal.SIGINT and k + 1 < len(case.signals):
                # the first Ctrl-C must be handled first: signals sent together can merge
                p.stderr.readline()
        stdout, stderr = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    stop = next((ln for ln in stdout.splitlines() if ln.startswith("run of")), "")
    res = Result(case, p.returncode, stop, [])
    # The run ended for a reason of its own (a fault from host load) before it was
    # signalled, or before the signal was handled: a trial without its fault.
    signalled = any(w in stop for w in ("Ctrl-C", "SIGTERM", "SIGHUP", "SIGQUIT"))
    res.inconclusive = ended_early or (bool(stop) and not signalled)
    if p.returncode != case.code:
        res.problems.append(f"exit code {p.returncode}, documented {case.code}: "
                            f"{stderr.strip()[-300:]}")
    if case.reason not in stdout:
        res.problems.append(f"summary lacks {case.reason!r}")
    if "no acknowledgement" in stdout:
        res.problems.append("an exit was not acknowledged")
    ids = [sid for _, sid in robot.servo_map.joints]
    last = _last_frames(tmp / "trace.log", ids)
    if [last.get(i) for i in ids] != [EXIT_MOTOR_MODE] * 12:
        res.problems.append("last frame not exit for ids "
                            f"{[i for i in ids if last.get(i) != EXIT_MOTOR_MODE]}")
    _check_log(tmp / "run.rrd", case.reason, res.problems)
    return res


def run_case(case: Case) -> Result:
    if case.name not in RESULTS:
        with tempfile.TemporaryDirectory() as tmp:
            try:
                run = {"sim": run_sim, "can": run_can, "cli": run_cli}[case.kind]
                res = run(case, Path(tmp) / "1")
                if res.inconclusive:  # a trial without its fault is run once more, never
                    res = run(case, Path(tmp) / "2")  # a failed one
                    res.attempts = 2
                RESULTS[case.name] = res
            except Exception as exc:  # noqa: BLE001 - a case that raises is a failed case
                RESULTS[case.name] = Result(case, None, "", [
                    f"raised {type(exc).__name__}: {exc}"])
    return RESULTS[case.name]


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_fault_case(case):
    res = run_case(case)
    assert res.ok, f"{case.name}: {'; '.join(res.problems)} (stop: {res.stop})"


def test_campaign_table(capsys):
    """The N/N table (runs whatever case has not run yet)."""
    results = [run_case(c) for c in CASES]
    width = max(len(c.name) for c in CASES)
    lines = [f"fault campaign: {sum(r.ok for r in results)}/{len(results)} cases safe",
             f"  {'case':<{width}}  exit  documented  result"]
    for r in results:
        verdict = "ok" if r.ok else "FAIL: " + "; ".join(r.problems)
        if r.inconclusive:
            verdict = "FAIL: the fault was never injected (the run ended first, twice)"
        elif r.attempts > 1:
            verdict += " (2nd trial: the 1st ended before its fault)"
        lines.append(f"  {r.case.name:<{width}}  {r.code!s:>4}  {r.case.code:>10}  {verdict}")
    with capsys.disabled():
        print("\n" + "\n".join(lines))
    assert all(r.ok for r in results), "\n".join(lines)
