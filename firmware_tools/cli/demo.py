"""``firmware-tools demo``: the whole chain on the virtual bus (what ``make demo`` runs).

Until the servo bus and runtime land, it evaluates the shipped gaits.
"""

from __future__ import annotations

import argparse

from firmware_tools.cli import add_robot_option
from firmware_tools.cli.evaluate import format_evaluation
from firmware_tools.gait import load_gait
from firmware_tools.robot import REPO_ROOT, load_robot
from firmware_tools.sim import simulate

SHIPPED = ("trot-sprint", "trot-rotation", "sprint", "rotation")


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser("demo", help="run the demo chain (make demo)",
                       description="Evaluate the shipped gaits under both fitnesses.")
    add_robot_option(p)
    return p


def run(args: argparse.Namespace) -> int:
    robot = load_robot(args.robot)
    print(f"robot {robot.name!r} ({robot.source}), sha256 {robot.sha256[:16]}…")
    for name in SHIPPED:
        path = REPO_ROOT / "gaits" / f"{name}.yaml"
        if not path.exists():
            continue
        gait = load_gait(path, robot)
        for fitness in ("grounded", "report"):
            print(format_evaluation(simulate(gait, robot, fitness=fitness), gait.name))
    return 0
