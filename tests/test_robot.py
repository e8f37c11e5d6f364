"""RobotDescription: loading, field errors, and a content hash stable across formatting."""

from __future__ import annotations

import copy

import pytest
import yaml

from firmware_tools.errors import FileFormatError
from firmware_tools.robot import DEFAULT_ROBOT_PATH, load_robot, robot_from_dict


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
