"""The stance legs' load fed forward as torque (model/load.py), and the model's steady
period (sim.reference.steady_cycle_time) that a physics run is compared with."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_tools.model import kinematics
from firmware_tools.model.engine import GaitEngine
from firmware_tools.model.load import GRAVITY, StanceFeedForward, robot_load, support_shares
from firmware_tools.model.robot import load_robot
from firmware_tools.sim.reference import simulate, steady_cycle_time
from tests.conftest import robot_with

ALL = list(range(12))


def start_pose(gait):
    return gait.waypoints[np.arange(4), GaitEngine(gait.rp, gait.sync).start_indices()]


# ------------------------------------------------------------------ the weight's split
@pytest.mark.parametrize("stance", [(1, 1, 1, 1), (1, 1, 1, 0), (0, 1, 1, 1), (1, 0, 1, 1)])
def test_three_or_four_feet_carry_the_weight_and_balance_it_about_the_cg(stance):
    rng = np.random.default_rng(7)
    fx = np.array([0.15, 0.15, -0.15, -0.15]) + rng.uniform(-0.02, 0.02, 4)
    fy = np.array([0.10, -0.10, 0.10, -0.10]) + rng.uniform(-0.02, 0.02, 4)
    down = np.array(stance, dtype=bool)
    cx, cy = float(fx[down].mean()), float(fy[down].mean())  # inside the polygon
    share = np.zeros(4)
    support_shares(fx, fy, cx + 0.004, cy - 0.003, down, share)
    assert share.sum() == pytest.approx(1.0, abs=1e-12)
    assert np.all(share[~down] == 0.0) and np.all(share[down] > 0.0)
    # the moment of the feet's forces about the CG is zero (static balance)
    assert float(np.sum(share * (fx - cx - 0.004))) == pytest.approx(0.0, abs=1e-12)
    assert float(np.sum(share * (fy - cy + 0.003))) == pytest.approx(0.0, abs=1e-12)
    if down.sum() == 3:  # determined: the barycentric coordinates of the CG
        a, b, c = np.flatnonzero(down)
        m = np.array([[1, 1, 1], [fx[a], fx[b], fx[c]], [fy[a], fy[b], fy[c]]])
        bary = np.linalg.solve(m, [1.0, cx + 0.004, cy - 0.003])
        assert share[[a, b, c]] == pytest.approx(bary, abs=1e-12)


def test_two_feet_share_by_where_the_cg_falls_between_them():
    fx = np.array([0.1, 0.0, 0.0, -0.1])
    fy = np.array([0.1, 0.0, 0.0, -0.1])
    down = np.array([True, False, False, True])
    share = np.zeros(4)
    support_shares(fx, fy, 0.05, 0.05, down, share)  # a quarter of the way from FL:
    assert share[0] == pytest.approx(0.75) and share[3] == pytest.approx(0.25)  # FL's more
    support_shares(fx, fy, 0.5, 0.4, down, share)  # beyond FL: FL carries it all
    assert share[0] == 1.0 and share[3] == 0.0
    support_shares(fx, fy, 0.0, 0.0, np.array([False, False, True, False]), share)
    assert list(share) == [0.0, 0.0, 1.0, 0.0]
    support_shares(fx, fy, 0.0, 0.0, np.zeros(4, dtype=bool), share)
    assert list(share) == [0.0] * 4


def test_a_cg_outside_the_feet_puts_it_all_on_the_nearest_ones():
    fx = np.array([0.1, 0.1, -0.1, -0.1])
    fy = np.array([0.1, -0.1, 0.1, -0.1])
    share = np.zeros(4)
    support_shares(fx, fy, 0.3, 0.0, np.ones(4, dtype=bool), share)
    assert share.sum() == pytest.approx(1.0) and np.all(share >= 0.0)
    assert share[0] + share[1] == pytest.approx(1.0)  # the two front feet


# ----------------------------------------------------------- the torques, against MuJoCo
def test_stance_torques_are_minus_j_transpose_f_by_mujocos_jacobian(robot, trot_sprint):
    """The joint torques that carry a vertical force on each stance foot, against
    MuJoCo's own foot Jacobian (mj_jacSite) on the generated model, body level."""
    pytest.importorskip("mujoco")
    from firmware_tools.physics.check import start_state
    from firmware_tools.physics.model import PhysicsModel

    pm = PhysicsModel(robot)
    d, _ = start_state(pm, trot_sprint)
    q = d.qpos[pm.qpos_adr].reshape(4, 3).copy()
    ff = StanceFeedForward(robot)
    for stance in ([1, 1, 1, 1], [1, 0, 0, 1], [0, 1, 1, 0], [1, 1, 0, 1]):
        down = np.array(stance, dtype=bool)
        tau = ff(q, down)
        feet = kinematics.feet(q, robot)
        cg = kinematics.cg(q, robot)
        share = np.zeros(4)
        support_shares(feet[:, 0], feet[:, 1], float(cg[0]), float(cg[1]), down, share)
        jac = np.zeros((3, pm.model.nv))
        for leg in range(4):
            pm.mujoco.mj_jacSite(pm.model, d, jac, None, int(pm.foot_sites[leg]))
            J = jac[:, pm.dof_adr[3 * leg:3 * leg + 3]]
            force = np.array([0.0, 0.0, robot_load(robot) * share[leg]])
            assert tau[leg] == pytest.approx(-J.T @ force, abs=1e-9), (stance, leg)
        assert np.all(tau[~down] == 0.0)


def test_the_load_is_the_robots_weight_times_the_setting(robot):
    mass = robot.m_body + 12 * robot.m_motor + 4 * robot.links.per_leg
    assert robot_load(robot) == pytest.approx(mass * GRAVITY)
    assert robot_load(robot_with(actuator={"stance_feedforward": 0.5})) == pytest.approx(
        0.5 * mass * GRAVITY)
    assert not StanceFeedForward(robot_with(actuator={"stance_feedforward": 0.0}))(
        np.zeros((4, 3)), np.ones(4, dtype=bool)).any()


def test_a_bad_feedforward_setting_is_one_line_naming_the_field(tmp_path, capsys):
    from firmware_tools.cli import main

    src = (tmp_path / "robot.yaml")
    text = load_robot().source.read_text()
    src.write_text(text.replace("  run_kd: 0.5", "  run_kd: 0.5\n  stance_feedforward: -1"))
    assert main(["robot", "--robot", str(src)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "actuator.stance_feedforward" in err[0], err


# ------------------------------------------------------------ what it does on the robot
def _standing_droop(robot, gait, ff: bool) -> float:
    """Mean |setpoint - joint| of the 8 loaded joints (q2, q3) of a robot held on its
    start pose for 1 s on the physics, with or without the feed-forward."""
    from firmware_tools.physics.check import start_state
    from firmware_tools.physics.model import PhysicsModel
    from firmware_tools.physics.plant import Plant

    pm = PhysicsModel(robot)
    d, _ = start_state(pm, gait)
    plant = Plant(pm, d, 200.0, encoder_noise=0.0)
    plant.set_mode(ALL, True)
    q = start_pose(gait)
    tau = StanceFeedForward(robot)(q, np.ones(4, dtype=bool)) if ff else np.zeros((4, 3))
    act = robot.actuator
    for _ in range(200):
        plant.command(q.reshape(12), np.zeros(12), np.full(12, act.run_kp),
                      np.full(12, act.run_kd), tau.reshape(12))
        plant.advance()
    got = plant.state()[0].reshape(4, 3)
    return float(np.mean(np.abs(q - got)[:, 1:]))


def test_the_feedforward_holds_a_standing_robot_on_its_setpoints(robot, trot_sprint):
    pytest.importorskip("mujoco")
    without = _standing_droop(robot, trot_sprint, ff=False)
    with_ff = _standing_droop(robot, trot_sprint, ff=True)
    assert without > 0.005  # load / kp: several milliradians at run_kp 20
    assert with_ff < without / 4, (with_ff, without)


def test_the_runtime_sends_the_stance_legs_load_as_torque(robot, trot_sprint):
    """The CAN commands of a run carry the feed-forward through the mounting (sign·tau):
    on the four legs while the feet are all down (the start move), on a diagonal pair
    while the other pair swings, the very figures of model/load.py at the command's pose."""
    from firmware_tools.runtime.settings import RuntimeSettings
    from tests.test_runtime import ideal_run, random_mounting

    summary, servos, _ = ideal_run(robot, trot_sprint, RuntimeSettings(cycles=1), seed=3)
    assert summary.exit_code == 0
    cal = random_mounting(np.random.default_rng(3), robot)  # ideal_run's mounting
    ff = StanceFeedForward(robot)
    pairs = 0
    for n, c in enumerate(servos.commands):
        if not np.any(c.kp):
            continue  # the stop's damping: no position law, no torque
        tau = (cal.sign * c.torque.reshape(4, 3))
        q = cal.to_model(c.position.reshape(4, 3))
        down = np.any(tau != 0.0, axis=1)
        if n == 0:
            assert down.all()
        if down.sum() == 2:
            assert down[0] == down[3] and down[1] == down[2]  # a diagonal group
            pairs += 1
        assert down.sum() in (2, 4), n
        assert tau == pytest.approx(ff(q, down), abs=1e-12), n
    assert pairs > 20  # both groups swung


# ------------------------------------------------------------------- the steady period
@pytest.mark.parametrize("name", ["trot-sprint", "trot-rotation", "sprint", "rotation"])
def test_the_steady_period_is_what_the_runtime_runs_on_ideal_servos(robot, name):
    """Independent of the model's own loop: the Python runtime on ideal servos (they are
    where they were told, at once) settles into the period steady_cycle_time says, to a
    tick per cycle; and the first cycle from the start state is shorter."""
    from firmware_tools.io.paths import packaged_gait
    from firmware_tools.model.gait import load_gait
    from firmware_tools.runtime.settings import RuntimeSettings
    from tests.test_runtime import ideal_run

    gait = load_gait(packaged_gait(name), robot)
    settings = RuntimeSettings(cycles=8)
    summary, _, _ = ideal_run(robot, gait, settings)
    assert summary.exit_code == 0, summary.stop
    ends = [t for t, ev in summary.events if ev.kind == "cycle"]
    assert len(ends) >= 8
    period = (ends[7] - ends[2]) / 5 / settings.rate
    steady = steady_cycle_time(gait, robot)
    assert period == pytest.approx(steady, abs=1.0 / settings.rate), (period, steady)
    assert steady > simulate(gait, robot).cycle_time


# ------------------------------------------------------------------ the reach tolerance
def test_a_droop_the_feedforward_leaves_is_inside_the_reach_tolerance(robot):
    """What the feed-forward does not carry (this held-out robot's CoG, masses, gains and
    torque differ from the description) leaves a loaded knee 0.03-0.05 rad off its
    waypoint. At the former ``reach_tol`` of 0.03 rad the leg waits for a servo that
    never gets closer and the supervisor stops the run; at the default (0.05 rad,
    docs/DECISIONS.md) the same gait on the same robot walks its 20 cycles."""
    pytest.importorskip("mujoco")
    from firmware_tools.model.gait import load_gait
    from firmware_tools.physics.fast import fast_check
    from firmware_tools.physics.perturb import random_set
    from firmware_tools.runtime.settings import RuntimeSettings
    from tests.conftest import REPO_ROOT

    assert RuntimeSettings().reach_tol == 0.05
    gait = load_gait(REPO_ROOT / "gaits" / "stage3" / "sprint-robust8.yaml", robot)
    pert = random_set(robot, 22, 7919)[21]  # benchmarks/sprint_losses.py's held-out robots
    tight = fast_check(gait, robot, cycles=20, perturbation=pert, feasibility=False,
                       reach_tol=0.03)
    assert tight.reason is not None and "did not reach its waypoint" in tight.reason
    assert "q3" in tight.reason  # a knee
    off = float(tight.reason.split("off by ")[1].split(" rad")[0])
    assert 0.03 < off < 0.05
    run = fast_check(gait, robot, cycles=20, perturbation=pert, feasibility=False)
    assert run.reason is None and not run.fell and run.cycles == 20, run.format()
    assert run.ratio > tight.ratio
