"""``firmware-tools calibrate``: offsets and signs by the zero pose and FK round trip."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

from firmware_tools import LEGS
from firmware_tools.calibration.file import default_calibration_path, load_calibration
from firmware_tools.calibration.jig import load_jig
from firmware_tools.calibration.procedure import (
    CalibrationSettings,
    Operator,
    ResidualTooLarge,
    calibrate,
    calibration_verdict,
    format_table,
    verify,
)
from firmware_tools.cli import add_robot_option, command_parser
from firmware_tools.cli._bus import (
    add_bus_options,
    add_yes_option,
    describe_bus,
    open_bus,
    real_bus,
)
from firmware_tools.cli._confirm import confirm, stdin_is_terminal
from firmware_tools.io.errors import UserError
from firmware_tools.io.outputs import check_outputs
from firmware_tools.io.paths import JIG_FILE
from firmware_tools.model.robot import RobotDescription, load_robot
from firmware_tools.servos.base import read_answering


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = command_parser(sub, "calibrate",
        description="Servos limp; the operator puts the legs in the zero-pose jig (offsets), "
        "then each foot on the jig's marks (signs). Writes the calibration atomically, keeping "
        "the previous file as .bak. With --verify, only the round trip against an existing "
        "calibration, writing nothing. On a real bus (not --bus virtual) it shows what it will "
        "do and asks for a typed `yes` first (--yes skips it). Ends with a verdict line: the "
        "largest foot residual against --residual-tol, exit 1 above it (nothing written).")
    add_robot_option(p)
    add_bus_options(p)
    p.add_argument("--jig", metavar="FILE",
                   help=f"calibration jig (default: the robot folder's {JIG_FILE} if it has "
                   "one, else the shipped one)")
    p.add_argument("--legs", default=",".join(LEGS), help="legs to calibrate, e.g. FL,RR (all)")
    p.add_argument("--out", metavar="CAL.yaml",
                   help="where to write (default: <robot folder>/calibration/<robot>.yaml)")
    p.add_argument("--verify", metavar="CAL.yaml", help="check an existing calibration only")
    p.add_argument("--operator", choices=OPERATORS, metavar="{prompt,emulated}",
                   help="who places the legs: `prompt`, a person answering the prompts on "
                   "stdin (default on a real bus), or `emulated`, the emulated operator "
                   "(default on --bus virtual; only there). `--bus virtual --operator prompt` "
                   "rehearses the real prompts: each answer (Enter) then has the emulated "
                   "legs placed as asked")
    p.add_argument("--placement-noise", type=float, default=0.5, metavar="MM",
                   help="virtual bus: the emulated operator's foot placement noise, mm (0.5)")
    p.add_argument("--samples", type=int, default=10, help="readings per pose (10)")
    p.add_argument("--residual-tol", type=float, default=3.0, metavar="MM",
                   help="largest foot residual accepted, mm (3)")
    add_yes_option(p, "calibrate")
    return p


def parse_legs(text: str) -> list[int]:
    out = []
    for name in text.split(","):
        name = name.strip().upper()
        if name not in LEGS:
            raise UserError(f"--legs: unknown leg {name!r} (expected some of {', '.join(LEGS)})")
        if LEGS.index(name) not in out:
            out.append(LEGS.index(name))
    return sorted(out)


#: ``--operator``: who places the legs.
OPERATORS = ("prompt", "emulated")


def operator_kind(args: argparse.Namespace) -> str:
    """``--operator``, or its default: emulated on ``--bus virtual``, prompt on a real bus;
    the emulated operator on a real bus is refused in one line."""
    kind = args.operator or ("prompt" if real_bus(args) else "emulated")
    if kind == "emulated" and real_bus(args):
        raise UserError("--operator emulated needs --bus virtual (it places the emulated "
                        "robot's legs); on a real bus a person answers the prompts: "
                        "--operator prompt (the default)")
    return kind


NO_TERMINAL = ("calibration needs an operator at a terminal to place the legs and press "
               "Enter, and stdin is not one: run it in a terminal, or use --bus virtual for "
               "the emulated robot")


def require_terminal(stream: object | None = None) -> None:
    """Refuse (one line) to calibrate without a person at a terminal on stdin.

    Checked before the bus is opened, so nothing moves and nothing is written: with stdin
    a pipe, a file or /dev/null, every prompt would end in an EOF.
    """
    if not stdin_is_terminal(stream):
        raise UserError(NO_TERMINAL)


class TerminalOperator:
    """A person at a terminal: clear prompts, Enter to confirm, Ctrl-C aborts (nothing
    written). The end of input at a prompt (Ctrl-D, the terminal gone) is a one-line
    :class:`UserError`; either way ``on_abort`` (the bus's exit motor mode) runs first, so
    the servos are left limp whatever state they were in."""

    def __init__(self, robot: RobotDescription,
                 on_abort: Callable[[], object] | None = None) -> None:
        self.robot = robot
        self.on_abort = on_abort

    def _ask(self, prompt: str) -> None:
        try:
            input(prompt)
        except (EOFError, KeyboardInterrupt) as exc:
            if self.on_abort is not None:
                self.on_abort()
            if isinstance(exc, KeyboardInterrupt):
                raise
            print(file=sys.stderr)  # end the unanswered prompt's line
            raise UserError("calibration aborted: end of input at the operator prompt "
                            "(servos left limp, nothing written); run it again in a "
                            "terminal") from None

    def zero_pose(self, legs: list[int]) -> None:
        names = ", ".join(LEGS[i] for i in legs)
        self._ask(f"Servos are limp. Put leg(s) {names} in the zero-pose fixture (jig board "
                  "page 1, `firmware-tools jig --out board.pdf`: q1 = q2 = q3 = 0, leg straight "
                  "out, level), hold still, press Enter (Ctrl-C aborts) ")

    def mark(self, leg: int, index: int, q: np.ndarray, foot: np.ndarray) -> None:
        from firmware_tools.calibration.board import board_page_of, mark_label

        self._ask(f"Place the {LEGS[leg]} foot on mark {mark_label(leg, index)} (jig board "
                  f"page {board_page_of(leg)}: x {foot[0] * 1000:.1f} y {foot[1] * 1000:.1f} mm, "
                  f"{-foot[2] * 1000:.1f} mm below the hip axis); hold it still, press Enter ")

    def between_samples(self) -> None:
        pass


class RehearsalOperator:
    """``--bus virtual --operator prompt``: the real prompts, answered on stdin, and after
    each answer the emulated hands place the emulated legs as the prompt asked (so that the
    rehearsal ends in a real verdict)."""

    def __init__(self, person: TerminalOperator, hands: Operator) -> None:
        self.person = person
        self.hands = hands

    def zero_pose(self, legs: list[int]) -> None:
        self.person.zero_pose(legs)
        self.hands.zero_pose(legs)

    def mark(self, leg: int, index: int, q: np.ndarray, foot: np.ndarray) -> None:
        self.person.mark(leg, index, q, foot)
        self.hands.mark(leg, index, q, foot)

    def between_samples(self) -> None:
        self.hands.between_samples()


def run(args: argparse.Namespace) -> int:
    robot = load_robot(args.robot)
    jig = load_jig(args.jig, robot)
    legs = parse_legs(args.legs)
    if not 2 <= args.samples <= 1000:
        raise UserError(f"--samples must be in [2, 1000], got {args.samples}")
    if not 0 <= args.placement_noise <= 100:
        raise UserError(f"--placement-noise must be in [0, 100] mm, got {args.placement_noise}")
    if not 0 < args.residual_tol <= 100:  # also refuses nan, which would disable the check
        raise UserError(f"--residual-tol must be in (0, 100] mm, got {args.residual_tol}")
    settings = CalibrationSettings(samples=args.samples, residual_tol=args.residual_tol / 1000)
    out = Path(args.out) if args.out else default_calibration_path(robot)
    checked = load_calibration(args.verify, robot) if args.verify else None
    check_outputs({"--out": out if args.out or not args.verify else None,
                   "--can-log": args.can_log},
                  {"--verify": args.verify, "--emulator-truth": args.emulator_truth,
                   "--jig": jig.source, "--robot": robot.source})
    kind = operator_kind(args)
    if real_bus(args):
        require_terminal()  # before the bus opens: nothing moves, nothing is written
    previous = None
    if checked is None and len(legs) < 4:
        if not out.exists():
            raise UserError(f"--legs {args.legs}: no calibration at {out} to take the other "
                            "legs from; calibrate all legs first")
        previous = load_calibration(out, robot)
    if real_bus(args):
        names = ",".join(LEGS[i] for i in legs)
        doing = (f"verify {args.verify} on legs {names} (nothing written)" if checked is not None
                 else f"calibrate legs {names}, writing {out}")
        lines = [f"about to {doing} on a real bus: every servo is set limp (torque off) and "
                 "you place the legs by hand",
                 f"  robot {robot.name!r} ({robot.source}), jig {jig.name!r}, "
                 f"{describe_bus(args)}"]
        if not confirm("calibrate", lines, args.yes, prompt="Type yes to start: "):
            print("calibrate: not armed: nothing moved, nothing written", file=sys.stderr)
            return 2
    with open_bus(args, robot) as s:
        ping = read_answering(s.bus)  # a frame lost under load is not a dead servo
        if ping.missing:
            s.bus.exit_motor_mode()
            print(f"no reply from: {s.bus.describe_missing(ping.missing)}")
            return 1
        operator: Operator = TerminalOperator(robot, on_abort=s.bus.exit_motor_mode)
        if s.emulator is not None:
            from hil.operator import EmulatedOperator

            rng = np.random.default_rng(args.emulator_seed)
            hands = EmulatedOperator(s.emulator, robot, rng, args.placement_noise / 1000,
                                     jig.zero_pose_tolerance)
            operator = (hands if kind == "emulated" else
                        RehearsalOperator(TerminalOperator(robot,
                                                           on_abort=s.bus.exit_motor_mode),
                                          hands))
            if kind == "prompt":
                print("rehearsal on the virtual bus: answer the prompts as on the robot "
                      "(Enter); the emulated legs are placed after each answer", flush=True)
        if checked is not None:
            results = verify(s.bus, robot, jig, operator, legs, checked, settings)
            print(f"verify {args.verify} with jig {jig.name!r}:")
            print(format_table(results))
            passed, verdict = calibration_verdict(results, settings, verified=True)
            print(verdict)
            return 0 if passed else 1
        try:
            result = calibrate(s.bus, robot, jig, operator, legs, settings, previous)
        except ResidualTooLarge as exc:  # measured, and refused: the verdict, not a typo
            print(f"verdict: FAIL (exit 1): {exc}; nothing written")
            return 1
    saved = result.calibration.save(out)
    print(format_table(result.legs))
    backup = saved.with_name(saved.name + ".bak")
    print(f"wrote {saved}" + (f" (previous kept as {backup})" if backup.exists() else ""))
    print(calibration_verdict(result.legs, settings)[1])
    return 0
