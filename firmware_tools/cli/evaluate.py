"""``firmware-tools evaluate GAIT.yaml``: score a gait on the reference simulator."""

from __future__ import annotations

import argparse
import json
import math

from firmware_tools.cli import add_robot_option, command_parser
from firmware_tools.io.paths import gait_file, packaged_gaits
from firmware_tools.model.events import EVENT_NAMES, event_spec
from firmware_tools.model.fitness import FITNESSES
from firmware_tools.model.gait import load_gait
from firmware_tools.model.robot import load_robot
from firmware_tools.sim.reference import Evaluation, simulate


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = command_parser(sub, "evaluate",
        description="Simulate one cycle of a gait table and print its score. Exits 0 whenever "
        "the file was read, whatever the score; 2 with one line for a bad file.",
    )
    p.add_argument("gait", metavar="GAIT",
                   help="gait table to evaluate: a file, or a shipped gait by name "
                   f"({', '.join(packaged_gaits())})")
    add_robot_option(p)
    p.add_argument("--event", choices=EVENT_NAMES, help="score as this event (default: the file's)")
    p.add_argument("--fitness", choices=FITNESSES, default="grounded",
                   help="grounded (SPEC §6b, default) or the report's (§6)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    return p


def run(args: argparse.Namespace) -> int:
    robot = load_robot(args.robot)
    gait = load_gait(gait_file(args.gait), robot)
    ev = simulate(gait, robot, event=args.event, fitness=args.fitness)
    if args.json:
        print(json.dumps(evaluation_json(ev, gait.name)))
    else:
        print(format_evaluation(ev, gait.name))
    return 0


def evaluation_json(ev: Evaluation, name: str | None = None) -> dict:
    out = {"gait": name, **ev.to_dict()}
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in out.items()}


def evaluation_record(ev: Evaluation) -> dict:
    """What a gait table records under ``evaluation`` (the JSON fields, no gait name)."""
    return {k: v for k, v in evaluation_json(ev).items() if k != "gait"}


def format_evaluation(ev: Evaluation, name: str) -> str:
    unit = event_spec(ev.event).speed_unit
    if not ev.valid:
        return (f"{name}: INVALID ({ev.reason}) after {ev.cycle_time:.3f} s "
                f"[{ev.event}, {ev.fitness} fitness]")
    return (
        f"{name}: score {ev.score:+.4f} [{ev.event}, {ev.fitness} fitness]  "
        f"speed {ev.speed:.4f} {unit}  cycle {ev.cycle_time:.3f} s  "
        f"penalty {ev.penalty:.3f} (stability {ev.stability_penalty:.3f}, "
        f"ground {ev.ground_penalty:.3f})  max level {ev.max_level * 1000:.2f} mm  "
        f"max slip {ev.max_slip * 1000:.2f} mm"
    )
