"""Physics figures: the two physics evaluators side by side, and bare MuJoCo steps.

A physics check here is 3 gait cycles at 200 Hz (the setting ``optimise --fitness
physics`` uses) of 16 gaits near the sprint trot. Both evaluators run the same checks
in the same run: ``runtime`` (the reference: the Python runtime on a PhysicsBus) and
``fast`` (physics/fast.py: the runtime's rules compiled, the same Plant), on one core
(one process) and on all cores (2 processes); then the ratio fast / runtime, and the
fast one against a loop of bare ``mj_step`` calls for the same simulated time (the
floor: the physics alone, without the Plant's per-step servo law or anything else).
Run it on a quiet machine (``nice``; nothing else on the cores while measuring).
"""

from __future__ import annotations

import os
import time

import numpy as np
from _common import GAITS, REPO_ROOT, commit, machine, population  # noqa: F401

from firmware_tools.physics.check import physics_population, start_state
from firmware_tools.physics.model import PhysicsModel


def bare_steps(robot, gait, steps: int) -> float:
    """Seconds (CPU of this process) for ``steps`` bare mj_step calls on one model, from
    the gait's start pose, the robot standing (a lower bound: the solver works less on a
    still robot than on a walking one)."""
    import mujoco

    pm = PhysicsModel(robot)
    d, _ = start_state(pm, gait)
    t0 = time.process_time()
    for _ in range(steps):
        mujoco.mj_step(pm.model, d)
    return time.process_time() - t0


def time_in_mj_step(run) -> tuple[float, float]:
    """Wall seconds of ``run()`` and of the mj_step calls inside it (the very steps of
    the very runs: the physics alone, for the same simulated time)."""
    import mujoco

    original = mujoco.mj_step
    spent = [0.0]

    def timed(m, d, *args):
        t = time.perf_counter()
        original(m, d, *args)
        spent[0] += time.perf_counter() - t

    mujoco.mj_step = timed
    try:
        t0 = time.perf_counter()
        run()
        total = time.perf_counter() - t0
    finally:
        mujoco.mj_step = original
    return total, spent[0]


def simulated_steps(gaits, robot, cycles: int = 3) -> int:
    """MuJoCo steps the checks of ``gaits`` take (the fast runs' simulated time)."""
    from firmware_tools.physics.fast import fast_run
    from firmware_tools.physics.model import TIMESTEP

    total = sum(fast_run(g, robot, cycles=cycles, events=False)[1].total_time for g in gaits)
    return round(total / TIMESTEP)


def main() -> None:
    robot, gait, pop = population("sprint", 16, scale=0.005)
    gaits = [gait.with_waypoints(w) for w in pop]
    print(f"machine: {machine()}; commit {commit()}; {time.strftime('%Y-%m-%d')}; "
          f"load average {os.getloadavg()[0]:.2f}")
    rates: dict[tuple[str, int], float] = {}
    cpu: dict[str, float] = {}
    variants = {"runtime": ("runtime", True), "fast": ("fast", True),
                "fast, lean": ("fast", False)}  # lean: no feasibility figures (the fitnesses)
    for evaluator, figures in variants.values():
        physics_population(gaits[:2], robot, evaluator=evaluator, feasibility=figures)
    print(f"{'evaluator':11s} {'checks/s, 1 core':>17s} {'CPU s/check':>12s} "
          f"{'checks/s, 2 processes':>22s} {'2-process scaling':>18s}")
    for evaluator, (name, figures) in variants.items():
        w0, c0 = time.perf_counter(), time.process_time()
        res = physics_population(gaits, robot, workers=1, evaluator=name, feasibility=figures)
        rates[evaluator, 1] = len(gaits) / (time.perf_counter() - w0)
        cpu[evaluator] = (time.process_time() - c0) / len(gaits)
        w0 = time.perf_counter()
        res2 = physics_population(gaits, robot, workers=2, evaluator=name,
                                  feasibility=figures)
        rates[evaluator, 2] = len(gaits) / (time.perf_counter() - w0)
        assert [r.to_dict() for r in res2] == [r.to_dict() for r in res]
        print(f"{evaluator:11s} {rates[evaluator, 1]:17.2f} {cpu[evaluator]:12.4f} "
              f"{rates[evaluator, 2]:22.2f} {rates[evaluator, 2] / rates[evaluator, 1]:17.2f}x")
    fell = sum(r.fell for r in res)
    print(f"({len(gaits)} gaits x 3 cycles; {fell} fell; median ratio to the model "
          f"{np.median([r.ratio for r in res]):.0%}; both evaluators gave the same results)")
    print(f"fast / runtime: {rates['fast', 1] / rates['runtime', 1]:.2f}x on one core "
          f"(CPU {cpu['runtime'] / cpu['fast']:.2f}x), "
          f"{rates['fast', 2] / rates['runtime', 2]:.2f}x on 2 processes; lean "
          f"{rates['fast, lean', 1] / rates['runtime', 1]:.2f}x on one core (CPU "
          f"{cpu['runtime'] / cpu['fast, lean']:.2f}x)")
    print("time inside mj_step during the same runs (one process, wall):")
    for evaluator, (name, figures) in variants.items():
        total, inside = time_in_mj_step(lambda n=name, f=figures: physics_population(
            gaits, robot, workers=1, evaluator=n, feasibility=f))
        print(f"  {evaluator:11s} {total / len(gaits):.4f} s/check, mj_step "
              f"{inside / len(gaits):.4f} s/check ({inside / total:.0%}): "
              f"{total / inside:.2f}x the bare steps of its runs")
    steps = simulated_steps(gaits, robot)
    bare = bare_steps(robot, gait, steps) / len(gaits)
    print(f"bare mj_step, the robot standing, same simulated time: {bare:.4f} CPU s/check "
          f"({steps / len(gaits):.0f} steps, {steps / len(gaits) / bare:,.0f} steps/s): the fast "
          f"evaluator costs {cpu['fast'] / bare:.2f}x the bare steps "
          f"({cpu['fast, lean'] / bare:.2f}x lean), the runtime {cpu['runtime'] / bare:.2f}x")


def model_vs_physics() -> None:
    """Model speed vs physics speed (20 cycles) for the trots, the shipped gaits, and the
    best gaits found with the model's fitnesses alone (report, grounded; CMA-ES, 50,000
    evaluations, seed 0)."""
    from firmware_tools.cli.optimise import DEFAULT_SIGMA0
    from firmware_tools.model.gait import load_gait
    from firmware_tools.model.robot import load_robot
    from firmware_tools.optimise import make_optimiser, optimise
    from firmware_tools.optimise.base import SearchSpace
    from firmware_tools.physics.check import physics_check

    robot = load_robot()
    rows = []
    for event in ("sprint", "rotation"):
        start = load_gait(GAITS / f"trot-{event}.yaml", robot)
        rows.append((f"trot-{event}", start))
        rows.append((f"{event} (shipped)", load_gait(GAITS / f"{event}.yaml",
                                                     robot)))
        for fitness in ("report", "grounded"):
            space = SearchSpace(start.waypoints, robot.q_min_array, robot.q_max_array)
            opt = make_optimiser("cmaes", space, None, DEFAULT_SIGMA0["cmaes"], 0, 1, 0)
            res = optimise(opt, start.rp, robot, event, fitness, budget=50_000)
            rows.append((f"{event}, {fitness} fitness alone",
                         start.with_waypoints(res.best_waypoints)))
    print("\nmodel vs physics, 20 cycles at 200 Hz (speed: m/s sprint, rad/s rotation)")
    print(f"{'gait':30s} {'model':>8s} {'physics':>8s} {'ratio':>6s} {'fell':>5s} "
          f"{'cycle model/phys':>17s} {'roll':>6s} {'pitch':>6s} {'slip':>7s} {'yaw':>7s}")
    for name, gait in rows:
        r = physics_check(gait, robot, cycles=20)
        print(f"{name:30s} {r.model_speed:8.3f} {r.speed:8.3f} {r.ratio:6.0%} "
              f"{'yes' if r.fell else 'no':>5s} {r.model_cycle_time:8.3f}/{r.cycle_time:.3f} s "
              f"{np.degrees(r.max_roll):5.1f}° {np.degrees(r.max_pitch):5.1f}° "
              f"{r.max_slip * 1000:5.0f}mm {np.degrees(r.yaw):6.0f}°")


def robust_figures() -> None:
    """Beside the single check: one robustness report of the shipped sprint (17 fixed + 32
    random + 8 tiny runs of 20 cycles, one 60-cycle run) and a small robust optimisation
    (CMA-ES, 24 candidates, 8 robots x 6 cycles each), on 2 local processes."""
    from firmware_tools.model.gait import load_gait
    from firmware_tools.model.robot import load_robot
    from firmware_tools.optimise import make_optimiser, optimise
    from firmware_tools.optimise.base import SearchSpace
    from firmware_tools.optimise.driver import RobustOptions
    from firmware_tools.optimise.executors import LocalProcesses
    from firmware_tools.physics.check import physics_check
    from firmware_tools.physics.robustness import robustness

    robot = load_robot()
    sprint = load_gait(GAITS / "sprint.yaml", robot)
    t0 = time.perf_counter()
    physics_check(sprint, robot, cycles=20)
    single = time.perf_counter() - t0
    with LocalProcesses(2) as ex:
        t0 = time.perf_counter()
        rep = robustness(sprint, robot, executor=ex)
        report = time.perf_counter() - t0
        trot = load_gait(GAITS / "trot-sprint.yaml", robot)
        space = SearchSpace.of(trot.waypoints, robot.q_min_array, robot.q_max_array, "mirror")
        opt = make_optimiser("cmaes", space, 12, 0.003, 0, 60, 5)
        t0 = time.perf_counter()
        res = optimise(opt, trot.rp, robot, "sprint", "robust", budget=24, template=trot,
                       physics_cycles=6, executor=ex, robust=RobustOptions(8, 0.2, 0))
        opt_time = time.perf_counter() - t0
    print(f"\none 20-cycle physics check (1 core): {single:.2f} s")
    print(f"robustness report of the shipped sprint ({sum(len(v) for v in rep.runs.values())} "
          f"runs, 2 processes): {report:.1f} s = {report / single:.0f}x the single check")
    print(f"robust optimisation, 24 candidates x 8 robots x 6 cycles (2 processes): "
          f"{opt_time:.1f} s ({res.evaluations / opt_time:.2f} candidates/s)")
    print(rep.format())


if __name__ == "__main__":
    main()
    model_vs_physics()
    robust_figures()
