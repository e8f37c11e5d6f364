"""Run an optimiser against the batched evaluator with one budget semantics.

A generation is one ask / evaluate / tell. The budget counts evaluated gaits
(carried-over elites are not re-evaluated, so they cost nothing), and a
generation that would overrun it is not started: every optimiser gets at most
the same number of evaluations.

A KeyboardInterrupt (Ctrl-C, or the command line's SIGTERM / SIGHUP) during a run ends
it with the best found so far: :attr:`OptimiseResult.interrupted` is set, ``history``
holds the generations that completed.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from threadpoolctl import threadpool_limits

from firmware_tools.model.gait import LEGACY_SYNC, GaitTable, Phases
from firmware_tools.model.robot import RobotDescription
from firmware_tools.optimise.base import Optimiser
from firmware_tools.optimise.executors import Executor
from firmware_tools.sim.batch import default_workers, evaluate_population


@dataclass(frozen=True)
class GenerationRecord:
    """One line of the history: the report's Figure 7 plus what an engineer wants to watch."""

    generation: int
    evaluations: int
    sigma: float
    best5: tuple[float, ...]  # best 5 scores of this generation's population
    mean: float  # mean of its valid scores (nan if none)
    valid_fraction: float
    best_so_far: float
    elapsed: float  # seconds since the start (not written to files: not reproducible)


@dataclass
class OptimiseResult:
    best_waypoints: np.ndarray
    best_score: float
    evaluations: int
    history: list[GenerationRecord] = field(default_factory=list)
    elapsed: float = 0.0
    #: Stopped by a KeyboardInterrupt: the best of the generations that completed.
    interrupted: bool = False

    @property
    def generations(self) -> int:
        """Generations completed."""
        return len(self.history)


Scorer = Callable[[np.ndarray], np.ndarray]
PHYSICS_PENALTY_WEIGHT = 10.0  # the physics fitness counts the grounded penalty this often
FITNESSES = ("grounded", "report", "physics", "robust")


@dataclass(frozen=True)
class RobustOptions:
    """The robust fitness: a low ``quantile`` of the physics speed over ``robots`` plausible
    robots drawn with ``seed`` (the same robots for every candidate)."""

    robots: int = 8
    quantile: float = 0.2
    seed: int = 0
    #: A draw that breaks the static-walking rule (SPEC §6c) scores ``zero`` (the rule),
    #: ``graded``: its speed times (bound / figure)² (physics/robustness.py graded_speed),
    #: or ``ignore``: its speed (issue 13's robust fitness, before the rule).
    static: str = "zero"
    #: ``--success-bar``: a draw below this fraction of the model's speed keeps its speed
    #: times (ratio / bar)^4 (physics/robustness.py bar_credited); 0: the speed alone.
    bar: float = 0.0


def scorer(rp: tuple[bool, ...], robot: RobotDescription, event: str, fitness: str,
           workers: int | None = None, template: GaitTable | None = None,
           physics_cycles: int = 3, sync: str = LEGACY_SYNC,
           executor: Executor | None = None, robust: RobustOptions | None = None,
           evaluator: str = "fast", phases: Phases | None = None) -> Scorer:
    """Candidates (n, 4, K, 3) -> scores: the batched evaluator (``grounded``, ``report``)
    or the physics-checked grounded fitness (``physics``).

    ``physics`` is the model speed less the speed the physics does not confirm, less the
    grounded penalty ``PHYSICS_PENALTY_WEIGHT`` times over: ``speed - max(0, speed -
    measured speed / PHYSICS_RATIO) - 10 penalty``, ``-inf`` for a fall. It is never more
    than what the physics shows the robot really doing allows, so the optimum is a gait
    the robot can walk at (at least) ``PHYSICS_RATIO`` of its model speed; and a gait
    to ship must have no penalty at all, so a penalty costs more than its speed gains.

    ``robust`` is the ``robust.quantile`` of the physics speed over ``robust.robots``
    random plausible robots (physics/perturb.py; the same robots for every candidate:
    common random numbers), a fall, stall, livelock or fault counting as zero speed (and,
    with ``robust.bar``, a draw under that share of the model's speed graded down),
    less the grounded penalty ten times over; ``-inf`` when invalid in the model.

    ``evaluator``: the physics evaluator of both (physics/check.py ``EVALUATORS``: ``fast``,
    or ``runtime``, the reference; the same figures). ``phases``: the gait's phase
    structure (model/phases.py; None: the template's, or the report's two groups)."""
    if phases is None and template is not None:
        phases = template.phases
    motion = template.motion if template is not None else "joints"
    if fitness == "robust":
        return _robust_scorer(rp, robot, event, workers, template, physics_cycles, sync,
                              executor, robust or RobustOptions(), evaluator, phases, motion)
    if fitness != "physics":
        return lambda cands: evaluate_population(cands, rp, robot, event, fitness, workers,
                                                 sync, phases, motion).score
    if template is None:
        raise ValueError("the physics fitness needs a template gait")
    from firmware_tools.physics.check import PHYSICS_RATIO, physics_population, physics_score

    tmpl = template.with_waypoints(template.waypoints, event=event, sync=sync, phases=phases)
    n_workers = workers or default_workers()

    def score(cands: np.ndarray) -> np.ndarray:
        ev = evaluate_population(cands, rp, robot, event, "grounded", workers, sync, phases,
                                 motion)
        model = ev.score
        todo = np.flatnonzero(np.isfinite(model))  # invalid in the model: no physics needed
        out = np.full(len(cands), -np.inf)
        res = physics_population([tmpl.with_waypoints(cands[i]) for i in todo], robot,
                                 cycles=physics_cycles, workers=n_workers, executor=executor,
                                 evaluator=evaluator, feasibility=False)
        for i, r in zip(todo, res, strict=True):
            speed = float(ev.speed[i])
            unconfirmed = max(0.0, speed - physics_score(r) / PHYSICS_RATIO)
            out[i] = speed - unconfirmed - PHYSICS_PENALTY_WEIGHT * (speed - model[i])
        return out

    return score


def _robust_scorer(rp: tuple[bool, ...], robot: RobotDescription, event: str,
                   workers: int | None, template: GaitTable | None, physics_cycles: int,
                   sync: str, executor: Executor | None, opts: RobustOptions,
                   evaluator: str = "fast", phases: Phases | None = None,
                   motion: str = "joints") -> Scorer:
    if template is None:
        raise ValueError("the robust fitness needs a template gait")
    from firmware_tools.optimise.executors import make_executor
    from firmware_tools.physics.check import check_function
    from firmware_tools.physics.perturb import random_set
    from firmware_tools.physics.robustness import (
        bar_credited,
        dynamic_speed,
        graded_speed,
        real_speed,
    )

    tmpl = template.with_waypoints(template.waypoints, event=event, sync=sync, phases=phases)
    robots = random_set(robot, opts.robots, opts.seed)
    bounds = robot.static_bounds
    run = executor or make_executor(None, workers)
    check_one = check_function(evaluator, feasibility=False)  # only the speed is scored

    def score(cands: np.ndarray) -> np.ndarray:
        ev = evaluate_population(cands, rp, robot, event, "grounded", workers, sync, phases,
                                 motion)
        todo = np.flatnonzero(np.isfinite(ev.score))
        jobs = [(tmpl.with_waypoints(cands[i]), robot, physics_cycles, 200.0, p)
                for i in todo for p in robots]
        results = run.map(check_one, jobs)
        if opts.static == "graded":
            speeds = np.array([graded_speed(r, bounds.max_flight, bounds.max_outside_support)
                               for r in results])
        elif opts.static == "ignore":
            speeds = np.array([dynamic_speed(r) for r in results])
        else:
            speeds = np.array([real_speed(r) for r in results])
        if opts.bar > 0.0:
            speeds = np.array([bar_credited(v, r, opts.bar) for v, r in zip(speeds, results,
                                                                          strict=True)])
        speeds = speeds.reshape(len(todo), len(robots))
        out = np.full(len(cands), -np.inf)
        for row, i in enumerate(todo):
            penalty = float(ev.speed[i] - ev.score[i])
            out[i] = float(np.quantile(speeds[row], opts.quantile)) - \
                PHYSICS_PENALTY_WEIGHT * penalty
        return out

    return score


def optimise(
    optimiser: Optimiser,
    rp: tuple[bool, ...],
    robot: RobotDescription,
    event: str,
    fitness: str,
    generations: int | None = None,
    budget: int | None = None,
    workers: int | None = None,
    on_generation: Callable[[GenerationRecord], None] | None = None,
    template: GaitTable | None = None,
    physics_cycles: int = 3,
    sync: str = LEGACY_SYNC,
    executor: Executor | None = None,
    robust: RobustOptions | None = None,
    evaluator: str = "fast",
    phases: Phases | None = None,
) -> OptimiseResult:
    """Run until ``generations`` generations or ``budget`` evaluations (whichever first)."""
    if generations is None and budget is None:
        raise ValueError("give generations or budget")
    score = scorer(rp, robot, event, fitness, workers, template, physics_cycles, sync, executor,
                   robust, evaluator, phases)
    with threadpool_limits(1, user_api="blas"):
        return _run(optimiser, score, generations, budget, on_generation)


def _run(
    optimiser: Optimiser,
    score: Scorer,
    generations: int | None,
    budget: int | None,
    on_generation: Callable[[GenerationRecord], None] | None,
) -> OptimiseResult:
    t0 = time.perf_counter()
    space = optimiser.space
    # (evaluations, best score, its waypoints) in one name: an interrupt between two
    # assignments cannot pair one generation's count or score with another's gait.
    reached: tuple[int, float, np.ndarray] = (0, -math.inf, space.expand(space.start.copy()))
    history: list[GenerationRecord] = []
    interrupted = False
    try:
        while ((generations is None or optimiser.generation < generations)
               and not optimiser.stopped()):
            cands = optimiser.ask()
            evals, best, _ = reached
            if budget is not None and evals + len(cands) > budget:
                break
            gaits = space.expand(cands)
            scores = score(gaits)
            i = int(np.argmax(scores))
            if scores[i] > best:
                reached = (evals + len(cands), float(scores[i]), gaits[i].copy())
            else:
                reached = (evals + len(cands), *reached[1:])
            pop_scores = optimiser.tell(cands, scores)
            finite = pop_scores[np.isfinite(pop_scores)]
            rec = GenerationRecord(
                generation=optimiser.generation,
                evaluations=reached[0],
                sigma=optimiser.sigma,
                best5=tuple(float(v) for v in np.sort(pop_scores)[::-1][:5]),
                mean=float(finite.mean()) if finite.size else math.nan,
                valid_fraction=float(finite.size / pop_scores.size),
                best_so_far=reached[1],
                elapsed=time.perf_counter() - t0,
            )
            history.append(rec)
            if on_generation is not None:
                on_generation(rec)
    except KeyboardInterrupt:  # the best of the evaluations done is the result
        interrupted = True
    evals, best, best_w = reached
    return OptimiseResult(best_w, best, evals, history, time.perf_counter() - t0, interrupted)
