"""``firmware-tools crawl``: make the hand-made starting crawl for an event (by IK).

The sibling of ``trot``: one leg in the air at a time (in the order ``--order``), the
body shifted over the next support triangle before each swing, the legs in beats
(the ``sequence`` lift-off rule, the ``beat`` motion; SPEC §3-§5, model/templates.py).
"""

from __future__ import annotations

import argparse

from firmware_tools.cli import add_robot_option, command_parser
from firmware_tools.cli.evaluate import evaluation_record, format_evaluation
from firmware_tools.cli.trot import rounded
from firmware_tools.io.outputs import check_outputs
from firmware_tools.model.events import EVENT_NAMES
from firmware_tools.model.templates import CRAWL_DEFAULTS


def _defaults(key: str, unit: str = "") -> str:
    """The events' defaults of ``key``, for the help: ``sprint 0.0651, rotation 0.0794``."""
    def show(v: object) -> str:
        return " ".join(v) if isinstance(v, tuple) else f"{v:g}{unit}"
    return ", ".join(f"{e} {show(d[key])}" for e, d in CRAWL_DEFAULTS.items())


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = command_parser(sub, "crawl",
        description="Build a crawl (one leg in the air at a time, three feet down, the "
        "body shifted over the next support triangle before each swing) from foot paths "
        "in the robot frame, and write it as a gait table (sync: sequence, motion: beat).",
    )
    p.add_argument("--event", choices=EVENT_NAMES, default="sprint")
    p.add_argument("--out", required=True, metavar="GAIT.yaml")
    add_robot_option(p)
    p.add_argument("--stride", type=float, default=None,
                   help="the body's travel per cycle: m for a sprint, rad for a rotation "
                   f"({_defaults('stride')})")
    p.add_argument("--reach", type=float, default=None,
                   help=f"neutral foot distance from the hip in the leg frame, m "
                   f"({_defaults('reach')})")
    p.add_argument("--height", type=float, default=None,
                   help=f"body height over the feet, m ({_defaults('height')})")
    p.add_argument("--lift", type=float, default=None,
                   help=f"swing foot lift, m ({_defaults('lift')})")
    p.add_argument("--hover", type=float, default=None,
                   help="the swing ends this high over its touch-down point and lands in the "
                   f"next shift, m ({_defaults('hover')})")
    p.add_argument("--margin", type=float, default=None,
                   help="how far inside the support triangle the body shift puts the CG, m "
                   f"({_defaults('margin')})")
    p.add_argument("--max-shift", type=float, default=None,
                   help=f"the largest body shift, m ({_defaults('max_shift')})")
    p.add_argument("--order", nargs=4, metavar="LEG", default=None,
                   help=f"the legs' swing order ({_defaults('order')})")
    p.add_argument("--shift-beats", type=int, default=None,
                   help=f"beats of each body shift, four feet down ({_defaults('shift_beats')})")
    p.add_argument("--swing-beats", type=int, default=None,
                   help=f"beats of each swing, at least 2 ({_defaults('swing_beats')})")
    p.add_argument("--name", help="gait name (default: the --out file's name)")
    return p


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from firmware_tools.io.errors import IKError, UserError
    from firmware_tools.model.robot import load_robot
    from firmware_tools.model.templates import CrawlShape, crawl_gait
    from firmware_tools.sim.reference import simulate

    d = CRAWL_DEFAULTS[args.event]
    for name in ("reach", "height", "lift", "hover", "margin", "max_shift", "shift_beats",
                 "swing_beats"):
        if getattr(args, name) is None:
            setattr(args, name, d[name])
    for name in ("reach", "height", "lift", "hover", "margin", "max_shift"):
        value = getattr(args, name)
        if not 0 <= value <= 1:  # also refuses nan and inf
            raise UserError(f"--{name.replace('_', '-')} must be in [0, 1] m, got {value}")
    if args.stride is not None and not 0 < args.stride <= 1:
        raise UserError(f"--stride must be in (0, 1] (m or rad per cycle), got {args.stride}")
    if args.shift_beats < 1 or args.swing_beats < 2:
        raise UserError(f"--shift-beats must be at least 1 and --swing-beats at least 2, got "
                        f"{args.shift_beats} and {args.swing_beats}")
    shape = CrawlShape(args.shift_beats, args.swing_beats)
    if shape.K > 64:
        raise UserError(f"--shift-beats {args.shift_beats} and --swing-beats "
                        f"{args.swing_beats} make {shape.K} waypoints, more than the 64 a "
                        "gait may have: give fewer beats")
    robot = load_robot(args.robot)
    check_outputs({"--out": args.out}, {"--robot": robot.source})
    name = args.name or Path(args.out).stem
    try:
        gait = crawl_gait(robot, args.event, args.stride, args.reach, args.height, args.lift,
                          args.max_shift, args.margin, tuple(args.order) if args.order else
                          None, shape, name, args.hover)
    except IKError as exc:
        raise UserError(f"{exc}: the crawl's feet are out of this robot's reach; try a "
                        "smaller --stride, --max-shift or --reach") from None
    except ValueError as exc:
        raise UserError(f"--order: {exc}") from None
    ev = simulate(gait, robot)
    gait = gait.with_waypoints(gait.waypoints, evaluation=rounded(evaluation_record(ev)))
    gait.save(args.out)
    margin = gait.provenance["min_margin"]
    print(f"wrote {args.out}")
    print(format_evaluation(ev, gait.name))
    print(f"support: the CG {margin * 1000:.1f} mm inside the support triangle at the "
          f"least (asked {args.margin * 1000:.1f} mm; body shifts up to "
          f"{args.max_shift * 1000:.0f} mm)")
    return 0
