"""``firmware-tools run NAME|GAIT.yaml``: run a gait on the robot (or the emulated one)."""

from __future__ import annotations

import argparse
import os
import sys

from firmware_tools.calibration.file import Calibration
from firmware_tools.cli import _signals, add_robot_option, command_parser
from firmware_tools.cli._bus import (
    add_bus_options,
    add_yes_option,
    describe_bus,
    open_bus,
    real_bus,
)
from firmware_tools.cli._confirm import confirm
from firmware_tools.cli.upload import (
    add_store_options,
    load_current_calibration,
    robustness_line,
    store_path,
)
from firmware_tools.io.errors import UserError
from firmware_tools.io.outputs import check_outputs
from firmware_tools.model.gait import GaitTable
from firmware_tools.model.robot import RobotDescription, load_robot
from firmware_tools.runtime.loop import Runtime, RuntimeSettings
from firmware_tools.runtime.plausibility import (
    check_calibration,
    check_rate_against_watchdog,
    emulated_bounds,
)
from firmware_tools.runtime.store import (
    DEFAULT_MIN_SUCCESS,
    check_gait_for_upload,
    check_robustness,
    is_file_argument,
    resolve,
)
from firmware_tools.runtime.summary import RunSummary
from firmware_tools.servos.factory import check_rate


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = command_parser(sub, "run",
        description="The robot must rest on its four feet on the floor (or hang with its "
        "four legs alike): pre-flight (bus capacity, every servo answers, calibration, the "
        "feet where FK of the readings puts them: below the hips, on one plane), move to the "
        "start pose, run the gait at a fixed rate, stop with four feet down. Ctrl-C stops at "
        "the next point with four feet down; a second Ctrl-C, SIGTERM, SIGHUP or SIGQUIT "
        "stops at once (damping, then motor mode off). Exit 0 on a complete run or a "
        "controlled stop with every servo's exit acknowledged, 3 on a safety stop, 4 when "
        "the pre-flight refuses (nothing moved), 5 when a servo did not acknowledge its "
        "exit from motor mode; the summary ends with the verdict line that says which. On a "
        "real bus (not --bus virtual) it shows what it will move and asks for a typed `yes` "
        "first (--yes skips it; with no terminal and no --yes it refuses, exit 2). A gait "
        "file (not an installed gait) must pass upload's robustness gate, or --force. Exit "
        "130 on a signal before the run started (nothing moved); signals after the robot "
        "stopped change nothing.")
    p.add_argument("gait", metavar="NAME|GAIT.yaml",
                   help="an installed gait by name, or a gait file: a path with a folder "
                   "(./FILE) or ending .yaml / .yml")
    add_robot_option(p)
    add_store_options(p)
    add_bus_options(p)
    p.add_argument("--rate", type=float, default=200.0,
                   help="loop rate, Hz (200); its period must be under half the servos' "
                   "watchdog (actuator.watchdog, 0.25 s: above 8 Hz)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--cycles", type=int, help="gait cycles to run (default 3)")
    g.add_argument("--duration", type=float, help="seconds of gait to run")
    p.add_argument("--log", metavar="FILE.rrd", help="record the run for the rerun viewer")
    add_yes_option(p, "run")
    p.add_argument("--force", action="store_true",
                   help="run a gait file that upload's robustness gate refuses (its stored "
                   "report, at upload's default --min-success "
                   f"{DEFAULT_MIN_SUCCESS:g}), with a warning; an installed gait passed "
                   "upload already")
    return p


def run(args: argparse.Namespace) -> int:
    robot = load_robot(args.robot)
    if not args.rate > 0:
        raise UserError(f"--rate must be > 0, got {args.rate}")
    if args.cycles is not None and args.cycles < 1:
        raise UserError(f"--cycles must be at least 1, got {args.cycles}")
    if args.duration is not None and not 0 < args.duration < float("inf"):
        raise UserError(f"--duration must be a positive number of seconds, got {args.duration}")
    check_rate(robot, args.rate)
    check_rate_against_watchdog(args.rate, robot.actuator.watchdog)
    gait = resolve(args.gait, store_path(args, robot), robot)
    cal = load_current_calibration(args, robot)
    check_calibration(cal, robot)
    check_gait_for_upload(gait, robot, cal)  # the same checks as an upload
    robustness = None
    if is_file_argument(args.gait):  # a file, not an upload: upload's gate applies here
        if args.force:
            text, warn = robustness_line(gait.source, robot, DEFAULT_MIN_SUCCESS, True,
                                         "run")
            robustness = text
            if warn:
                print(text.replace("installed with --force", "running with --force", 1),
                      file=sys.stderr, flush=True)
        else:
            robustness = check_robustness(gait, robot, DEFAULT_MIN_SUCCESS, "run").summary
    elif args.force:
        raise UserError(f"--force is for a gait file: {args.gait!r} is installed, so upload "
                        "checked it already")
    check_outputs({"--log": args.log, "--can-log": args.can_log},
                  {"GAIT": gait.source, "--robot": robot.source, "--calibration": cal.source,
                   "--emulator-truth": args.emulator_truth})
    settings = RuntimeSettings(rate=args.rate, duration=args.duration,
                               cycles=args.cycles if args.cycles or args.duration else 3)
    if real_bus(args) and not _armed(args, gait, robot, cal, settings, robustness):
        print("run: not armed: nothing moved", file=sys.stderr)
        return 2
    recorder = None
    if args.log:
        from firmware_tools.recording.rerun import RunRecorder

        recorder = RunRecorder(args.log, robot, gait, args.rate)
    stop = _RunSignals()
    with _signals.handling(stop.on_signal):
        try:
            with open_bus(args, robot) as s:
                rt = Runtime(gait, robot, cal, s.bus, settings, recorder, feet_check=True)
                if s.emulator is not None:  # servos in this process: judged as such
                    rt.bounds = emulated_bounds(rt.bounds)
                if sys.stderr.isatty():
                    rt.on_status = _status_line
                summary = stop.run(rt)
                if rt.on_status is not None:
                    _status_line(None)  # end the live line before the summary
        finally:
            if recorder is not None:
                recorder.close()
        lines = [summary.format()]
        if args.log:
            lines.append(f"rerun log: {args.log}  (firmware-tools replay {args.log})")
        if args.can_log:
            lines.append(f"CAN trace: {args.can_log}")
        _report("\n".join(lines))
        # The code is decided: a signal from here on (this block's end included, before
        # main settles) exits with it, not as an interrupted command (130).
        _signals.settled(summary.exit_code)
    return summary.exit_code


def _armed(args: argparse.Namespace, gait: GaitTable, robot: RobotDescription,
           cal: Calibration, settings: RuntimeSettings, robustness: str | None) -> bool:
    """On a real bus: what will move, and a typed ``yes`` (or ``--yes``)."""
    how_long = (f"{settings.duration:g} s" if settings.duration is not None
                else f"{settings.cycles} cycles")
    where = "a gait file" if is_file_argument(args.gait) else "installed"
    lines = [f"about to move the robot on a real bus: gait {gait.name!r} ({gait.event}, "
             f"{where}: {gait.source}) at {settings.rate:g} Hz for {how_long}, from wherever "
             "the legs are to its start pose at "
             f"{settings.start_speed:g} rad/s",
             f"  robot {robot.name!r} ({robot.source}), calibration {cal.source}, "
             f"{describe_bus(args)}"]
    if robustness:
        lines.append(f"  {robustness}")
    return confirm("run", lines, args.yes, prompt="Type yes to move the robot: ", say=_report)


_stdout_lost = False


def _report(text: str) -> None:
    """Print to stdout; once stdout is closed or full (``| head -1``, ``> /dev/full``) the
    rest goes to stderr. Never a traceback, and never a change of the run's exit code:
    stdout is pointed at /dev/null so the interpreter's last flush stays quiet."""
    global _stdout_lost
    if not _stdout_lost:
        try:
            print(text, flush=True)
            return
        except OSError as exc:  # BrokenPipeError, ENOSPC, EIO
            _stdout_lost = True
            try:
                devnull = os.open(os.devnull, os.O_WRONLY)
                os.dup2(devnull, sys.stdout.fileno())
                os.close(devnull)
            except (OSError, ValueError):
                pass
            text = f"firmware-tools run: stdout: {exc.strerror or exc}; to stderr:\n{text}"
    try:
        print(text, file=sys.stderr, flush=True)
    except OSError:
        pass


def format_status(st: dict) -> str:
    """The live line of a run: cycle, achieved rate, overruns, missed replies, worst
    tracking error, hottest servo, time left."""
    parts = [f"cycle {st['cycle']}", f"{st['rate']:.0f} Hz", f"{st['overruns']} overruns",
             f"{st['missed']} missed", f"worst track {st['worst_tracking'] * 1000:.0f} mrad"]
    if st["hottest"] is not None:
        parts.append(f"hottest {st['hottest'][0]} {st['hottest'][1]:.0f} °C")
    if st["left"] is not None:
        parts.append(f"{st['left']:.1f} s left")
    return "  ".join(parts)


def _status_line(st: dict | None) -> None:
    """Rewrite the terminal's live line (``None``: end it)."""
    try:
        sys.stderr.write("\n" if st is None else "\r" + format_status(st) + "\033[K")
        sys.stderr.flush()
    except OSError:  # the terminal went away: the run goes on (SIGHUP stops it)
        pass


class _RunSignals:
    """``run``'s signals (through :func:`firmware_tools.cli._signals.handling`): before
    the runtime starts, the first one ends the command (exit 130, nothing moved) and a
    second exits at once; while it runs, a first Ctrl-C is the controlled stop and a
    second, or SIGTERM, SIGHUP, SIGQUIT, the safe stop at once; once it has stopped,
    whatever comes is ignored while the log is closed and the summary printed, so the
    exit code is the run's (docs/RUNTIME.md's table) whatever the number of Ctrl-C."""

    def __init__(self) -> None:
        self.rt: Runtime | None = None
        self.done = False
        self.before = 0  # signals before the runtime started

    def on_signal(self, name: str, n: int) -> None:
        if self.done:
            return
        rt = self.rt
        if rt is None:
            self.before += 1
            if self.before == 1:
                raise KeyboardInterrupt(name)
            _signals.exit_now(_signals.EXIT_INTERRUPTED)
        if name == "SIGINT" and n == 1:
            rt.request_stop("Ctrl-C")
            _signals.say("stopping at the next point with four feet down (Ctrl-C again: "
                         "stop now)")
        elif name == "SIGINT":
            rt.abort("second Ctrl-C")
        else:
            rt.abort(name)

    def run(self, rt: Runtime) -> RunSummary:
        """Say so, and run ``rt`` (the first of this object's signals after this stop it)."""
        self.rt = rt
        try:
            _report(f"running {rt.gait.name!r} at {rt.s.rate:g} Hz (the robot resting on its "
                    "four feet: pre-flight checks them against the calibration)")
            return rt.run()
        finally:
            self.done = True


def _with_signals(rt: Runtime) -> RunSummary:
    """``rt.run()`` with ``run``'s signals (tests/test_runtime.py calls it in-process)."""
    stop = _RunSignals()
    with _signals.handling(stop.on_signal):
        return stop.run(rt)
