"""``firmware-tools export GAIT``: a gait as a C header or binary for a microcontroller."""

from __future__ import annotations

import argparse
from pathlib import Path

from firmware_tools.calibration.file import load_calibration
from firmware_tools.cli import add_robot_option, command_parser
from firmware_tools.export.table import STEP_RAD, fixed_gait, to_binary, to_c_header
from firmware_tools.io.errors import UserError
from firmware_tools.io.fileio import atomic_write_bytes, atomic_write_text
from firmware_tools.io.outputs import check_outputs
from firmware_tools.io.paths import gait_file
from firmware_tools.model.gait import load_gait
from firmware_tools.model.robot import load_robot

FORMATS = {"c": (".h",), "bin": (".bin",)}


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = command_parser(
        sub, "export",
        description="Encode a gait as fixed point (int16 counts of 1e-4 rad) with its rp mask, "
        "K, the phase structure (leg groups, start waypoints, lift-off rule, motion), the "
        "robot's sha256, a CRC-32 of the table and the servo ids: a C header "
        "(--format c) or a versioned little-endian binary (--format bin), both described in "
        "docs/HARDWARE.md. With --calibration the table holds servo angles sign*q + offset "
        "and the offsets and signs are included; without, model angles.")
    p.add_argument("gait", metavar="GAIT", help="gait file, or a shipped gait's name")
    p.add_argument("--format", choices=sorted(FORMATS),
                   help="c or bin (default: from the --out suffix, .h or .bin)")
    p.add_argument("--out", metavar="FILE", required=True, help="file to write (atomically)")
    p.add_argument("--calibration", metavar="CAL.yaml",
                   help="apply this calibration: the table holds servo angles")
    p.add_argument("--name", metavar="IDENT",
                   help="C identifier prefix (default: the gait's name, e.g. trot_sprint)")
    add_robot_option(p)
    return p


def output_format(args: argparse.Namespace) -> str:
    """The format asked for, or the one the --out suffix names; a one-line error otherwise."""
    suffix = Path(args.out).suffix.lower()
    if args.format:
        return args.format
    for fmt, suffixes in FORMATS.items():
        if suffix in suffixes:
            return fmt
    raise UserError(f"--out {args.out}: cannot tell the format from the suffix {suffix!r}; "
                    "give --format c or --format bin (or name the file .h or .bin)")


def run(args: argparse.Namespace) -> int:
    fmt = output_format(args)
    robot = load_robot(args.robot)
    gait = load_gait(gait_file(args.gait), robot)
    cal = load_calibration(args.calibration, robot) if args.calibration else None
    check_outputs({"--out": args.out}, {"GAIT": gait.source, "--robot": robot.source,
                                        "--calibration": args.calibration})
    fg = fixed_gait(gait, robot, cal)
    if fmt == "c":
        out = atomic_write_text(args.out, to_c_header(fg, args.name))
    else:
        out = atomic_write_bytes(args.out, to_binary(fg))
    angles = "servo angles (calibration applied)" if fg.servo_angles else "model angles"
    print(f"wrote {out}: gait {gait.name!r}, K = {fg.K}, {angles} in int16 counts of "
          f"{STEP_RAD:g} rad, phases {gait.phases.describe()} (sync {gait.sync}, motion "
          f"{gait.motion}), CRC-32 0x{fg.crc32:08X}, robot sha256 {robot.sha256[:16]}")
    return 0
