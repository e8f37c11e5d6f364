"""The physical servo and robot model (issue 13 item 2): the actuator's torque-speed line,
one torque limit for the whole MIT law, reflected inertia and joint friction, latencies
and encoder noise, the links' masses, a stiff foot contact, the feasibility figures
against independent computations, and the timestep convergence check."""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest
import yaml

pytest.importorskip("mujoco")

from firmware_tools.io.errors import FileFormatError  # noqa: E402
from firmware_tools.model.robot import DEFAULT_ROBOT_PATH, robot_from_dict  # noqa: E402
from firmware_tools.physics.check import physics_check, start_state  # noqa: E402
from firmware_tools.physics.feasibility import Feasibility, convergence  # noqa: E402
from firmware_tools.physics.model import PhysicsModel  # noqa: E402
from firmware_tools.physics.plant import Plant  # noqa: E402

ALL = list(range(12))


def _robot(actuator: dict | None = None, links: dict | None = None, drop_links: bool = False):
    """The default robot with ``actuator`` and ``links`` entries merged into its own (a
    links section must weigh every link)."""
    data = copy.deepcopy(yaml.safe_load(DEFAULT_ROBOT_PATH.read_text()))
    data["actuator"].update(actuator or {})
    if drop_links:
        data.pop("links", None)
    if links is not None:
        data["links"].update(links)
    return robot_from_dict(data, DEFAULT_ROBOT_PATH)


@pytest.mark.parametrize(("field", "value", "message"), [
    ("stall_torque", 0.0, "actuator.stall_torque: must be > 0"),
    ("no_load_speed", -6.0, "actuator.no_load_speed: must be > 0"),
    ("torque_limit", 1e6, "actuator.torque_limit: 1e+06 N·m is outside the plausible range"),
    ("armature", 3.0, "actuator.armature: 3 kg·m² is outside the plausible range"),
    ("friction", -0.1, "actuator.friction: must be >= 0"),
    ("damping", "0.02", "actuator.damping: must be a number"),
    ("command_latency", 0.5, "actuator.command_latency: must be an integer"),
    ("reply_latency", 1000, "actuator.reply_latency: must be in [0, 100]"),
    ("encoder_noise", 1.0, "actuator.encoder_noise: 1 rad is outside the plausible range"),
])
def test_physical_servo_fields_are_checked_naming_the_field(field, value, message):
    with pytest.raises(FileFormatError) as exc:
        _robot({field: value})
    text = str(exc.value)
    assert message in text and "robot.yaml" in text and "\n" not in text


@pytest.mark.parametrize(("links", "message"), [
    ({"tibia": {"mass": 10.0e3}}, "links.tibia.mass: 10000 kg is outside the plausible range"),
    ({"femur": {"mass": 0.01, "com": 0.2}}, "links.femur.com: 0.2 m (from the joint along l2)"),
    ({"toe": {"mass": 0.01}}, "links.toe: unknown key"),
    ({"foot": {"mass": 0.01, "com": 0.0}}, "links.foot.com: unknown key"),
    ({"coxa": {"com": 0.01}}, "links.coxa.mass: missing"),
    ({"tibia": None}, "links.tibia: this field must be a mapping"),
])
def test_links_section_is_checked_naming_the_field(links, message):
    with pytest.raises(FileFormatError, match="robot.yaml") as exc:
        _robot(links=links)
    assert message in str(exc.value)


def test_a_links_section_weighs_every_link_and_an_empty_one_none():
    data = copy.deepcopy(yaml.safe_load(DEFAULT_ROBOT_PATH.read_text()))
    del data["links"]["tibia"]  # e.g. a file cut short inside links:
    with pytest.raises(FileFormatError) as exc:
        robot_from_dict(data, DEFAULT_ROBOT_PATH)
    assert "links.tibia: missing" in str(exc.value) and "{mass: 0}" in str(exc.value)
    data["links"] = {}
    assert robot_from_dict(data, DEFAULT_ROBOT_PATH).links.per_leg == 0.0


def test_the_physical_fields_and_links_are_not_part_of_the_model_hash(robot):
    other = _robot({"stall_torque": 2.0, "armature": 0.01}, links={"foot": {"mass": 0.1}})
    assert other.sha256 == robot.sha256
    assert other.actuator.stall_torque == 2.0 and other.links.foot.mass == 0.1


def test_the_torque_speed_line(robot):
    a = robot.actuator
    stall, w0 = a.stall_torque, a.no_load_speed
    lo, hi = a.available_torque(np.array([0.0, w0 / 2, w0, -w0 / 2, 2 * w0]))
    np.testing.assert_allclose(hi, [stall, stall / 2, 0.0, min(1.5 * stall, a.torque_limit),
                                    -stall], atol=1e-12)
    np.testing.assert_allclose(lo, [-stall, -a.torque_limit, -a.torque_limit, -stall / 2,
                                    -a.torque_limit], atol=1e-12)
    assert np.all(lo <= hi)


def test_the_servo_figures_reach_the_mujoco_model(robot):
    pm = PhysicsModel(robot, armature_scale=2.0, joint_friction_scale=0.5, torque_scale=0.7)
    m, a = pm.model, robot.actuator
    np.testing.assert_allclose(m.dof_armature[pm.dof_adr], 2.0 * a.armature, rtol=1e-12)
    np.testing.assert_allclose(m.dof_frictionloss[pm.dof_adr], 0.5 * a.friction, rtol=1e-12)
    np.testing.assert_allclose(m.dof_damping[pm.dof_adr], 0.5 * a.damping, rtol=1e-12)
    assert pm.servo.torque_limit == pytest.approx(0.7 * a.torque_limit, rel=1e-12)
    assert len(pm.act) == 12 == m.nu  # one actuator per joint for the whole law
    links = robot.links
    want = robot.m_body + 12 * robot.m_motor + 4 * links.per_leg
    assert m.body_mass.sum() == pytest.approx(want, rel=1e-12)
    assert links.per_leg > 0  # the default robot weighs its links
    # The tibia's body: motor at the knee, the tibia's mass at its com, the foot at l3.
    knee = m.body("FL_knee").id
    tib, foot = links.tibia, links.foot
    com = (tib.mass * tib.com + foot.mass * robot.l3) / (robot.m_motor + tib.mass + foot.mass)
    assert m.body_ipos[knee][0] == pytest.approx(com, rel=1e-9)


def _standing(robot, trot_sprint, seconds: float, timestep: float = 0.001, **pm_options):
    pm = PhysicsModel(robot, timestep=timestep, **pm_options)
    d, _ = start_state(pm, trot_sprint)
    feas = Feasibility(pm, d)
    plant = Plant(pm, d, 200.0, observer=feas.step)
    plant.set_mode(ALL, True)
    return pm, d, plant, feas


def _hold(plant, q, ticks, kp=20.0, kd=0.5):
    for _ in range(ticks):
        plant.command(q, np.zeros(12), np.full(12, kp), np.full(12, kd))
        plant.advance()


def test_feet_sag_under_a_millimetre_standing_still(robot, trot_sprint):
    pm, d, plant, _ = _standing(robot, trot_sprint, 1.0)
    q0 = d.qpos[pm.qpos_adr].copy()
    _hold(plant, q0, 100)  # settle 0.5 s
    pen = []
    for _ in range(100):
        _hold(plant, q0, 1)
        pen.append(robot.r_e - d.site_xpos[pm.foot_sites][:, 2])
    sag = float(np.mean(pen))
    assert 0.0 < sag <= 0.001, f"{sag * 1000:.3f} mm"


def test_standing_still_all_feet_down_no_slip_and_the_weight_carried(robot, trot_sprint):
    pm, d, plant, feas = _standing(robot, trot_sprint, 1.0)
    q0 = d.qpos[pm.qpos_adr].copy()
    _hold(plant, q0, 100)
    feas.active = True
    _hold(plant, q0, 100)
    f = feas.figures()
    assert f.samples == 500 and f.airborne == 0.0
    assert f.slip_max < 1e-3 and f.slip_median < 1e-4  # m/s
    # The floor carries the robot's weight (sum of MuJoCo's body masses x g, computed here).
    weight = pm.model.body_mass.sum() * 9.81
    assert f.impact == pytest.approx(1.0, abs=0.02)
    assert feas.impulse == pytest.approx(weight * 0.5, rel=0.01)
    assert 0 < f.peak_torque_ratio < 1.0 and f.peak_joint_speed < 0.05


def test_a_drop_is_an_impact_and_time_in_the_air(robot, trot_sprint):
    h = 0.05
    pm, d, plant, feas = _standing(robot, trot_sprint, 1.0)
    q0 = d.qpos[pm.qpos_adr].copy()
    clearance = float(d.site_xpos[pm.foot_sites][:, 2].min()) - robot.r_e
    d.qpos[2] += h
    pm.mujoco.mj_forward(pm.model, d)
    feas.active = True
    _hold(plant, q0, 300)  # 1.5 s: the fall, the impact, and settled
    f = feas.figures()
    weight = pm.model.body_mass.sum() * 9.81
    t_fall = math.sqrt(2 * (h + clearance) / 9.81)  # free fall to the first touch
    assert f.airborne >= t_fall / 1.5 - 0.002
    assert f.airborne <= t_fall / 1.5 + 0.02  # a bounce may add a little
    # From rest to rest, the floor's impulse is the weight's over the whole run.
    assert abs(d.qvel[2]) < 1e-3
    assert feas.impulse == pytest.approx(weight * 1.5, rel=0.01)
    # Landing at sqrt(2 g h) = 0.99 m/s: the impact is well above the weight.
    assert f.impact > 3.0


def test_stance_slip_speed_on_a_slippery_floor(robot, trot_sprint):
    pm, d, plant, feas = _standing(robot, trot_sprint, 1.0, friction=1e-4)
    q0 = d.qpos[pm.qpos_adr].copy()
    _hold(plant, q0, 100)
    d.qvel[0] = 0.2  # the whole robot slides along x at 0.2 m/s
    feas.active = True
    _hold(plant, q0, 40)
    f = feas.figures()
    assert f.airborne == 0.0
    assert f.slip_median == pytest.approx(0.2, rel=0.01)
    assert f.slip_max == pytest.approx(0.2, rel=0.02)


def test_a_free_joint_runs_at_the_speed_where_the_line_meets_friction(robot, trot_sprint):
    pm, d, plant, feas = _standing(robot, trot_sprint, 1.0)
    pm.model.opt.gravity[:] = 0.0
    d.qpos[2] = 1.0  # in the air, nothing touches
    q = d.qpos[pm.qpos_adr].copy()
    fl_q1 = 0
    d.qpos[pm.qpos_adr[fl_q1]] = robot.q_min[0]
    pm.mujoco.mj_forward(pm.model, d)
    target = q.copy()
    target[fl_q1] = robot.q_max[0]
    feas.active = True
    _hold(plant, target, 60, kp=200.0, kd=0.0)  # 0.3 s: saturated all the way
    a = robot.actuator
    w_inf = (a.stall_torque - a.friction) / (a.stall_torque / a.no_load_speed + a.damping)
    f = feas.figures()
    assert f.peak_joint_speed == pytest.approx(w_inf, rel=0.01)
    assert f.peak_torque_ratio == pytest.approx(1.0, abs=1e-9)  # on the line, clamped
    assert f.peak_torque == pytest.approx(a.stall_torque, rel=0.02)  # at the start, at rest


def test_one_torque_limit_for_the_whole_law(trot_sprint):
    robot = _robot({"torque_limit": 0.5})
    pm, d, plant, _ = _standing(robot, trot_sprint, 1.0)
    pm.model.opt.gravity[:] = 0.0
    d.qpos[2] = 1.0
    q = d.qpos[pm.qpos_adr].copy()
    # The kp and the kd terms both push the same way, each alone beyond the limit.
    plant.command(q + 0.5, np.full(12, 5.0), np.full(12, 20.0), np.full(12, 1.0))
    plant.advance()
    tau = plant.state()[2]
    np.testing.assert_allclose(np.abs(tau), 0.5, rtol=1e-9)


def test_reply_latency_and_seeded_encoder_noise(robot, trot_sprint):
    pm = PhysicsModel(robot)
    d, _ = start_state(pm, trot_sprint)
    plant = Plant(pm, d, 200.0, reply_latency=2, encoder_noise=0.0)
    plant.set_mode(ALL, True)
    q0 = d.qpos[pm.qpos_adr].copy()
    states = [plant.state()[0]]
    for k in range(6):
        plant.command(q0 + 0.02 * k, np.zeros(12), np.full(12, 20.0), np.full(12, 0.5))
        plant.advance()
        states.append(plant.state()[0])
        np.testing.assert_array_equal(plant.reply()[0], states[max(0, len(states) - 3)])

    def noisy(seed):
        pm2 = PhysicsModel(robot)
        d2, _ = start_state(pm2, trot_sprint)
        p = Plant(pm2, d2, 200.0, seed=seed)
        out = []
        for _ in range(400):
            a, b = p.reply()[0], p.reply()[0]
            np.testing.assert_array_equal(a, b)  # one draw per tick, however often asked
            out.append(a - p.state()[0])
            p.advance()
        return np.array(out)

    n0, n0b, n1 = noisy(0), noisy(0), noisy(1)
    np.testing.assert_array_equal(n0, n0b)
    assert not np.array_equal(n0, n1)
    std = robot.actuator.encoder_noise
    assert np.std(n0) == pytest.approx(std, rel=0.05)  # 4800 draws: std within ~2 %
    assert abs(np.mean(n0)) < 0.1 * std


def test_physics_result_and_cli_carry_the_feasibility_and_convergence(robot, trot_sprint,
                                                                      capsys):
    from firmware_tools.cli import main

    res = physics_check(trot_sprint, robot, cycles=2)
    d = res.to_dict()
    for key in ("peak_torque", "peak_torque_ratio", "saturated", "peak_joint_speed",
                "joint_speed_p95", "airborne", "slip_median", "slip_max", "impact"):
        assert isinstance(d[key], float) and math.isfinite(d[key]), key
    assert 0 < d["peak_torque_ratio"] <= 1.0 + 1e-12 and 1.0 < d["impact"]
    # exit 1: the trot is not static walking (its verdict), though it converges
    assert main(["physics", "trot-sprint", "--cycles", "2", "--json", "--convergence"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["peak_joint_speed"] == pytest.approx(d["peak_joint_speed"], rel=1e-9)
    conv = out["convergence"]
    assert conv["passed"] and conv["tolerance"] == 0.1 and conv["fine"]["speed"] > 0
    assert conv["speed_diff"] == pytest.approx(
        abs(conv["fine"]["speed"] - d["speed"]) / d["speed"], rel=1e-9)
    assert main(["physics", "trot-sprint", "--cycles", "2"]) == 1
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].startswith("feasibility: peak torque") and "impact" in lines[1]


@pytest.mark.parametrize("name", ["trot-sprint", "trot-rotation", "sprint-dynamic",
                                  "rotation-dynamic"])
def test_the_trots_and_shipped_gaits_converge_at_half_the_timestep(robot, name):
    from firmware_tools.model.gait import load_gait
    from tests.conftest import GAITS

    c = convergence(load_gait(GAITS / f"{name}.yaml", robot), robot, cycles=20)
    assert c.passed, c.format()
    assert c.speed_diff <= 0.10 and c.ratio_diff <= 0.10
