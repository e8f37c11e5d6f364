"""``firmware-tools jig --out board.pdf``: the zero-pose fixture and mark board, printable 1:1."""

from __future__ import annotations

import argparse

from firmware_tools.calibration.board import board_pages, write_board
from firmware_tools.calibration.jig import load_jig
from firmware_tools.cli import add_robot_option, command_parser
from firmware_tools.io.outputs import check_outputs
from firmware_tools.io.paths import JIG_FILE
from firmware_tools.model.robot import load_robot


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = command_parser(
        sub, "jig",
        description="Draw the zero-pose fixture (a leg at q = 0 on a cradle outline) and, per "
        "leg, the mark board (the jig's marks FK(q) on the leg frame's ground plane, numbered "
        "as `firmware-tools calibrate` numbers them: FL 0, FL 1, ...), 1:1 with a 50 mm scale "
        "bar. PDF: one A4-landscape page each (larger if needed); SVG and PNG: the pages "
        "stacked on one sheet. Print at 100 % (actual size).")
    p.add_argument("--out", metavar="FILE", required=True, help="board.pdf, board.svg or .png")
    p.add_argument("--jig", metavar="FILE",
                   help=f"calibration jig (default: the robot folder's {JIG_FILE} if it has "
                   "one, else the shipped one)")
    add_robot_option(p)
    return p


def run(args: argparse.Namespace) -> int:
    robot = load_robot(args.robot)
    jig = load_jig(args.jig, robot)
    check_outputs({"--out": args.out}, {"--jig": jig.source, "--robot": robot.source})
    out = write_board(robot, jig, args.out)
    sizes = ", ".join(f"{p.width:.0f} x {p.height:.0f}" for p in board_pages(robot, jig))
    print(f"wrote {out}: jig {jig.name!r} for robot {robot.name!r}, pages (mm) {sizes}; "
          "print at 100 % and check the 50 mm bar")
    return 0
