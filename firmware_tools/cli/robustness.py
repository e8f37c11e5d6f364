"""``firmware-tools robustness GAIT``: how a gait does on many plausible robots."""

from __future__ import annotations

import argparse
import json
import sys

from firmware_tools.cli import add_robot_option, command_parser
from firmware_tools.cli.upload import fraction
from firmware_tools.io.errors import UserError
from firmware_tools.io.outputs import check_outputs
from firmware_tools.io.paths import gait_file
from firmware_tools.model.gait import load_gait
from firmware_tools.model.robot import load_robot
from firmware_tools.runtime.store import DEFAULT_MIN_SUCCESS, gate_verdict


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = command_parser(
        sub, "robustness",
        description="Play a gait on the physics on many plausible robots: the fixed single "
        "perturbations (friction, masses, CoG, gains, torque limit, latency, calibration "
        "error, timestep), a seeded set of random robots drawn from the robot description's "
        "`randomise:` ranges, tiny perturbations (gains ±5 %, friction ±2 %) for the spread, "
        "and one long nominal run. Prints success fractions (no fall or fault, static walking "
        "by the robot's physics: bounds, at least 50 % and 70 % of the model's speed), speed "
        "quantiles (as measured, and as scored: a fall, a fault or a static failure counts 0) "
        "and the static-walking figures (static failures, median flight and CG outside the "
        "loaded support). Ends with the verdict of upload's gate on the random set: PASS (exit "
        "0) at --min-success or more, FAIL (exit 1) below; NOT JUDGED (exit 0) with --random 0.")
    p.add_argument("gait", metavar="GAIT", help="a gait file, or a shipped gait by name")
    add_robot_option(p)
    p.add_argument("--cycles", type=int, default=20, help="gait cycles per run (20)")
    p.add_argument("--random", type=int, default=32, help="random robots (32)")
    p.add_argument("--seed", type=int, default=1, help="seed of the random robots (1)")
    p.add_argument("--tiny", type=int, default=8, help="tiny perturbations for the spread (8)")
    p.add_argument("--long", type=int, default=60, help="cycles of the long run (60; 0: none)")
    p.add_argument("--workers", type=int, help="processes (default: all cores)")
    p.add_argument("--cluster", metavar="ADDRESS",
                   help="run on a Dask cluster (tcp://HOST:8786, or `local`; docs/CLUSTER.md)")
    p.add_argument("--evaluator", choices=("fast", "runtime"), default="fast",
                   help="fast: the runtime's rules compiled (default); runtime: the Python "
                   "runtime on the simulated servos, the reference (the same figures, slower)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--write", action="store_true",
                   help="store the report in the gait file's evaluation (robustness)")
    p.add_argument("--min-success", type=fraction, default=DEFAULT_MIN_SUCCESS,
                   metavar="FRACTION",
                   help="the verdict's threshold, as upload's: the least fraction of the random "
                   f"robots that must succeed (default {DEFAULT_MIN_SUCCESS:g}; 0.8 or 80%%)")
    return p


def run(args: argparse.Namespace) -> int:
    for name in ("cycles", "random", "tiny", "long"):
        v = getattr(args, name)
        if v < (1 if name == "cycles" else 0):
            raise UserError(f"--{name} must be at least {1 if name == 'cycles' else 0}, got {v}")
    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers must be at least 1, got {args.workers}")
    robot = load_robot(args.robot)
    path = gait_file(args.gait)
    gait = load_gait(path, robot)
    check_outputs({"--write": path if args.write else None}, {"--robot": robot.source})
    from firmware_tools.optimise.executors import make_executor
    from firmware_tools.physics.robustness import robustness

    bar = None
    if not args.json and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(unit="run", desc=f"robustness {gait.name}", file=sys.stderr)

    def progress(done: int, total: int) -> None:
        if bar is not None:
            bar.total = total
            bar.update(done - bar.n)
        elif not args.json:  # a log: one line per batch of runs
            print(f"robustness {gait.name}: {done}/{total} runs", file=sys.stderr, flush=True)

    with make_executor(args.cluster, args.workers) as ex:
        try:
            report = robustness(gait, robot, cycles=args.cycles, random=args.random,
                                seed=args.seed, tiny=args.tiny, long_cycles=args.long,
                                executor=ex, progress=progress, evaluator=args.evaluator)
        finally:
            if bar is not None:
                bar.close()
    stored = report.to_dict()
    passed, verdict = gate_verdict(stored, gait, robot, args.min_success)
    if args.json:
        print(json.dumps({"gait": gait.name, **stored,
                          "verdict": {"passed": passed, "line": verdict}}))
    else:
        print(report.format())
    if args.write:
        from firmware_tools.io.paths import is_packaged

        if is_packaged(path):
            raise UserError(f"--write: {path} is a shipped gait inside the installed package; "
                            "copy it into your robot folder first")
        evaluation = dict(gait.evaluation or {})
        evaluation["robustness"] = stored
        gait.with_waypoints(gait.waypoints, evaluation=evaluation).save(path)
        if not args.json:
            print(f"stored in {path} (evaluation.robustness)")
    if not args.json:
        print(verdict)
    return 1 if passed is False else 0
