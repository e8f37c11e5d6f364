"""Optimisers: reproducible files, mutations that respect rp and the joint limits, clear errors."""

from __future__ import annotations

import re

import numpy as np
import pytest
import yaml

from firmware_tools.model.gait import load_gait
from firmware_tools.optimise import make_optimiser, optimise
from firmware_tools.optimise.base import SearchSpace
from firmware_tools.sim.batch import evaluate_population
from tests.conftest import GAITS, REPO_ROOT  # noqa: F401
from tests.test_cli import cli


def strip_timestamp(text: str) -> str:
    return re.sub(r"created: .*\n", "", text)


@pytest.mark.parametrize("optimiser", ["ga", "cmaes"])
def test_same_seed_same_files(tmp_path, optimiser):
    out = tmp_path / "best.yaml"
    files = (out, out.with_suffix(".history.csv"), out.with_suffix(".history.png"))

    def run(seed):
        res = cli("optimise", "--event", "sprint", "--optimiser", optimiser, "--out", str(out),
                  "--generations", "12", "--population", "20", "--seed", str(seed), "--quiet")
        assert res.returncode == 0, res.stderr
        return [strip_timestamp(f.read_text()) if f.suffix == ".yaml" else f.read_bytes()
                for f in files]

    first = run(3)
    assert run(3) == first  # byte for byte, timestamps aside
    assert run(4)[0] != first[0]


def test_written_gait_records_provenance_and_history(tmp_path, robot):
    out = tmp_path / "g.yaml"
    res = cli("optimise", "--event", "rotation", "--out", str(out), "--generations", "5",
              "--optimiser", "ga", "--population", "10", "--seed", "1")
    assert res.returncode == 0, res.stderr
    gait = load_gait(out, robot)  # valid for this robot
    start = load_gait(GAITS / "trot-rotation.yaml", robot)
    assert gait.rp == start.rp  # the optimiser never touches rp
    assert np.all(gait.waypoints >= robot.q_min_array)
    assert np.all(gait.waypoints <= robot.q_max_array)
    assert gait.event == "rotation" and gait.name == "g"
    prov = gait.provenance
    assert prov["optimiser"] == "ga" and prov["seed"] == 1
    assert prov["robot_sha256"] == robot.sha256 and prov["options"]["population"] == 10
    assert gait.evaluation["fitness"] == "grounded" and gait.evaluation["valid"] is True
    rows = out.with_suffix(".history.csv").read_text().splitlines()
    assert rows[0].startswith("generation,evaluations,sigma,best1")
    assert len(rows) == 1 + 5
    evals = [int(r.split(",")[1]) for r in rows[1:]]
    assert evals == [10, 15, 20, 25, 30]  # 10, then 10 - 5 elites per generation
    assert out.with_suffix(".history.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("name", ["ga", "cmaes"])
def test_candidates_keep_rp_and_stay_within_limits(robot, trot_sprint, name):
    # A start gait sitting on its limits, and a large scale, so limits are tested.
    start = trot_sprint.waypoints.copy()
    start[0, 0] = robot.q_max_array
    start[1, 2] = robot.q_min_array
    space = SearchSpace(start, robot.q_min_array, robot.q_max_array)
    opt = make_optimiser(name, space, 30, 0.5, seed=5, tau=20.0, elite=3)
    for _ in range(6):
        cands = opt.ask()
        assert cands.shape[1:] == start.shape
        assert np.all(cands >= robot.q_min_array) and np.all(cands <= robot.q_max_array)
        res = evaluate_population(cands, trot_sprint.rp, robot, "sprint")
        opt.tell(cands, res.score)
    # The optimisers only ever see waypoints: rp is the driver's, passed unchanged.
    result = optimise(make_optimiser(name, space, 30, 0.5, 5, 20.0, 3), trot_sprint.rp, robot,
                      "sprint", "grounded", generations=3)
    assert result.best_waypoints.shape == start.shape


def test_ga_mutates_every_child_and_keeps_the_elite(robot, trot_sprint):
    space = SearchSpace(trot_sprint.waypoints, robot.q_min_array, robot.q_max_array)
    opt = make_optimiser("ga", space, 12, 0.01, seed=0, tau=50.0, elite=2)
    first = opt.ask()
    assert np.array_equal(first[0], trot_sprint.waypoints)  # generation 0 holds the start
    scores = evaluate_population(first, trot_sprint.rp, robot, "sprint").score
    opt.tell(first, scores)
    kids = opt.ask()
    assert len(kids) == 10
    assert not any(np.array_equal(k, p) for k in kids for p in first)  # all mutated
    best2 = first[np.argsort(-scores, kind="stable")[:2]]
    pop_scores = opt.tell(kids, evaluate_population(kids, trot_sprint.rp, robot, "sprint").score)
    assert np.array_equal(opt._pop[:2], best2) and len(pop_scores) == 12
    assert opt.sigma == pytest.approx(0.01 * np.exp(-2 / 50.0))


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--population", "0"], "--population must be at least 2"),
        (["--event", "walk"], "invalid choice: 'walk'"),
        (["--generations", "0"], "--generations must be at least 1"),
        (["--sigma0", "-1"], "--sigma0 must be a positive number"),
        (["--optimiser", "ga", "--elite", "95"], "--elite must be in"),
        (["--fitness", "robust", "--success-bar", "-0.5"], "--success-bar -0.5: expected"),
    ],
)
def test_impossible_options_fail_with_one_line(tmp_path, args, words):
    base = ["optimise", "--out", str(tmp_path / "x.yaml")]
    if "--event" not in args:
        base += ["--event", "sprint"]
    res = cli(*base, *args)
    assert res.returncode != 0
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], res.stderr
    assert not (tmp_path / "x.yaml").exists()


def test_starting_gait_for_another_robot_fails_with_one_line(tmp_path, trot_sprint):
    d = trot_sprint.to_dict()
    d["robot"] = {"name": "other", "sha256": "f" * 64, "geometry_sha256": "f" * 64}
    start = tmp_path / "other.yaml"
    start.write_text(yaml.safe_dump(d))
    res = cli("optimise", "--event", "sprint", "--from", str(start), "--out",
              str(tmp_path / "x.yaml"))
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "robot.geometry_sha256" in lines[0] and "other.yaml" in lines[0]
    assert not (tmp_path / "x.yaml").exists()


@pytest.mark.parametrize(("event", "symmetry"), [("sprint", "mirror"), ("rotation", "turn")])
def test_symmetric_search_keeps_the_symmetry(tmp_path, robot, event, symmetry):
    start = load_gait(GAITS / f"trot-{event}.yaml", robot)
    space = SearchSpace.of(start.waypoints, robot.q_min_array, robot.q_max_array, symmetry)
    assert space.start.shape == (2, *start.waypoints.shape[1:])
    assert np.allclose(space.expand(space.start), start.waypoints, atol=1e-9)
    out = tmp_path / "s.yaml"
    res = cli("optimise", "--event", event, "--out", str(out), "--generations", "4",
              "--population", "12", "--symmetric", "--quiet", "--sigma0", "0.05")
    assert res.returncode == 0, res.stderr
    w = load_gait(out, robot).waypoints
    assert not np.allclose(w, start.waypoints, atol=1e-6)  # it moved, and kept the symmetry:
    if symmetry == "mirror":  # FR mirrors FL, RR mirrors RL
        pairs = ((1, 0), (3, 2))
        flip = np.array([-1.0, 1.0, 1.0])
    else:  # RR repeats FL, RL repeats FR
        pairs = ((3, 0), (2, 1))
        flip = np.ones(3)
    for leg, src in pairs:
        assert np.array_equal(w[leg], w[src] * flip)


def test_symmetric_search_refuses_an_asymmetric_start(tmp_path, robot, trot_sprint):
    w = trot_sprint.waypoints.copy()
    w[3, 2, 1] += 0.01  # RR no longer mirrors RL
    with pytest.raises(ValueError, match="RR"):
        SearchSpace.of(w, robot.q_min_array, robot.q_max_array, "mirror")
    bent = tmp_path / "bent.yaml"
    trot_sprint.with_waypoints(w).save(bent)
    res = cli("optimise", "--event", "sprint", "--from", str(bent), "--symmetric",
              "--out", str(tmp_path / "o.yaml"), "--generations", "2")
    lines = res.stderr.strip().splitlines()
    assert res.returncode != 0 and len(lines) == 1 and "not mirror-symmetric" in lines[0]
    assert "RR" in lines[0] and not (tmp_path / "o.yaml").exists()


def test_cmaes_covariance_is_chosen_by_dimension(robot):
    from firmware_tools.optimise.base import DIAGONAL_FROM_DIMENSION, SearchSpace, make_optimiser

    start = load_gait(GAITS / "trot-sprint.yaml", robot)
    full = SearchSpace.of(start.waypoints, robot.q_min_array, robot.q_max_array)
    half = SearchSpace.of(start.waypoints, robot.q_min_array, robot.q_max_array, "mirror")
    assert full.start.size >= DIAGONAL_FROM_DIMENSION > half.start.size
    assert make_optimiser("cmaes", full, None, 0.002, 0, 60, 5).covariance == "diagonal"
    assert make_optimiser("cmaes", half, None, 0.002, 0, 60, 5).covariance == "full"
    forced = make_optimiser("cmaes", half, None, 0.002, 0, 60, 5, covariance="diagonal")
    assert forced.covariance == "diagonal" and forced.es.opts["CMA_diagonal"] is True


@pytest.mark.parametrize("optimiser", ["ga", "cmaes"])
def test_an_optimise_imports_no_matplotlib(tmp_path, optimiser):
    """Neither Figure 7 nor cma costs a warm optimise matplotlib's import (about half a
    second of a 1.5 s run): the PNG is drawn with Pillow, cma imported without pyplot."""
    import subprocess
    import sys

    out = tmp_path / "g.yaml"
    code = ("import sys; from firmware_tools.cli import main; "
            f"rc = main(['optimise', '--event', 'sprint', '--out', {str(out)!r}, "
            f"'--optimiser', {optimiser!r}, '--generations', '3', '--population', '6', "
            "'--quiet']); "
            "print(rc, 'matplotlib' in sys.modules)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=REPO_ROOT, timeout=120)
    assert res.stdout.split() == ["0", "False"], res.stderr
    from PIL import Image

    with Image.open(out.with_suffix(".history.png")) as im:
        assert im.size == (770, 462) and im.mode == "RGB"
        px = np.asarray(im)
    dark = (px.max(axis=2) < 60).mean()  # the axes, text and the black best-so-far line
    assert 0.002 < dark < 0.2


def test_figure7_survives_invalid_scores_and_one_generation(tmp_path):
    from firmware_tools.optimise.driver import GenerationRecord
    from firmware_tools.optimise.history import write_figure7

    inf, nan = float("inf"), float("nan")
    histories = {
        "one": [GenerationRecord(1, 10, 0.1, (0.2, 0.1, -inf), 0.15, 0.3, 0.2, 0.0)],
        "none-valid": [GenerationRecord(g, 10 * g, 0.1, (-inf,) * 5, nan, 0.0, -inf, 0.0)
                       for g in (1, 2)],
        "flat": [GenerationRecord(g, 10 * g, 0.1, (0.3,) * 5, 0.3, 1.0, 0.3, 0.0)
                 for g in range(1, 6)],
    }
    for name, hist in histories.items():
        path = write_figure7(tmp_path / f"{name}.png", hist, name)
        assert path.read_bytes()[:4] == b"\x89PNG"
        # same history, same bytes (the files of a seeded run are reproducible)
        again = write_figure7(tmp_path / f"{name}-2.png", hist, name)
        assert again.read_bytes() == path.read_bytes()


def test_cma_imported_without_matplotlib_leaves_matplotlib_importable():
    import subprocess
    import sys

    code = ("import sys; import firmware_tools.optimise.cmaes as c; "
            "assert 'matplotlib' not in sys.modules; "
            "from matplotlib.figure import Figure; print(c.cma.__version__, Figure.__name__)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=REPO_ROOT, timeout=120)
    assert res.returncode == 0 and res.stdout.split()[1] == "Figure", res.stderr
