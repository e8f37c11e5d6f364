"""``firmware-tools upload GAIT.yaml``: install a gait into the robot's gait store."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from firmware_tools.calibration.file import default_calibration_path, load_calibration
from firmware_tools.cli import add_robot_option, command_parser
from firmware_tools.io.errors import UserError
from firmware_tools.io.paths import gait_file
from firmware_tools.model.robot import RobotDescription, load_robot
from firmware_tools.runtime.store import (
    DEFAULT_MIN_SUCCESS,
    default_store,
    read_index,
    robustness_hint,
    stored_robustness,
    upload,
)


def add_store_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--store", metavar="DIR",
                   help="gait store folder (default: <robot folder>/store)")
    p.add_argument("--calibration", metavar="CAL.yaml",
                   help="calibration (default: <robot folder>/calibration/<robot>.yaml)")


def load_current_calibration(args: argparse.Namespace, robot: RobotDescription):  # noqa: ANN201
    path = Path(args.calibration) if args.calibration else default_calibration_path(robot)
    if not path.exists():
        raise UserError(f"no calibration at {path}: run `firmware-tools calibrate` first, or "
                        "give --calibration FILE")
    return load_calibration(path, robot)


def store_path(args: argparse.Namespace, robot: RobotDescription) -> Path:
    return Path(args.store) if args.store else default_store(robot)


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = command_parser(sub, "upload",
        description="Check a gait (valid file, made for this robot, within joint limits, valid "
        "in the simulator, every servo setpoint encodable through the calibration, and a stored "
        "robustness report good enough: `firmware-tools robustness GAIT --write`) and install "
        "it atomically under its name. A refused gait leaves the store as it was.")
    p.add_argument("gait", nargs="?", metavar="GAIT",
                   help="a gait file, or a shipped gait by name (sprint, rotation, ...)")
    add_robot_option(p)
    add_store_options(p)
    p.add_argument("--list", action="store_true", help="list the installed gaits")
    p.add_argument("--min-success", type=fraction, default=DEFAULT_MIN_SUCCESS,
                   metavar="FRACTION",
                   help="the least fraction of the robustness report's random robots that must "
                   "walk (no fall or fault, statically: SPEC §6c) at 70 %% of the model's speed "
                   "or more (default "
                   f"{DEFAULT_MIN_SUCCESS:g}; 0.8 or 80%%)")
    p.add_argument("--force", action="store_true",
                   help="install even without a robustness report or below --min-success "
                   "(with a warning); every other check still applies")
    return p


def fraction(text: str) -> float:
    """``0.7`` or ``70%``: a fraction in [0, 1]."""
    t = text.strip()
    try:
        v = float(t[:-1]) / 100.0 if t.endswith("%") else float(t)
    except ValueError:
        v = float("nan")
    if not 0.0 <= v <= 1.0:  # also nan
        raise argparse.ArgumentTypeError(f"must be a fraction in [0, 1] (0.7) or a percentage "
                                         f"(70%), got {text!r}")
    return v


def run(args: argparse.Namespace) -> int:
    robot = load_robot(args.robot)
    store = store_path(args, robot)
    if args.list:
        index = read_index(store)
        if not index:
            print(f"no gaits installed in {store}")
        for e in index.values():
            score = "invalid" if e.score is None else f"{e.score:+.4f}"
            print(f"{e.name:24s} {e.event:9s} score {score:>9s}  sha256 {e.sha256[:12]}  "
                  f"{e.installed}")
        return 0
    if not args.gait:
        raise UserError("give GAIT.yaml to install, or --list")
    cal = load_current_calibration(args, robot)
    path = gait_file(args.gait)
    entry = upload(path, robot, cal, store, None if args.force else args.min_success)
    print(f"installed {entry.name!r} ({entry.event}, score {entry.score:+.4f}) in {store} "
          f"sha256 {entry.sha256[:12]}")
    text, warn = robustness_line(path, robot, args.min_success, args.force)
    print(text, file=sys.stderr if warn else sys.stdout)
    return 0


def robustness_line(path: Path, robot: RobotDescription, min_success: float,
                    force: bool, command: str = "upload") -> tuple[str, bool]:
    """The installed gait's stored robustness, so the user sees what was installed, and
    whether it is a warning: with ``--force``, a gait that would have been refused
    (``command``: whose ``--force`` the refusal names)."""
    from firmware_tools.model.gait import load_gait
    from firmware_tools.runtime.store import UploadRefused

    gait = load_gait(path, robot)
    try:
        rob = stored_robustness(gait, robot, command)
    except UploadRefused as exc:  # only reachable with --force
        return f"warning: installed with --force: {exc}", True
    if rob is None:
        return (f"warning: installed with --force: no robustness report; make one: "
                f"{robustness_hint(path)}"), True
    if force and rob.success < min_success:
        return (f"warning: installed with --force: {rob.summary}; below the threshold "
                f"{min_success:.0%}"), True
    return rob.summary, False
