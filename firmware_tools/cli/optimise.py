"""``firmware-tools optimise``: improve a gait offline and write the best as a gait table."""

from __future__ import annotations

import argparse
import contextlib
import datetime as dt
import math
import shlex
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from firmware_tools import __version__
from firmware_tools.cli import add_robot_option, command_parser
from firmware_tools.cli.evaluate import evaluation_record, format_evaluation
from firmware_tools.io.errors import UserError
from firmware_tools.io.outputs import check_outputs
from firmware_tools.io.paths import gait_file, packaged_gait
from firmware_tools.model.events import EVENT_NAMES, EVENTS
from firmware_tools.model.fitness import FITNESSES
from firmware_tools.model.gait import SYNC_RULES, load_gait
from firmware_tools.model.robot import RobotDescription, load_robot

if TYPE_CHECKING:
    from firmware_tools.model.gait import GaitTable
    from firmware_tools.optimise.base import Optimiser
    from firmware_tools.optimise.driver import OptimiseResult

#: Initial scale per optimiser, tuned at 10,000 evaluations (docs/OPTIMISERS.md).
DEFAULT_SIGMA0 = {"ga": 0.005, "cmaes": 0.002}


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    from firmware_tools.optimise.base import OPTIMISERS

    p = command_parser(sub, "optimise",
        description="Search the waypoints' joint coordinates (never rp) within the joint limits "
        "for the best score, and write the best gait, its history (CSV) and the report's "
        "Figure 7 (PNG). Same seed and options give the same files.",
    )
    p.add_argument("--event", choices=EVENT_NAMES, required=True)
    p.add_argument("--out", required=True, metavar="GAIT.yaml", help="where to write the best gait")
    add_robot_option(p)
    p.add_argument("--from", dest="start", metavar="GAIT.yaml",
                   help="starting gait (default: gaits/trot-EVENT.yaml)")
    p.add_argument("--optimiser", choices=OPTIMISERS,
                   help="ga (the report's, SPEC §7) or cmaes; default per event: "
                   + ", ".join(f"{k} {v.default_optimiser}" for k, v in EVENTS.items()))
    p.add_argument("--fitness", choices=(*FITNESSES, "physics", "robust"), default="grounded",
                   help="grounded (default: SPEC §6b), report (§6 alone), physics (the "
                   "model speed, capped at the speed measured on the MuJoCo model over "
                   "--physics-cycles cycles / 0.7, less 10x the grounded penalty; a fall is "
                   "-inf), or robust (the --quantile of the physics speed over --robots "
                   "plausible robots, the same for every candidate; a fall or fault is 0)")
    p.add_argument("--robots", type=int, default=8,
                   help="--fitness robust: random plausible robots per candidate (8)")
    p.add_argument("--static", choices=("zero", "graded", "ignore"), default="zero",
                   help="--fitness robust: a robot on which the gait breaks the static-walking "
                   "rule (SPEC §6c) scores zero (default, the rule); graded: its speed "
                   "times (bound / figure)^2, which gives a search a slope towards static "
                   "walking while every candidate breaks it; or ignore: its speed (the "
                   "robust fitness before the rule; the report still counts it a failure)")
    p.add_argument("--success-bar", type=float, default=0.0, metavar="RATIO",
                   help="--fitness robust: a robot on which the gait makes less than RATIO of "
                   "its model speed keeps its speed times (ratio / RATIO)^4, so the search "
                   "scores what the robustness report calls a success (0.7 is its bar; "
                   "default 0: the speed alone)")
    p.add_argument("--quantile", type=float, default=0.2,
                   help="--fitness robust: the quantile of the speeds that scores (0.2)")
    p.add_argument("--recheck", type=int, default=32,
                   help="--fitness robust: the winner's robustness report on this many fresh "
                   "random robots (never met while optimising) and a 60-cycle run, stored in "
                   "its evaluation (32; 0: none)")
    p.add_argument("--population", type=int,
                   help="individuals per generation (GA default 90; CMA-ES default its own "
                   "4 + 3 ln n)")
    p.add_argument("--generations", type=int, default=200, help="generations (default 200)")
    p.add_argument("--budget", type=int,
                   help="stop after this many evaluations instead of counting generations")
    p.add_argument("--sigma0", type=float,
                   help="initial mutation / step scale, rad (default: "
                   + ", ".join(f"{k} {v}" for k, v in DEFAULT_SIGMA0.items()) + ")")
    p.add_argument("--tau", type=float, default=60.0,
                   help="GA: sigma_g = sigma0 exp(-g / tau) (default 60)")
    p.add_argument("--elite", type=int, default=5,
                   help="GA: best individuals carried over unchanged (default 5)")
    p.add_argument("--covariance", choices=("auto", "full", "diagonal"), default="auto",
                   help="CMA-ES: full covariance, diagonal (separable CMA-ES, cheaper per "
                   "generation), or auto: diagonal from 64 searched coordinates (default)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--workers", type=int, help="threads for the evaluator, or processes for "
                   "the physics (default: all cores)")
    p.add_argument("--evaluator", choices=("fast", "runtime"), default="fast",
                   help="--fitness physics|robust: the physics evaluator, fast (the runtime's "
                   "rules compiled, default) or runtime (the reference; the same scores)")
    p.add_argument("--cluster", metavar="ADDRESS",
                   help="--fitness physics|robust: run the physics checks on a Dask cluster, "
                   "given its scheduler's address (tcp://HOST:8786), or `local` for one "
                   "started here on 127.0.0.1 (needs `pip install firmware-tools[cluster]`; "
                   "docs/CLUSTER.md)")
    p.add_argument("--name", help="name of the written gait (default: the --out file's stem)")
    p.add_argument("--history", metavar="FILE.csv", help="default: OUT with .history.csv")
    p.add_argument("--plot", metavar="FILE.png", help="default: OUT with .history.png")
    p.add_argument("--sync", choices=SYNC_RULES,
                   help="the gait engine's lift-off rule (SPEC §5): pair (a diagonal group "
                   "leaves the ground together) or report (each leg on its own, the report's "
                   "rule); default: the starting gait's")
    p.add_argument("--symmetric", action="store_true",
                   help="keep the starting gait's symmetry and search half the legs: sprint, "
                   "FR and RR mirror FL and RL (no yaw builds up); rotation, RR and RL repeat "
                   "FL and FR (a turn in place)")
    p.add_argument("--physics-cycles", type=int, default=3,
                   help="--fitness physics: gait cycles per candidate (3)")
    p.add_argument("--log", metavar="FILE.rrd",
                   help="also record the best 5 scores per generation for the rerun viewer")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    return p


def _check(args: argparse.Namespace) -> None:
    if args.population is not None and args.population < 2:
        raise UserError(f"--population must be at least 2, got {args.population}")
    if args.population is not None and args.population > 100_000:
        raise UserError(f"--population must be at most 100000, got {args.population}")
    if args.generations < 1:
        raise UserError(f"--generations must be at least 1, got {args.generations}")
    if args.budget is not None and args.budget < 1:
        raise UserError(f"--budget must be at least 1, got {args.budget}")
    if not (args.sigma0 > 0 and math.isfinite(args.sigma0)):
        raise UserError(f"--sigma0 must be a positive number, got {args.sigma0}")
    if not (args.tau > 0 and math.isfinite(args.tau)):
        raise UserError(f"--tau must be a positive number, got {args.tau}")
    if args.physics_cycles < 1:
        raise UserError(f"--physics-cycles must be at least 1, got {args.physics_cycles}")
    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers must be at least 1, got {args.workers}")
    pop = args.population or 90
    if args.elite < 0 or (args.optimiser == "ga" and args.elite >= pop):
        raise UserError(f"--elite must be in [0, population), got {args.elite}")
    if not args.out.endswith((".yaml", ".yml")):
        raise UserError(f"--out must name a .yaml file, got {args.out!r}")


def run(args: argparse.Namespace) -> int:
    from firmware_tools.optimise import make_optimiser, optimise
    from firmware_tools.optimise.base import SearchSpace

    spec = EVENTS[args.event]
    args.optimiser = args.optimiser or spec.default_optimiser
    if args.sigma0 is None:
        args.sigma0 = DEFAULT_SIGMA0[args.optimiser]
    _check(args)
    robot = load_robot(args.robot)
    start_path = gait_file(args.start) if args.start else packaged_gait(spec.start_gait)
    start = load_gait(start_path, robot)
    args.sync = args.sync or start.sync
    try:
        space = SearchSpace.of(start.waypoints, robot.q_min_array, robot.q_max_array,
                               spec.symmetry if args.symmetric else None)
    except ValueError as exc:
        raise UserError(f"--symmetric: {start_path}: {exc}") from None
    try:
        opt = make_optimiser(args.optimiser, space, args.population, args.sigma0, args.seed,
                             args.tau, args.elite, args.covariance)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    if args.budget is not None and args.budget < opt.population:
        # A generation that would overrun the budget is not started: a smaller budget
        # evaluates nothing and would write the start gait back as "the best".
        raise UserError(f"--budget {args.budget} is smaller than one generation: the "
                        f"{args.optimiser} population is {opt.population} evaluations; give "
                        f"--budget {opt.population} or more (or a smaller --population)")
    out = Path(args.out)
    history_path = Path(args.history) if args.history else out.with_suffix(".history.csv")
    plot_path = Path(args.plot) if args.plot else out.with_suffix(".history.png")
    check_outputs({"--out": out, "--history": history_path, "--plot": plot_path,
                   "--log": args.log}, {"--from": start_path, "--robot": robot.source})

    physical = args.fitness in ("physics", "robust")
    if args.robots < 1 or not 0.0 <= args.quantile <= 1.0:
        raise UserError(f"--robots must be at least 1 and --quantile in [0, 1], got "
                        f"{args.robots} and {args.quantile}")
    if not 0.0 <= args.success_bar <= 1.5:
        raise UserError(f"--success-bar {args.success_bar}: expected a share of the model's "
                        "speed in [0, 1.5] (0.7 is the robustness report's bar; 0: off)")
    if args.cluster and not physical:
        raise UserError("--cluster runs physics checks: use it with --fitness physics or "
                        "robust (the model's fitnesses run compiled on this machine's cores)")
    from firmware_tools.cli import _signals
    from firmware_tools.optimise.driver import RobustOptions
    from firmware_tools.optimise.executors import Serial, make_executor

    generations = None if args.budget is not None else args.generations
    total = generations or max(1, args.budget // opt.population)
    # Pools still open: closed after the outputs are written, so that an interrupt keeps
    # its gait even when a second one comes while a pool finishes its running tasks.
    pools = contextlib.ExitStack()
    try:
        executor = pools.enter_context(
            make_executor(args.cluster, args.workers) if physical else Serial())
        where = (executor.describe() if physical
                 else f"{args.workers or 'all'} local cores")
        bar = None
        lines = not args.quiet and not sys.stderr.isatty()  # a log: one line per generation
        if not args.quiet and sys.stderr.isatty():
            from tqdm import tqdm

            bar = tqdm(total=total, unit="gen", desc=f"{args.optimiser} {args.event}",
                       file=sys.stderr, dynamic_ncols=True)

        rrd = None
        if args.log:
            from firmware_tools.recording.rerun import OptimiserRecorder

            rrd = OptimiserRecorder(args.log, f"optimise {args.event} {args.optimiser}")

        def progress(rec: object) -> None:
            if rrd is not None:
                rrd.generation(rec)
            rate = rec.evaluations / rec.elapsed if rec.elapsed > 0 else 0.0
            if bar is not None:
                bar.set_postfix_str(f"best {rec.best_so_far:+.4f}  {rate:,.1f} eval/s on {where}",
                                    refresh=False)
                bar.update(1)
            elif lines:
                _signals.say(f"generation {rec.generation}/{total}: {rec.evaluations} evaluations, "
                             f"best {rec.best_so_far:+.4f}  ({rate:,.1f} eval/s on {where})")

        try:
            result = optimise(opt, start.rp, robot, args.event, args.fitness,
                              generations=generations, budget=args.budget,
                              workers=args.workers, on_generation=progress, template=start,
                              physics_cycles=args.physics_cycles, sync=args.sync,
                              executor=executor if physical else None,
                              robust=RobustOptions(args.robots, args.quantile, args.seed,
                                                   args.static, args.success_bar),
                              evaluator=args.evaluator)
        finally:
            if bar is not None:
                bar.close()
            if rrd is not None:
                rrd.close()
        stopped = "the search" if result.interrupted else None
        if not result.interrupted:
            try:
                pools.close()  # the search's pool is not needed by what follows
            except KeyboardInterrupt:
                stopped = "the end of the search"
        if stopped and not result.history:
            _signals.say(f"firmware-tools optimise: interrupted ({_signals.first_signal()}) "
                         "before a generation completed: nothing written")
            return _signals.EXIT_INTERRUPTED
        return _finish(args, result, start, start_path, robot, opt, generations, where,
                       physical, out, history_path, plot_path, pools, stopped)
    finally:
        pools.close()


def _finish(args: argparse.Namespace, result: OptimiseResult, start: GaitTable,
            start_path: Path, robot: RobotDescription, opt: Optimiser,
            generations: int | None, where: str, physical: bool, out: Path,
            history_path: Path, plot_path: Path, pools: contextlib.ExitStack,
            stopped: str | None) -> int:
    """Check the best (unless interrupted), write the gait, its history and Figure 7."""
    from firmware_tools.cli import _signals
    from firmware_tools.optimise.executors import make_executor
    from firmware_tools.optimise.history import write_figure7, write_history
    from firmware_tools.sim.reference import simulate

    best_gait = start.with_waypoints(result.best_waypoints, sync=args.sync)
    provenance = {
        "tool": "firmware-tools optimise",
        "version": __version__,
        "command": shlex.join(["firmware-tools", *sys.argv[1:]]) if _is_cli() else None,
        "optimiser": args.optimiser,
        "options": {
            "event": args.event,
            "fitness": args.fitness,
            "symmetric": args.symmetric,
            "sync": args.sync,
            "physics_cycles": args.physics_cycles if physical else None,
            "robots": args.robots if args.fitness == "robust" else None,
            "quantile": args.quantile if args.fitness == "robust" else None,
            "static": args.static if args.fitness == "robust" else None,
            "success_bar": args.success_bar if args.fitness == "robust" else None,
            "population": opt.population,
            "generations": generations,
            "budget": args.budget,
            "sigma0": args.sigma0,
            "tau": args.tau if args.optimiser == "ga" else None,
            "elite": args.elite if args.optimiser == "ga" else None,
            "covariance": getattr(opt, "covariance", None),
        },
        "seed": args.seed,
        "start": {"name": start.name, "file": start_path.name},
        "robot_sha256": robot.sha256,
        "evaluations": result.evaluations,
        "created": dt.datetime.now(dt.UTC).replace(microsecond=0).isoformat(),
    }
    named = best_gait.with_waypoints(best_gait.waypoints, event=args.event,
                                     name=args.name or out.stem)
    evaluation = None
    log = not args.quiet and not sys.stderr.isatty()  # progress lines, as the search's
    try:
        ev = simulate(best_gait, robot, event=args.event,
                      fitness="grounded" if physical else args.fitness)
        evaluation = evaluation_record(ev)
        if physical and not stopped:
            from firmware_tools.physics.check import physics_check

            stopped = "the physics check of the best"
            if log:
                _signals.say("checking the best on the physics (20 cycles)")
            evaluation["physics"] = physics_check(named, robot, cycles=20).to_dict()
            stopped = None
        if args.fitness == "robust" and args.recheck and not stopped:
            # fresh robots it never met, 60 cycles
            from firmware_tools.physics.robustness import robustness

            stopped = "the re-check"
            ex = pools.enter_context(make_executor(args.cluster, args.workers))
            if log:
                _signals.say(f"re-check: the best on {args.recheck} fresh robots "
                             f"on {ex.describe()}")
            evaluation["robustness"] = robustness(
                named, robot, cycles=max(20, args.physics_cycles), random=args.recheck,
                seed=args.seed + 1_000_003, tiny=8, long_cycles=60, executor=ex,
                progress=_recheck_progress if log else None).to_dict()
            stopped = None
    except KeyboardInterrupt:  # keep the gait, with the evaluation done so far
        stopped = stopped or "the evaluation of the best"
    if stopped:
        last = result.history[-1]
        provenance["interrupted"] = True
        provenance["stopped"] = {"signal": _signals.first_signal(), "during": stopped,
                                 "generation": last.generation,
                                 "evaluations": result.evaluations}
    gait = best_gait.with_waypoints(
        result.best_waypoints,
        name=args.name or out.stem,
        event=args.event,
        robot=robot.reference(),
        provenance=provenance,
        evaluation=evaluation,
    )
    with _signals.holding():  # a signal now waits for the files
        gait.save(out)
        write_history(history_path, result.history)
        write_figure7(plot_path, result.history,
                      f"{gait.name}: {args.optimiser}, {args.fitness} fitness, seed {args.seed}")
    if stopped:
        _signals.say(f"firmware-tools optimise: interrupted ({_signals.first_signal()}) "
                     f"during {stopped}, generation {last.generation} "
                     f"({result.evaluations} evaluations): best so far "
                     f"{result.best_score:+.4f} written to {out} (provenance.interrupted), "
                     f"{history_path}, {plot_path}")
        return _signals.EXIT_INTERRUPTED
    if not args.quiet:
        rate = result.evaluations / result.elapsed if result.elapsed > 0 else 0.0
        print(f"{result.evaluations} evaluations in {result.elapsed:.2f} s ({rate:,.1f}/s on "
              f"{where})")
        print(f"wrote {out}, {history_path}, {plot_path}")
        print(format_evaluation(ev, gait.name))
    return 0


def _recheck_progress(done: int, total: int) -> None:
    from firmware_tools.cli._signals import say

    say(f"re-check: {done}/{total} runs")


def _is_cli() -> bool:
    return Path(sys.argv[0]).name in ("firmware-tools", "__main__.py")
