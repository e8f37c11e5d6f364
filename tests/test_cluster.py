"""Physics evaluations on a real Dask cluster (two workers on 127.0.0.1), started and shut down
by the test: the same results as the local run (the physics fitness, the robust fitness and
the robustness report), and a worker that dies costs a retry."""

from __future__ import annotations

import os
import signal

import numpy as np
import pytest

from firmware_tools.model.gait import load_gait
from firmware_tools.optimise import make_optimiser
from firmware_tools.optimise.base import SearchSpace
from firmware_tools.optimise.driver import RobustOptions, optimise
from firmware_tools.optimise.executors import DaskExecutor, LocalProcesses, Serial
from firmware_tools.physics.check import _check_one, physics_population
from firmware_tools.physics.robustness import robustness
from tests.conftest import GAITS

pytest.importorskip("distributed", reason="Dask distributed is the [cluster] extra")
pytest.importorskip("mujoco")


@pytest.fixture(scope="module")
def cluster():
    ex = DaskExecutor("local", workers=2)
    try:
        assert ex.workers() == 2 and "local cluster, 2 workers" == ex.describe()
        yield ex
    finally:
        ex.close()  # also when a test failed


def small_physics_run(robot, executor):
    start = load_gait(GAITS / "trot-rotation.yaml", robot)
    space = SearchSpace.of(start.waypoints, robot.q_min_array, robot.q_max_array, "turn")
    opt = make_optimiser("cmaes", space, 6, 0.003, 11, 60, 5)
    return optimise(opt, start.rp, robot, "rotation", "physics", budget=12, template=start,
                    physics_cycles=2, workers=2, executor=executor)


def test_optimisation_on_the_cluster_equals_the_local_run(robot, cluster):
    local = small_physics_run(robot, Serial())
    with LocalProcesses(2) as pool:
        pooled = small_physics_run(robot, pool)
    remote = small_physics_run(robot, cluster)
    assert local.evaluations == remote.evaluations == 12
    for other in (pooled, remote):  # same arithmetic, same machine: identical numbers
        assert other.best_score == local.best_score
        np.testing.assert_array_equal(other.best_waypoints, local.best_waypoints)
        assert [r.best5 for r in other.history] == [r.best5 for r in local.history]


def small_robust_run(robot, executor):
    """--fitness robust, tiny: 2 random robots per candidate, 2 cycles, 2 generations of 4."""
    start = load_gait(GAITS / "trot-rotation.yaml", robot)
    space = SearchSpace.of(start.waypoints, robot.q_min_array, robot.q_max_array, "turn")
    opt = make_optimiser("ga", space, 4, 0.003, 7, 60, 1)
    return optimise(opt, start.rp, robot, "rotation", "robust", generations=2, template=start,
                    physics_cycles=2, workers=2, executor=executor,
                    robust=RobustOptions(robots=2, quantile=0.2, seed=3))


def test_robust_optimisation_on_the_cluster_equals_the_local_run(robot, cluster):
    from distributed import get_task_stream

    local = small_robust_run(robot, Serial())
    with get_task_stream(cluster.client) as stream:
        remote = small_robust_run(robot, cluster)
    # The physics ran there: one task per (candidate valid in the model, robot).
    assert len(stream.data) > 0 and len(stream.data) % 2 == 0
    assert local.evaluations == remote.evaluations == 4 + 3  # the elite is not re-evaluated
    assert np.isfinite(local.best_score)  # the robust score of a gait that walks, not -inf
    assert remote.best_score == local.best_score
    np.testing.assert_array_equal(remote.best_waypoints, local.best_waypoints)
    assert [r.best5 for r in remote.history] == [r.best5 for r in local.history]


def test_robustness_report_on_the_cluster_equals_the_local_run(robot, cluster):
    gait = load_gait(GAITS / "trot-rotation.yaml", robot)
    kw = dict(cycles=1, random=2, seed=4, tiny=2, long_cycles=2)
    from distributed import get_task_stream

    local = robustness(gait, robot, **kw).to_dict()
    with get_task_stream(cluster.client) as stream:
        remote = robustness(gait, robot, executor=cluster, **kw).to_dict()
    assert remote == local
    runs = sum(b["runs"] for k, b in local.items() if k in ("fixed", "random", "tiny")) + 1
    assert len(stream.data) == runs  # every run of the report was a task on the cluster
    assert local["random"]["runs"] == 2 and local["tiny"]["runs"] == 2
    assert local["long"]["cycles"] == 2


def _kill_once(args):
    """The physics check, but the first attempt at job 0 kills its own worker process."""
    marker, job, index = args
    if index == 0 and not os.path.exists(marker):
        open(marker, "w").close()
        os.kill(os.getpid(), signal.SIGKILL)
    return _check_one(job)


def test_a_worker_that_dies_costs_its_task_a_retry_not_the_run(robot, cluster, tmp_path):
    trot = load_gait(GAITS / "trot-sprint.yaml", robot)
    gaits = [trot.with_waypoints(trot.waypoints + d) for d in (0.0, 0.002, -0.002)]
    want = physics_population(gaits, robot, cycles=2)
    marker = str(tmp_path / "killed")
    jobs = [(marker, (g, robot, 2, 200.0), i) for i, g in enumerate(gaits)]
    got = cluster.map(_kill_once, jobs)
    assert os.path.exists(marker)  # a worker really died
    assert [r.to_dict() for r in got] == [r.to_dict() for r in want]
