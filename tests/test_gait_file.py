"""SPEC §4 gait files: every validation error names its field; saves are atomic and exact."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml

from firmware_tools.io.errors import FileFormatError
from firmware_tools.model.gait import GAIT_FORMAT, gait_from_dict, load_gait, stance_run


@pytest.fixture
def data(trot_sprint):
    return copy.deepcopy(trot_sprint.to_dict())


def check(data, robot, field, words):
    with pytest.raises(FileFormatError) as err:
        gait_from_dict(data, "g.yaml", robot)
    msg = str(err.value)
    assert msg.startswith(f"g.yaml: {field}:"), msg
    assert words in msg, msg
    assert "\n" not in msg


def test_wrong_format_tag(data, robot):
    data["format"] = "firmware-tools/gait@0"
    check(data, robot, "format", GAIT_FORMAT)


def test_a_leg_missing(data, robot):
    del data["legs"]["RL"]
    check(data, robot, "legs.RL", "missing")


def test_unknown_leg(data, robot):
    data["legs"]["XX"] = data["legs"]["FL"]
    check(data, robot, "legs.XX", "unknown key")


def test_ragged_leg_lengths(data, robot):
    data["legs"]["FR"] = data["legs"]["FR"][:-1]
    check(data, robot, "legs.FR", "ragged")


def test_ragged_waypoint(data, robot):
    data["legs"]["RR"][2] = data["legs"]["RR"][2][:2]
    check(data, robot, "legs.RR[2]", "3 numbers")


def test_length_differs_from_rp(data, robot):
    data["rp"] = data["rp"] + [False]
    check(data, robot, "rp", "has 8 entries but each leg has 7 waypoints")


@pytest.mark.parametrize(
    ("rp", "words"),
    [
        ([True, False, True, True, False, False, False], "exactly one cyclic run"),
        ([True, False, False, False, False, False, False], "at least two"),
        ([True] * 7, "at least one false"),
        ([False] * 7, "run of true"),
    ],
)
def test_rp_pattern(data, robot, rp, words):
    data["rp"] = rp
    check(data, robot, "rp", words)


def test_cyclic_run_across_the_end_is_one_run():
    assert stance_run([True, False, False, True]) == (3, 0)
    assert stance_run([False, True, True, False]) == (1, 2)


def test_rp_entry_not_a_boolean(data, robot):
    data["rp"][3] = "yes"
    check(data, robot, "rp[3]", "true or false")


def test_joint_outside_limits(data, robot):
    data["legs"]["FR"][1][1] = 1.7
    check(data, robot, "legs.FR[1][1]", "q2 = 1.7 outside its joint limits [-1.2, 1.5]")


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), "abc", None])
def test_non_finite_or_not_a_number(data, robot, bad):
    data["legs"]["RL"][0][2] = bad
    check(data, robot, "legs.RL[0][2]", "must be")


def test_robot_geometry_differs(data, robot):
    data["robot"]["sha256"] = "0" * 64
    data["robot"]["geometry_sha256"] = "1" * 64
    check(data, robot, "robot.geometry_sha256", "has another leg geometry (geometry_sha256 "
          "111111111111…, this robot's")


def test_bad_event_and_name(data, robot):
    d = copy.deepcopy(data)
    d["event"] = "walk"
    check(d, robot, "event", "sprint, rotation")
    data["name"] = ""
    check(data, robot, "name", "non-empty")


def test_yaml_syntax_error_names_file_and_line(tmp_path, robot):
    p = tmp_path / "bad.yaml"
    p.write_text("format: firmware-tools/gait@1\nlegs: [1, 2\n")
    with pytest.raises(FileFormatError, match=r"bad\.yaml: line \d+: not valid YAML"):
        load_gait(p, robot)
    with pytest.raises(FileFormatError, match="no such file"):
        load_gait(tmp_path / "nope.yaml", robot)


def test_round_trip_is_exact_and_keeps_extra_keys(tmp_path, trot_sprint, robot):
    d = trot_sprint.to_dict()
    d["notes"] = {"by": "test", "list": [1, 2]}
    g = gait_from_dict(d, None, robot)
    out = g.save(tmp_path / "sub" / "g.yaml")
    back = load_gait(out, robot)
    np.testing.assert_array_equal(back.waypoints, trot_sprint.waypoints)
    assert back.rp == trot_sprint.rp
    assert back.extra == {"notes": {"by": "test", "list": [1, 2]}}
    assert yaml.safe_load(out.read_text())["format"] == GAIT_FORMAT
    assert [p.name for p in out.parent.iterdir()] == ["g.yaml"]  # no temp file left


def test_failed_save_leaves_the_old_file(tmp_path, trot_sprint, monkeypatch):
    target = tmp_path / "g.yaml"
    target.write_text("old")
    import firmware_tools.io.fileio as fio

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(fio.os, "replace", boom)
    with pytest.raises(OSError):
        trot_sprint.save(target)
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["g.yaml"]
