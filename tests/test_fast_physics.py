"""The fast physics evaluator (physics/fast.py) against the runtime-driven check.

Both step the same Plant with the same commands, so the physics is the same run: engine
events at the same ticks, the same stop, and the same figures. Distance, yaw and the
other figures are compared to 1e-9 (they come out equal here; the only arithmetic that is
not elementwise IEEE on both sides is the body's roll / pitch / yaw, libm's atan2 / asin
called from numba and from CPython, so a different libm build could differ in the last
bit).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("mujoco")

from firmware_tools.physics import check  # noqa: E402
from firmware_tools.physics.check import physics_run  # noqa: E402
from firmware_tools.physics.fast import fast_check, fast_model, fast_population, fast_run  # noqa: E402
from firmware_tools.physics.perturb import NOMINAL, Perturbation, fixed_set, random_set  # noqa: E402
from firmware_tools.sim.reference import nominal_stance_steps, simulate, steady_cycle_time  # noqa: E402

FIGURES = ("time", "cycle_time", "model_cycle_time", "distance", "drift", "yaw", "speed",
           "model_speed", "ratio", "max_roll", "max_pitch", "max_slip",
           # static walking (physics/support.py), sampled on the same ticks by both
           "loaded_0", "loaded_1", "loaded_2", "loaded_3", "loaded_4", "flight",
           "outside_support", "longest_flight")
TOL = 1e-9


@pytest.fixture(scope="module")
def gaits(robot):
    """50 gaits: the trots, the shipped gaits, three that fall (legs folded up), and
    seeded random mutations of the four (small ones walk, large ones fault)."""
    from firmware_tools.io.paths import packaged_gait
    from firmware_tools.model.gait import load_gait

    # The shipped gaits without the robot's hash check: parity holds for any gait table,
    # including one optimised for an earlier version of the robot.
    base = [load_gait(packaged_gait(n), robot) for n in ("trot-sprint", "trot-rotation")]
    base += [load_gait(packaged_gait(n)) for n in ("sprint-dynamic", "rotation-dynamic")]
    out = list(base)
    for i, legs in enumerate(([1, 3], [0, 2], [0, 1])):
        g = base[i]
        w = g.waypoints.copy()
        w[legs] = (0.0, -1.2, 0.2)
        out.append(g.with_waypoints(w, name=f"{g.name}-folded{i}"))
    rng = np.random.default_rng(2026)
    lo, hi = robot.q_min_array, robot.q_max_array
    sigmas = (0.02, 0.05, 0.1, 0.2)
    for i in range(50 - len(out)):
        g = base[i % 4]
        w = np.clip(g.waypoints + rng.normal(0.0, sigmas[i % 4], g.waypoints.shape), lo, hi)
        out.append(g.with_waypoints(w, name=f"{g.name}-mut{i}"))
    return out


@pytest.fixture(scope="module")
def draws(robot):
    """Robot draws: the nominal one, three random ones and four single perturbations."""
    fixed = {p.label: p for p in fixed_set()}
    return [NOMINAL, *random_set(robot, 3, seed=7), fixed["friction x0.5"],
            fixed["1 tick of command latency"], fixed["calibration +1 deg on every joint"],
            fixed["timestep 0.5 ms"]]


def _same_run(gait, robot, cycles, pert):
    ref, ref_summary = physics_run(gait, robot, cycles=cycles, perturbation=pert)
    got, got_summary = fast_run(gait, robot, cycles=cycles, perturbation=pert)
    where = f"{gait.name} on {pert.label}"
    assert got_summary.events == ref_summary.events, where
    assert got_summary.ticks == ref_summary.ticks, where
    assert got_summary.cycles == ref_summary.cycles, where
    assert got_summary.stop == ref_summary.stop, where
    assert got_summary.exit_code == ref_summary.exit_code, where
    assert got.fell == ref.fell and got.reason == ref.reason, where
    assert got.cycles == ref.cycles, where
    assert got.static_ok == ref.static_ok and got.static_reason == ref.static_reason, where
    for name in FIGURES:
        a, b = getattr(ref, name), getattr(got, name)
        assert (math.isnan(a) and math.isnan(b)) or abs(a - b) <= TOL, (where, name, a, b)
    return ref, ref_summary


def test_fast_evaluator_matches_the_runtime_on_50_gaits_and_several_robots(robot, gaits,
                                                                           draws):
    outcomes = {"completed": 0, "fell": 0, "tracking": 0, "livelock": 0, "other fault": 0}
    static = {"ok": 0, "failed": 0}
    for i, gait in enumerate(gaits):
        ref, summary = _same_run(gait, robot, 2, draws[i % len(draws)])
        if math.isfinite(ref.flight):
            static["ok" if ref.static_ok else "failed"] += 1
        if ref.fell:
            outcomes["fell"] += 1
        elif summary.exit_code == 0:
            outcomes["completed"] += 1
        elif "livelock" in summary.stop:
            outcomes["livelock"] += 1
        elif "tracking error" in summary.stop:
            outcomes["tracking"] += 1
        else:
            outcomes["other fault"] += 1
    # The set exercises what the supervisor does on the physics, not only clean runs.
    assert outcomes["completed"] >= 8, outcomes
    assert outcomes["fell"] >= 3, outcomes
    assert outcomes["tracking"] >= 3 and outcomes["livelock"] >= 1, outcomes
    assert static["failed"] >= 8, static  # (a verdict that passes: the standing test below)


def test_fast_evaluator_matches_the_runtime_on_longer_runs(robot, gaits, draws):
    done = []
    for gait, pert in ((gaits[0], NOMINAL), (gaits[2], draws[1]), (gaits[3], draws[5])):
        ref, summary = _same_run(gait, robot, 6, pert)
        done.append(summary.exit_code == 0 and ref.cycles == 6 and not ref.fell)
    assert done[0]  # the nominal trot walks its six cycles


def test_a_standing_robots_static_figures_are_the_runtimes(robot, gaits):
    """The static-walking figures and a verdict that passes (four feet down throughout)."""
    from firmware_tools.model.engine import GaitEngine

    g = gaits[0]
    start = g.waypoints[np.arange(4), GaitEngine(g.rp, g.sync).start_indices()]
    stand = g.with_waypoints(np.repeat(start[:, None, :], g.waypoints.shape[1], axis=1),
                             name="standing")
    from tests.test_static_walking import without_feedforward

    ref, _ = _same_run(stand, without_feedforward(), 3, NOMINAL)  # four feet carry it
    assert ref.static_ok and ref.loaded_4 == 1.0


def test_the_model_pass_is_the_reference_simulator(robot, gaits):
    for gait in gaits:
        model, stance = fast_model(gait, robot)
        ev = simulate(gait, robot)
        assert model.valid == ev.valid and model.first_cycle_time == ev.cycle_time, gait.name
        if ev.valid:
            assert model.first_cycle_speed == pytest.approx(ev.speed, abs=1e-12, rel=0)
            # the steady figures: the same travel per cycle over the steady period
            period = steady_cycle_time(gait, robot)
            assert model.cycle_time == period, gait.name
            assert model.speed == pytest.approx(ev.speed * ev.cycle_time / period,
                                                abs=1e-12, rel=0), gait.name
            assert model == check.model_figures(gait, robot), gait.name
        assert stance == nominal_stance_steps(gait, robot), gait.name


def test_reused_models_and_data_give_the_runs_of_fresh_ones(robot, gaits, draws):
    """One MjData per model, reset between runs, and the Plant's changes to the model
    undone: a run after others is the run it is alone (and the reference's)."""
    first = fast_check(gaits[1], robot, cycles=1, perturbation=draws[2]).to_dict()
    for gait in gaits[4:7]:
        fast_check(gait, robot, cycles=1, perturbation=draws[2])
    assert fast_check(gaits[1], robot, cycles=1, perturbation=draws[2]).to_dict() == first
    ref = physics_run(gaits[1], robot, cycles=1, perturbation=draws[2])[0].to_dict()
    assert first == ref


def test_a_preflight_refusal_is_the_runtimes(robot, trot_sprint):
    pert = Perturbation("far off", calibration=(2.0,) * 12)
    ref, ref_summary = physics_run(trot_sprint, robot, cycles=1, perturbation=pert)
    got, got_summary = fast_run(trot_sprint, robot, cycles=1, perturbation=pert)
    assert ref_summary.exit_code == got_summary.exit_code == 4
    assert got_summary.stop == ref_summary.stop and got.reason == ref.reason
    assert got.reason.startswith("pre-flight failed")


def test_fast_population_on_two_processes_is_the_serial_one(robot, gaits):
    some = gaits[:4]
    serial = [r.to_dict() for r in fast_population(some, robot, cycles=1, workers=1)]
    assert [r.to_dict() for r in fast_population(some, robot, cycles=1, workers=2)] == serial


def test_robustness_report_is_the_same_on_both_evaluators(robot, trot_rotation):
    from firmware_tools.physics.robustness import robustness

    kw = dict(cycles=1, random=2, seed=3, tiny=1, long_cycles=0)
    fast = robustness(trot_rotation, robot, evaluator="fast", **kw).to_dict()
    assert robustness(trot_rotation, robot, evaluator="runtime", **kw).to_dict() == fast


def test_robust_fitness_is_the_same_on_both_evaluators(robot, trot_sprint):
    from firmware_tools.optimise.driver import RobustOptions, scorer

    w = trot_sprint.waypoints
    cands = np.stack([w, np.clip(w + 0.03, robot.q_min_array, robot.q_max_array)])
    opts = RobustOptions(robots=2, quantile=0.5, seed=1)
    got = [scorer(trot_sprint.rp, robot, "sprint", "robust", workers=1, template=trot_sprint,
                  physics_cycles=1, robust=opts, evaluator=e)(cands) for e in ("fast", "runtime")]
    np.testing.assert_array_equal(got[0], got[1])


def test_unknown_evaluator_is_a_one_line_error():
    from firmware_tools.io.errors import UserError
    from firmware_tools.physics.check import check_function

    with pytest.raises(UserError, match="--evaluator 'quick': expected one of fast, runtime"):
        check_function("quick")


def test_physics_cli_fast_evaluator_prints_the_runtimes_figures(capsys):
    import json

    from firmware_tools.cli import main

    assert main(["physics", "trot-rotation", "--cycles", "1", "--json"]) == 0
    ref = json.loads(capsys.readouterr().out)
    assert main(["physics", "trot-rotation", "--cycles", "1", "--json",
                 "--evaluator", "fast"]) == 0
    assert json.loads(capsys.readouterr().out) == ref


def test_physics_cli_refuses_log_with_the_fast_evaluator(tmp_path, capsys):
    from firmware_tools.cli import main

    code = main(["physics", "trot-rotation", "--evaluator", "fast", "--log",
                 str(tmp_path / "x.rrd")])
    err = capsys.readouterr().err
    assert code == 2 and "--evaluator runtime" in err and "Traceback" not in err


def test_without_feasibility_the_run_is_the_same(robot, gaits, draws):
    """The feasibility sampling only reads the physics: leaving it out (the optimiser's
    fitnesses do) changes no other figure, and leaves its figures NaN."""
    from firmware_tools.physics.feasibility import RESULT_FIELDS

    full = fast_check(gaits[0], robot, cycles=2, perturbation=draws[1])
    lean = fast_check(gaits[0], robot, cycles=2, perturbation=draws[1], feasibility=False)
    assert math.isfinite(full.peak_torque) and all(math.isnan(getattr(lean, k))
                                                   for k in RESULT_FIELDS)
    a, b = full.to_dict(), lean.to_dict()
    assert {k: v for k, v in a.items() if k not in RESULT_FIELDS} == \
        {k: v for k, v in b.items() if k not in RESULT_FIELDS}
    assert math.isfinite(lean.flight) and lean.flight == full.flight  # measured in both


def test_threads_of_one_process_do_not_share_a_model(robot, gaits):
    """A cluster worker may run two tasks at once on threads: each thread steps its own
    MjData, so the results are the serial ones."""
    from concurrent.futures import ThreadPoolExecutor

    jobs = [(g, robot, 1, 200.0) for g in gaits[:4]]
    from firmware_tools.physics.fast import fast_one

    serial = [fast_one(j).to_dict() for j in jobs]
    with ThreadPoolExecutor(2) as ex:
        assert [r.to_dict() for r in ex.map(fast_one, jobs)] == serial


def test_optimise_scores_the_same_on_either_evaluator(tmp_path):
    """``optimise --evaluator runtime`` (the reference) and ``fast`` (the default) give the
    same history, score for score: the choice changes only the cost."""
    from tests.test_cli import cli

    hist = {}
    for ev in ("runtime", "fast"):
        out = tmp_path / f"{ev}.yaml"
        res = cli("optimise", "--event", "sprint", "--fitness", "physics", "--physics-cycles",
                  "1", "--optimiser", "ga", "--population", "4", "--elite", "1",
                  "--generations", "2", "--workers", "1", "--quiet", "--evaluator", ev,
                  "--out", str(out))
        assert res.returncode == 0, res.stderr
        hist[ev] = (tmp_path / f"{ev}.history.csv").read_text()
    assert hist["runtime"] == hist["fast"] and hist["fast"].count("\n") >= 3
