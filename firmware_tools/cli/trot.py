"""``firmware-tools trot``: make the hand-made starting trot for an event (by IK)."""

from __future__ import annotations

import argparse

from firmware_tools.cli import add_robot_option, command_parser
from firmware_tools.cli.evaluate import evaluation_record, format_evaluation
from firmware_tools.io.outputs import check_outputs
from firmware_tools.model.events import EVENT_NAMES
from firmware_tools.model.gait import SYNC_RULES
from firmware_tools.model.robot import load_robot
from firmware_tools.model.templates import trot_gait
from firmware_tools.sim.reference import simulate

# The figures stored under ``evaluation`` are rounded to 1e-9 (m, m/s, rad/s, s): a sum over
# the cycle can differ in the last bits between library builds, and ``make gaits`` must leave
# git clean on any machine. (Waypoints are rounded in :func:`~firmware_tools.model.templates.
# canonical`.)
EVALUATION_DECIMALS = 9


def rounded(record: dict, decimals: int = EVALUATION_DECIMALS) -> dict:
    """``record`` with its float values rounded to ``decimals`` places (-0.0 as 0.0)."""
    return {k: (round(v, decimals) + 0.0 if isinstance(v, float) else v)
            for k, v in record.items()}


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = command_parser(sub, "trot",
        description="Build a trot from a foot path in the robot frame (stance stroke cut "
        "into --stance moves, then lift, carry, put down) and write it as a gait table.",
    )
    p.add_argument("--event", choices=EVENT_NAMES, default="sprint")
    p.add_argument("--out", required=True, metavar="GAIT.yaml")
    add_robot_option(p)
    p.add_argument("--stride", type=float, default=None,
                   help="stance stroke length, m (the event's: sprint 0.018, rotation 0.02)")
    p.add_argument("--reach", type=float, default=0.08,
                   help="neutral foot distance from the hip in the leg frame, m (0.08)")
    p.add_argument("--height", type=float, default=0.12, help="body height over the feet, m")
    p.add_argument("--lift", type=float, default=0.02, help="swing foot lift, m (0.02)")
    p.add_argument("--stance", type=int, default=4, help="moves in the stance stroke (4)")
    p.add_argument("--name", help="gait name (default trot-EVENT)")
    p.add_argument("--sync", choices=SYNC_RULES, default="pair",
                   help="the gait engine's lift-off rule (SPEC §5): pair (default: a diagonal "
                   "group leaves the ground together) or report (the report's per-leg rule)")
    return p


def run(args: argparse.Namespace) -> int:
    from firmware_tools.io.errors import UserError
    from firmware_tools.model.events import event_spec

    if args.stance < 1:
        raise UserError(f"--stance must be at least 1, got {args.stance}")
    if args.stride is None:
        args.stride = event_spec(args.event).trot_stride
    for name in ("stride", "reach", "height", "lift"):
        value = getattr(args, name)
        if not 0 <= value <= 1:  # also refuses nan and inf
            raise UserError(f"--{name} must be in [0, 1] m, got {value}")
    robot = load_robot(args.robot)
    check_outputs({"--out": args.out}, {"--robot": robot.source})
    gait = trot_gait(robot, args.event, args.stride, args.reach, args.height, args.lift,
                     args.stance, args.name, args.sync)
    ev = simulate(gait, robot)
    gait = gait.with_waypoints(gait.waypoints, evaluation=rounded(evaluation_record(ev)))
    gait.save(args.out)
    print(f"wrote {args.out}")
    print(format_evaluation(ev, gait.name))
    return 0

