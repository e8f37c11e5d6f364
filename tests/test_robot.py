"""RobotDescription: loading, field errors, and a content hash stable across formatting."""

from __future__ import annotations

import copy

import pytest
import yaml

from firmware_tools.io.errors import FileFormatError
from firmware_tools.model.robot import DEFAULT_ROBOT_PATH, load_robot, robot_from_dict


@pytest.fixture
def raw():
    return yaml.safe_load(DEFAULT_ROBOT_PATH.read_text())


def test_default_robot_is_spec_section_1(robot):
    assert (robot.l1, robot.l2, robot.l3) == (0.04, 0.08, 0.1)
    assert (robot.r1, robot.r2) == (0.1, 0.06)
    assert robot.alpha == pytest.approx(0.785398163397)
    assert robot.q_min == (-1.0, -1.2, 0.2) and robot.q_max == (1.0, 1.5, 2.6)
    assert (robot.r_e, robot.d_zs, robot.z_tol, robot.dt, robot.t_max) == (
        0.012, 0.006, 0.002, 0.005, 10.0)
    assert (robot.level_tol, robot.slip_tol) == (0.003, 0.003)


def test_hash_ignores_formatting_but_not_values(tmp_path, raw, robot):
    p = tmp_path / "r.yaml"
    p.write_text(yaml.safe_dump(raw, default_flow_style=True))  # same values, other text
    assert load_robot(p).sha256 == robot.sha256
    other = copy.deepcopy(raw)
    other["geometry"]["l3"] = 0.101
    assert robot_from_dict(other).sha256 != robot.sha256
    renamed = copy.deepcopy(raw)
    renamed["name"] = "twin"
    assert robot_from_dict(renamed).sha256 == robot.sha256  # the name is not content


@pytest.mark.parametrize(
    ("edit", "field", "words"),
    [
        (lambda d: d["geometry"].pop("l2"), "geometry.l2", "missing"),
        (lambda d: d["geometry"].update(l4=1), "geometry.l4", "unknown key"),
        (lambda d: d["contact"].update(d_zs=0.02), "contact.d_zs", "below contact.r_e"),
        (lambda d: d["motor"].update(v_m=-1), "motor.v_m", "> 0"),
        (lambda d: d["motor"].update(q_min=[0, 0]), "motor.q_min", "3 numbers"),
        (lambda d: d["motor"].update(q_max=[1, -2, 2]), "motor.q_min[1]", "below"),
        (lambda d: d.update(format="x"), "format", "firmware-tools/robot@1"),
    ],
)
def test_field_errors(raw, edit, field, words):
    edit(raw)
    with pytest.raises(FileFormatError) as err:
        robot_from_dict(raw, "r.yaml")
    assert str(err.value).startswith(f"r.yaml: {field}:") and words in str(err.value)


def test_hardware_sections_are_not_part_of_the_hash(raw, robot):
    other = copy.deepcopy(raw)
    other["servos"]["joints"]["FL"][0][1] = 42
    other["actuator"]["run_kp"] = 30.0
    r2 = robot_from_dict(other)
    assert r2.sha256 == robot.sha256
    assert r2.servo_map.joints[0] == ("can0", 42) and r2.actuator.run_kp == 30.0


def test_default_servo_map(robot):
    m = robot.servo_map
    assert m.master_id == 0 and list(m.channels) == ["can0"]
    assert m.channels["can0"].bitrate == 1_000_000
    assert [sid for _, sid in m.joints] == list(range(1, 13))
    assert m.describe(4) == "FR q2 (id 5 on can0)"


@pytest.mark.parametrize(
    ("edit", "field", "words"),
    [
        (lambda d: d["servos"]["joints"]["FR"].__setitem__(0, ["can0", 1]), "servos.joints.FR[0]",
         "already FL q1"),
        (lambda d: d["servos"]["joints"]["RL"].__setitem__(2, ["can9", 9]), "servos.joints.RL[2]",
         "not in servos.channels"),
        (lambda d: d["servos"].update(master_id=5), "servos.joints.FR[1]", "is the master id"),
        (lambda d: d["servos"]["joints"]["RR"].__setitem__(1, ["can0", 0]), "servos.joints.RR[1]",
         "must be in [1, 2047]"),
        (lambda d: d["servos"]["joints"].pop("FL"), "servos.joints.FL", "missing"),
        (lambda d: d["actuator"].update(run_kp=900.0), "actuator.run_kp", "encodable range"),
        (lambda d: d["actuator"].update(kd=[5, 0]), "actuator.kd", "low < high"),
        (lambda d: d["actuator"].update(gain=1), "actuator.gain", "unknown key"),
    ],
)
def test_hardware_field_errors(raw, edit, field, words):
    edit(raw)
    with pytest.raises(FileFormatError) as err:
        robot_from_dict(raw, "r.yaml")
    assert str(err.value).startswith(f"r.yaml: {field}:"), str(err.value)
    assert words in str(err.value)


def test_every_shipped_robot_file_loads():
    from firmware_tools.io.paths import packaged

    files = sorted(packaged("robot.yaml").parent.glob("robot*.yaml"))
    assert len(files) >= 3  # robot, robot-cybergear, robot-mixed
    for f in files:
        assert load_robot(f).source == f


def _cut_after(text: str, line_start: str) -> str:
    """``text`` cut short just after the line that starts with ``line_start``."""
    at = text.index("\n" + line_start) + 1
    return text[: text.index("\n", at) + 1]


@pytest.mark.parametrize(("cut_after", "field", "words"), [
    ("  kd: ", "actuator.run_kp", "an actuator section needs run_kp, run_kd, damping_kd, "
     "reply_timeout"),
    ("  run_kd: ", "actuator.damping_kd", "an actuator section needs"),
    ("  torque_limit: ", "actuator.armature", "the physical servo's figures"),
    ("  command_latency: ", "actuator.reply_latency", "or leave them all out"),
    ("  z_tol: ", "contact.level_tol", "the contact section needs every one of"),
    ("  l2: ", "geometry.l3", "firmware-tools init DIR"),
    ("  femur: ", "links.tibia", "a links section weighs every one of"),
])
def test_a_file_cut_short_inside_a_section_is_refused_naming_the_missing_field(
        tmp_path, cut_after, field, words):
    f = tmp_path / "robot.yaml"
    f.write_text(_cut_after(DEFAULT_ROBOT_PATH.read_text(), cut_after))
    with pytest.raises(FileFormatError) as err:
        load_robot(f)
    assert str(err.value).startswith(f"{f}: {field}: missing: ") and words in str(err.value)
    assert "\n" not in str(err.value)


def test_optional_sections_may_be_left_out_or_given_empty(raw, robot):
    assert "physics" not in raw
    for section in ("servos", "actuator", "links"):
        del raw[section]
        assert robot_from_dict(copy.deepcopy(raw)).sha256 == robot.sha256, section
    given = robot_from_dict(dict(raw, actuator={}, links={}))
    assert given.actuator.run_kp == 20.0 and given.links.per_leg == 0.0  # the defaults
    # physics and the per-link com keep their per-field defaults
    part = robot_from_dict(dict(raw, physics={"max_flight": 0.1}))
    assert part.static_bounds.max_outside_support == 0.05


@pytest.mark.parametrize(("section", "key", "value", "words"), [
    ("geometry", "alpha", -0.05, "geometry.alpha: -0.05 rad is outside [0, π/2] rad"),
    ("geometry", "alpha", 1.6, "the front legs back at the rear ones"),
    ("geometry", "alpha", 45, "in degrees? give radians (45° = 0.7854 rad)"),
    ("contact", "z_tol", -0.001, "contact.z_tol: must be >= 0, got -0.001"),
    ("contact", "level_tol", 0, "contact.level_tol: must be > 0, got 0"),
    ("contact", "slip_tol", 0.0, "contact.slip_tol: must be > 0"),
    ("contact", "d_zs", 0, "contact.d_zs: must be > 0"),
    ("actuator", "run_kp", 0, "actuator.run_kp: must be > 0"),
    ("actuator", "damping_kd", 0.0, "actuator.damping_kd: must be > 0"),
    ("actuator", "reply_timeout", 0, "actuator.reply_timeout: must be > 0"),
])
def test_figures_outside_their_physical_range_are_refused(raw, section, key, value, words):
    raw[section][key] = value
    with pytest.raises(FileFormatError) as err:
        robot_from_dict(raw, "r.yaml")
    assert str(err.value).startswith(f"r.yaml: {section}.{key}: ") and words in str(err.value)


@pytest.mark.parametrize(("section", "key", "value"), [
    ("geometry", "alpha", 0.0), ("geometry", "alpha", 1.5707963267948966),
    ("contact", "z_tol", 0.0),  # the report's strict touch-down rule (SPEC §1)
    ("actuator", "run_kd", 0.0), ("actuator", "stance_feedforward", 0.0),
])
def test_the_ends_of_the_physical_ranges_are_accepted(raw, section, key, value):
    raw[section][key] = value
    r = robot_from_dict(raw)
    got = getattr(r.actuator, key) if section == "actuator" else getattr(r, key)
    assert got == value
