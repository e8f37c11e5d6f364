"""``firmware-tools``: one command line, one module per subcommand, thin over the library.

User mistakes (:class:`~firmware_tools.io.errors.UserError`) print one line and
exit 2; anything else is a bug and keeps its traceback.

A closed stdout (``firmware-tools replay X.rrd --summary | head -1``) ends quietly: no
traceback, no "Exception ignored" at exit. The exit code is the command's own when it
had finished (its output was only lost because the reader stopped reading: 0 after a
success, the failure's code after a fault); a command cut short by the closed pipe exits
:data:`EXIT_BROKEN_PIPE` (141 = 128 + SIGPIPE, what a shell reports for ``seq 99999 |
head -1``), never 0, unless it said its outcome first (:func:`report`).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import sys
import warnings
from collections.abc import Iterator, Sequence
from types import ModuleType
from typing import TextIO

from firmware_tools import __version__
from firmware_tools.io.errors import OtherRobotWarning, UserError

#: The subcommands: one module ``firmware_tools.cli.<name>`` each, with ``add_parser(sub)``
#: and ``run(args)``, and its one-line help here, so that ``firmware-tools --help`` lists
#: them all without importing any (the modules import numpy, MuJoCo, rerun ...).
COMMANDS: dict[str, str] = {
    "evaluate": "score a gait table (SPEC §5-§6b)",
    "simulate": "replay the simulator's time steps of a gait into a rerun log",
    "physics": "play a gait on a MuJoCo model of the robot (fall, slip, real speed)",
    "robustness": "how a gait does on many plausible robots (physics, perturbed)",
    "optimise": "optimise a gait (the report's GA, or CMA-ES) on the batched simulator",
    "trot": "make a starting trot gait from a simple foot path (IK)",
    "crawl": "make a starting crawl (one leg up, three down: statically stable) by IK",
    "calibrate": "fix each joint's offset and sign (zero pose + FK round trip)",
    "upload": "install a gait into the robot's gait store (or --list it)",
    "run": "run a gait (sprint / rotation) on the servos",
    "replay": "open a .rrd in the rerun viewer (--web, --summary)",
    "robot": "check a robot description and print its fingerprints (sha256)",
    "servos": "read every servo (torque off), list missing ones, show bus load",
    "demo": "run the whole chain on the virtual bus (make demo)",
    "jig": "draw the calibration jig and mark board at true scale (PDF, SVG, PNG)",
    "export": "write a gait as a C header or binary for a microcontroller",
    "init": "make a robot folder (robot.yaml, jig.yaml, README) to start from",
}

EXIT_USER_ERROR = 2
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE: a command cut short because nobody reads its output


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage mistake is one line (the usage is in --help)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_USER_ERROR, f"{self.prog}: error: {message} (see --help)\n")


def command_parser(sub: argparse._SubParsersAction, name: str, **kwargs: object
                   ) -> argparse.ArgumentParser:
    """The sub-parser of command ``name``, with its help line from :data:`COMMANDS`."""
    return sub.add_parser(name, help=COMMANDS[name], **kwargs)


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The whole command line; with ``only``, just that command's options in full (the
    others listed by name and help): ``firmware-tools run ...`` imports only ``cli.run``."""
    parser = _Parser(
        prog="firmware-tools",
        description="Optimise, calibrate, upload and run gaits of a 12-servo quadruped.",
    )
    parser.add_argument("--version", action="version", version=f"firmware-tools {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name, help_line in COMMANDS.items():
        if only is None or name == only:
            mod = importlib.import_module(f"firmware_tools.cli.{name}")
            p = mod.add_parser(sub)
            p.set_defaults(_run=mod.run)
        else:
            sub.add_parser(name, help=help_line)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``firmware-tools`` and ``python -m firmware_tools``.

    Ctrl-C, SIGTERM and SIGHUP (:mod:`firmware_tools.cli._signals`): during start-up the
    command does not start; while it runs, the first stops it cleanly and the second
    exits at once; either way exit 130 and no traceback."""
    from firmware_tools.cli import _signals

    old = _signals.start()  # before the command's module (numpy, MuJoCo ...) is imported
    try:
        return _main(argv, _signals)
    finally:
        _signals.finish(old, program=argv is None)


def _main(argv: Sequence[str] | None, signals: ModuleType) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    chosen = next((a for a in argv if not a.startswith("-")), "")
    parser = build_parser(chosen if chosen in COMMANDS else "")
    try:
        args = parser.parse_args(argv)
    except BrokenPipeError:  # --help into a closed pipe
        return _closed_stdout(0)
    if signals.received():  # during start-up: nothing was started
        _say(f"firmware-tools {args.command}: interrupted ({signals.first_signal()}) "
             "before it started")
        return 130
    signals.running()
    try:
        with _warning_lines():
            code = int(args._run(args) or 0)
    except UserError as exc:
        _say(f"firmware-tools {args.command}: error: {exc}")
        code = EXIT_USER_ERROR
    except KeyboardInterrupt:
        _say(f"firmware-tools {args.command}: interrupted"
             + (f" ({signals.first_signal()})" if signals.first_signal() else ""))
        code = 130
    except BrokenPipeError as exc:
        return _closed_stdout(getattr(exc, "exit_code", EXIT_BROKEN_PIPE))
    signals.settled(code)
    try:
        sys.stdout.flush()  # a closed stdout shows here, while the command's code is known
    except BrokenPipeError:
        return _closed_stdout(code)
    return code


def report(text: str, code: int = 0) -> int:
    """Print a command's final output and return ``code``; a closed stdout keeps ``code``
    (a fault stays non-zero, a finished read-only command stays 0)."""
    try:
        print(text)
    except BrokenPipeError as exc:
        exc.exit_code = code  # type: ignore[attr-defined]
        raise
    return code


def _say(line: str) -> None:
    """One line on stderr, which may be a closed pipe too."""
    try:
        print(line, file=sys.stderr)
    except (BrokenPipeError, ValueError):
        pass


@contextlib.contextmanager
def _warning_lines() -> Iterator[None]:
    """While a command runs, each :class:`OtherRobotWarning` (a file made for another
    robot, used on this one) is one ``warning:`` line on stderr, once per command however
    often the file is read; other warnings are shown as Python shows them."""
    seen: set[str] = set()
    with warnings.catch_warnings():
        warnings.simplefilter("always", OtherRobotWarning)
        shown = warnings.showwarning

        def show(message: Warning | str, category: type[Warning], filename: str,
                 lineno: int, file: TextIO | None = None, line: str | None = None) -> None:
            if not issubclass(category, OtherRobotWarning):
                shown(message, category, filename, lineno, file, line)
            elif str(message) not in seen:
                seen.add(str(message))
                _say(f"warning: {message}")

        warnings.showwarning = show
        yield


def _closed_stdout(code: int) -> int:
    """The standard recipe: point stdout at /dev/null so the interpreter's flush at exit
    does not raise (and print "Exception ignored") on the pipe nobody reads."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # no real stdout (tests capture it)
        pass
    return code


def add_robot_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--robot",
        metavar="FILE",
        default=None,
        help="robot description YAML, or a robot folder (default: ./robot.yaml, else "
        "$FIRMWARE_TOOLS_ROBOT, else the per-user folder's, else the packaged default)",
    )
