"""Physics figures: the two physics evaluators side by side, and bare MuJoCo steps.

A physics check here is 3 gait cycles at 200 Hz (the setting ``optimise --fitness
physics`` uses) of 16 gaits near the sprint trot. Both evaluators run the same checks
in the same run: ``runtime`` (the reference: the Python runtime on a PhysicsBus) and
``fast`` (physics/fast.py: the runtime's rules compiled, the same Plant), the fast one
with its control periods in one compiled call each (physics/native.py: MuJoCo's C
``mj_step`` called from numba) and, as before, through the Plant's Python per step
(``Python steps``: ``FIRMWARE_TOOLS_NATIVE_PHYSICS=0``), on one core (one process) and
on all cores (2 processes); then the ratios fast / runtime, and each against a loop of
bare ``mj_step`` calls for the same simulated time (the floor: the very MuJoCo states of
the fast runs' control periods, replayed with ``mj_step(m, d, nstep)``, a C loop).
Run it on a quiet machine (``nice``, one core: ``taskset -c 0``; nothing else on the
cores while measuring; the one-core figures are the best of 3 rounds of every variant in
turn). ``python benchmarks/bench_physics.py [side] [solver] [model]
[robust]`` runs those parts (all four without an argument).
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np
from _common import GAITS, REPO_ROOT, commit, machine, population  # noqa: F401

from firmware_tools.physics.check import physics_population, start_state
from firmware_tools.physics.model import PhysicsModel


def direct_calls(on: bool) -> str:
    """Switch the fast evaluator's compiled periods on or off (physics/native.py)."""
    from firmware_tools.physics import native

    os.environ[native.ENV] = "1" if on else "0"
    native.reset()
    return native.status()


def bare_steps(robot, gait, steps: int) -> float:
    """Seconds (CPU of this process) for ``steps`` bare mj_step calls on one model, from
    the gait's start pose, the robot standing (a lower bound: the solver works less on a
    still robot than on a walking one)."""
    import mujoco

    pm = PhysicsModel(robot)
    d, _ = start_state(pm, gait)
    t0 = time.process_time()
    mujoco.mj_step(pm.model, d, steps)
    return time.process_time() - t0


def replayed_steps(gaits, robot, cycles: int = 3) -> tuple[float, int]:
    """(CPU seconds, steps) of bare ``mj_step`` over the very control periods of the fast
    runs of ``gaits``: each compiled tick's MuJoCo state (qpos, qvel, warm start before
    it; the commands and gains it put in force, the force range) recorded, then restored
    and stepped by ``mj_step(m, d, nstep)`` (a C loop; the force range held over the
    period where the Plant sets it every step, so the physics is the same to within
    that: the solver's work on the same states)."""
    import mujoco

    from firmware_tools.physics import fast, native

    periods = []
    original = native._tick
    slot = fast._slot(robot, fast.NOMINAL)  # the checks' model and MjData (this thread's)
    warm = slot.data.qacc_warmstart

    def recording(C, F, T, W, nbuf, cmd, reply, mode, qpos, qvel, fr, tau_a, site_xpos, ctrl,
                  bias, *rest):
        before = qpos.copy(), qvel.copy(), warm.copy()
        done, why = original(C, F, T, W, nbuf, cmd, reply, mode, qpos, qvel, fr, tau_a,
                             site_xpos, ctrl, bias, *rest)
        if why == native.DONE:
            periods.append((*before, ctrl.copy(), bias.copy(), fr.copy(), done))
        return done, why

    native._tick = recording
    try:
        for g in gaits:
            fast.fast_check(g, robot, cycles=cycles, feasibility=False)
    finally:
        native._tick = original
    spent, steps = 0.0, 0
    m = slot.pm.model
    d = mujoco.MjData(m)
    for qpos, qvel, qwarm, ctrl, bias, fr, n in periods:
        d.qpos[:], d.qvel[:], d.qacc_warmstart[:], d.ctrl[:] = qpos, qvel, qwarm, ctrl
        m.actuator_biasprm[:], m.actuator_forcerange[:] = bias, fr
        t0 = time.process_time()
        mujoco.mj_step(m, d, n)
        spent += time.process_time() - t0
        steps += n
    return spent, steps


def _time_inside(owner: object, name: str, run) -> tuple[float, float]:
    """Wall seconds of ``run()`` and of the calls to ``owner.name`` inside it (the
    attribute timed in place for the run, then put back)."""
    original = getattr(owner, name)
    spent = [0.0]

    def timed(*args):
        t = time.perf_counter()
        out = original(*args)
        spent[0] += time.perf_counter() - t
        return out

    setattr(owner, name, timed)
    try:
        t0 = time.perf_counter()
        run()
        total = time.perf_counter() - t0
    finally:
        setattr(owner, name, original)
    return total, spent[0]


def time_in_mj_step(run) -> tuple[float, float]:
    """Wall seconds of ``run()`` and of the mj_step calls inside it (the very steps of
    the very runs: the physics alone, for the same simulated time), for the runs that
    step MuJoCo through its Python bindings."""
    import mujoco

    return _time_inside(mujoco, "mj_step", run)


def time_in_kernel(run) -> tuple[float, float]:
    """Wall seconds of ``run()`` and of the compiled ticks inside it (numba's call, the
    reply, command and law, the torque-speed line, the sampling and MuJoCo's steps)."""
    from firmware_tools.physics import native

    return _time_inside(native, "_tick", run)


def simulated_steps(gaits, robot, cycles: int = 3) -> int:
    """MuJoCo steps the checks of ``gaits`` take (the fast runs' simulated time)."""
    from firmware_tools.physics.fast import fast_run
    from firmware_tools.physics.model import TIMESTEP

    total = sum(fast_run(g, robot, cycles=cycles, events=False)[1].total_time for g in gaits)
    return round(total / TIMESTEP)


#: name: (evaluator, feasibility figures, compiled periods)
VARIANTS = {"runtime": ("runtime", True, True),
            "fast, Python steps": ("fast", True, False),
            "lean, Python steps": ("fast", False, False),
            "fast": ("fast", True, True),
            "fast, lean": ("fast", False, True)}  # lean: no feasibility figures (the fitnesses)


ROUNDS = 3


def main() -> None:
    robot, gait, pop = population("sprint", 16, scale=0.005)
    gaits = [gait.with_waypoints(w) for w in pop]
    print(f"machine: {machine()}; commit {commit()}; {time.strftime('%Y-%m-%d')}; "
          f"load average {os.getloadavg()[0]:.2f}; affinity "
          f"{sorted(os.sched_getaffinity(0)) if hasattr(os, 'sched_getaffinity') else '?'}")
    print(f"fast evaluator: {direct_calls(True)}")
    rates: dict[tuple[str, int], float] = {}
    cpu: dict[str, float] = {}
    results = {}
    for evaluator, figures, direct in VARIANTS.values():
        direct_calls(direct)
        physics_population(gaits[:2], robot, evaluator=evaluator, feasibility=figures)
    print(f"{'evaluator':19s} {'checks/s, 1 core':>17s} {'CPU s/check':>12s} "
          f"{'checks/s, 2 processes':>22s} {'2-process scaling':>18s}")
    # One core: ROUNDS rounds of every variant in turn, the best round of each (a shared
    # machine's other work only ever adds time).
    for _ in range(ROUNDS):
        for evaluator, (name, figures, direct) in VARIANTS.items():
            direct_calls(direct)
            w0, c0 = time.perf_counter(), time.process_time()
            res = physics_population(gaits, robot, workers=1, evaluator=name,
                                     feasibility=figures)
            rate = len(gaits) / (time.perf_counter() - w0)
            rates[evaluator, 1] = max(rates.get((evaluator, 1), 0.0), rate)
            c = (time.process_time() - c0) / len(gaits)
            cpu[evaluator] = min(cpu.get(evaluator, c), c)
            results[evaluator] = [r.to_dict() for r in res]
    for evaluator, (name, figures, direct) in VARIANTS.items():
        direct_calls(direct)
        res = results[evaluator]
        w0 = time.perf_counter()
        res2 = physics_population(gaits, robot, workers=2, evaluator=name,
                                  feasibility=figures)
        rates[evaluator, 2] = len(gaits) / (time.perf_counter() - w0)
        assert [r.to_dict() for r in res2] == res
        print(f"{evaluator:19s} {rates[evaluator, 1]:17.2f} {cpu[evaluator]:12.4f} "
              f"{rates[evaluator, 2]:22.2f} {rates[evaluator, 2] / rates[evaluator, 1]:17.2f}x")
    assert results["fast"] == results["runtime"] == results["fast, Python steps"]
    assert results["fast, lean"] == results["lean, Python steps"]
    fell = sum(r["fell"] for r in results["fast"])
    print(f"({len(gaits)} gaits x 3 cycles; {fell} fell; median ratio to the model "
          f"{np.median([r['ratio'] for r in results['fast']]):.0%}; all the evaluators gave "
          "the same results)")
    for name in ("fast, Python steps", "lean, Python steps", "fast", "fast, lean"):
        print(f"{name} / runtime: {rates[name, 1] / rates['runtime', 1]:.2f}x on one core "
              f"(CPU {cpu['runtime'] / cpu[name]:.2f}x), "
              f"{rates[name, 2] / rates['runtime', 2]:.2f}x on 2 processes")
    print(f"compiled periods / Python steps: CPU {cpu['fast, Python steps'] / cpu['fast']:.2f}x "
          f"(with the figures), {cpu['lean, Python steps'] / cpu['fast, lean']:.2f}x lean")
    print("time inside MuJoCo during the same runs (one process, wall):")
    for evaluator, (name, figures, direct) in VARIANTS.items():
        direct_calls(direct)
        if direct and name == "fast":
            total, inside = time_in_kernel(lambda f=figures: physics_population(
                gaits, robot, workers=1, evaluator="fast", feasibility=f))
            what = "compiled ticks"
        else:
            total, inside = time_in_mj_step(lambda n=name, f=figures: physics_population(
                gaits, robot, workers=1, evaluator=n, feasibility=f))
            what = "mj_step"
        print(f"  {evaluator:19s} {total / len(gaits):.4f} s/check, {what} "
              f"{inside / len(gaits):.4f} s/check ({inside / total:.0%}): "
              f"{total / inside:.2f}x the time inside")
    direct_calls(True)
    spent, steps = min(replayed_steps(gaits, robot) for _ in range(ROUNDS))
    bare = spent / len(gaits)
    standing = bare_steps(robot, gait, steps) / len(gaits)
    print(f"bare mj_step (a C loop per control period) over the very MuJoCo states of the "
          f"fast runs: {bare:.4f} CPU s/check ({steps / len(gaits):.0f} steps, "
          f"{steps / len(gaits) / bare:,.0f} steps/s; the robot standing: {standing:.4f})")
    print("CPU per check against those bare steps: " + ", ".join(
        f"{name} {cpu[name] / bare:.2f}x" for name in VARIANTS))


#: Solver options timed (never the defaults: a separate measurement). Each is a change
#: to the compiled model: its ``opt`` fields, or which geoms collide.
SOLVER_OPTIONS = {
    "default (Newton, it 100, ls 50, tol 1e-8)": {},
    "iterations 20": {"iterations": 20},
    "iterations 10": {"iterations": 10},
    "iterations 5": {"iterations": 5},
    "ls_iterations 20": {"ls_iterations": 20},
    "ls_iterations 10": {"ls_iterations": 10},
    "tolerance 1e-6": {"tolerance": 1e-6},
    "tolerance 1e-4": {"tolerance": 1e-4},
    "solver CG": {"solver": "CG"},
    "solver PGS": {"solver": "PGS"},
    "cone pyramidal (default elliptic)": {"cone": "PYRAMIDAL"},
    "jacobian sparse (default auto: dense)": {"jacobian": "SPARSE"},
    "only foot-floor contacts": {"feet_only": True},
    "feet only, it 20, tol 1e-6": {"feet_only": True, "iterations": 20,
                                   "tolerance": 1e-6},
}


def _apply_options(pm, options: dict):
    """Change the compiled model in place; returns the undo."""
    m = pm.model
    saved = {k: getattr(m.opt, k) for k in ("iterations", "ls_iterations", "tolerance",
                                            "solver", "cone", "jacobian")}
    geoms = m.geom_contype.copy(), m.geom_conaffinity.copy()
    for key, value in options.items():
        if key == "feet_only":
            m.geom_contype[:] = 0
            m.geom_conaffinity[:] = 0
            m.geom_contype[pm.foot_geoms] = 1
            m.geom_conaffinity[pm.floor] = 1
        elif key in ("solver", "cone", "jacobian"):
            setattr(m.opt, key, _enum_name(key, value))
        else:
            setattr(m.opt, key, value)

    def undo():
        for k, v in saved.items():
            setattr(m.opt, k, v)
        m.geom_contype[:], m.geom_conaffinity[:] = geoms
    return undo


def _enum_name(key: str, value: str):
    import mujoco

    prefix = {"solver": "mjSOL_", "cone": "mjCONE_", "jacobian": "mjJAC_"}[key]
    enum = {"solver": mujoco.mjtSolver, "cone": mujoco.mjtCone,
            "jacobian": mujoco.mjtJacobian}[key]
    return getattr(enum, prefix + value)


def solver_options(cycles: int = 3) -> None:
    """What MuJoCo's solver options cost and change, on the fast evaluator (lean): 16 gaits
    x 4 robots (nominal and 3 random draws), each option against the defaults: CPU per
    simulated second (over the runs MuJoCo did not warn about: a diverging run is reset
    and ends early), the runs that diverged (MuJoCo's bad qacc), the verdicts (fell, how
    the run ended) that moved, and the distances' change."""
    import tempfile

    from firmware_tools.physics import fast
    from firmware_tools.physics.perturb import NOMINAL, random_set

    robot, gait, pop = population("sprint", 16, scale=0.005)
    gaits = [gait.with_waypoints(w) for w in pop]
    perts = [NOMINAL, *random_set(robot, 3, seed=7)]
    direct_calls(True)
    print(f"\nsolver options, fast evaluator (lean), {len(gaits)} gaits x {len(perts)} robots "
          f"x {cycles} cycles; load average {os.getloadavg()[0]:.2f}")
    print(f"{'option':42s} {'CPU s/sim s':>11s} {'cost':>6s} {'diverged':>8s} "
          f"{'verdicts moved':>14s} {'max |d dist| mm':>15s} {'median':>7s} "
          f"{'max |d ratio|':>13s}")
    cwd = os.getcwd()
    os.chdir(tempfile.mkdtemp())  # MuJoCo's warnings go to MUJOCO_LOG.TXT in the cwd
    try:
        outcome, cost = {}, {}
        for _ in range(ROUNDS):  # interleaved rounds, each option's best
            for label, options in SOLVER_OPTIONS.items():
                out = []
                spent = simulated = 0.0
                diverged = 0
                for pert in perts:
                    slot = fast._slot(robot, pert)
                    undo = _apply_options(slot.pm, options)
                    try:
                        for g in gaits:
                            t0 = time.process_time()
                            r, s = fast.fast_run(g, robot, cycles=cycles, perturbation=pert,
                                                 events=False, feasibility=False)
                            dt = time.process_time() - t0
                            if slot.data.warning.number.sum():
                                diverged += 1
                            else:
                                spent += dt
                                simulated += s.total_time
                            out.append((r.fell, s.stop.split(":")[0] if s.exit_code else
                                        "ok", r.distance, r.ratio))
                    finally:
                        undo()
                per = spent / simulated if simulated else float("nan")
                cost[label] = min(cost.get(label, per), per)
                outcome[label] = out, diverged
        base = outcome[next(iter(SOLVER_OPTIONS))][0]
        base_cost = cost[next(iter(SOLVER_OPTIONS))]
        for label in SOLVER_OPTIONS:
            out, diverged = outcome[label]
            moved = sum(a[:2] != b[:2] for a, b in zip(out, base, strict=True))
            dd = np.array([abs(a[2] - b[2]) for a, b in zip(out, base, strict=True)]) * 1000
            dr = max((abs(a[3] - b[3]) for a, b in zip(out, base, strict=True)
                      if np.isfinite(a[3]) and np.isfinite(b[3])), default=0.0)
            print(f"{label:42s} {cost[label]:11.4f} {cost[label] / base_cost:5.2f}x "
                  f"{diverged:8d} {moved:>8d} / {len(out)} {dd.max():15.2f} "
                  f"{np.median(dd):7.3f} {dr:13.3f}", flush=True)
    finally:
        os.chdir(cwd)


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
        rows.append((f"{event} (shipped)", load_gait(GAITS / f"{event}-dynamic.yaml",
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
    sprint = load_gait(GAITS / "sprint-dynamic.yaml", robot)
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
    parts = sys.argv[1:] or ["side", "solver", "model", "robust"]
    for part in parts:
        {"side": main, "solver": solver_options, "model": model_vs_physics,
         "robust": robust_figures}[part]()
