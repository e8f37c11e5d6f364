"""Fingerprints (issue 25 item 2): a file says what it depends on, and no more.

A gait depends on the leg geometry (``geometry_sha256``), a calibration on the servo map
and the geometry (``calibration_sha256``), a robustness report on the whole model
(``sha256``). A robot that differs elsewhere (a motor's mass) keeps them, with one
warning line; one that differs there refuses them with what to do. Old files, without
the new keys, still load (model/fingerprint.py, docs/DECISIONS.md "Fingerprints")."""

from __future__ import annotations

import copy
import warnings

import numpy as np
import pytest
import yaml

from firmware_tools.calibration.file import Calibration, calibration_from_dict, load_calibration
from firmware_tools.cli import main
from firmware_tools.io.errors import FileFormatError, OtherRobotWarning
from firmware_tools.model.gait import gait_from_dict, load_gait
from firmware_tools.model.robot import DEFAULT_ROBOT_PATH, load_robot, robot_from_dict
from tests.conftest import GAITS

SHIPPED = "869d94a2fc3afbf21064804a608f281c14696fbc77f0e4122538a65596a8cce3"


def robot_data(name="default", **changes):
    """The default robot's YAML, with ``changes`` ({"mass.m_motor": 0.317, ...})."""
    data = copy.deepcopy(yaml.safe_load(DEFAULT_ROBOT_PATH.read_text()))
    data["name"] = name
    for key, value in changes.items():
        section, field = key.split(".")
        data.setdefault(section, {})[field] = value
    return data


def write_robot(tmp_path, name, **changes):
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(robot_data(name, **changes)))
    return path


@pytest.fixture
def heavy(tmp_path):
    """A CyberGear's motor mass on the default robot's legs: only the full fingerprint
    changes."""
    return write_robot(tmp_path, "heavy", **{"mass.m_motor": 0.317})


@pytest.fixture
def long_femur(tmp_path):
    return write_robot(tmp_path, "long-femur", **{"geometry.l2": 0.11})


def lines(text):
    return [x for x in text.strip().splitlines() if x]


def shipped(name):
    return yaml.safe_load((GAITS / f"{name}.yaml").read_text())


# ------------------------------------------------------------------- the fingerprints


def test_each_fingerprint_covers_what_it_says(robot):
    assert robot.sha256 == SHIPPED == shipped("sprint")["robot"]["sha256"]  # unchanged
    assert shipped("sprint")["robot"]["geometry_sha256"] == robot.geometry_sha256
    heavy = robot_from_dict(robot_data(**{"mass.m_motor": 0.317}))
    assert heavy.sha256 != robot.sha256
    assert (heavy.geometry_sha256, heavy.calibration_sha256) == \
        (robot.geometry_sha256, robot.calibration_sha256)
    for key in ("contact.z_tol", "simulation.dt", "motor.v_m"):
        other = robot_from_dict(robot_data(**{key: 0.003 if key != "motor.v_m" else 5.0}))
        assert other.sha256 != robot.sha256 and \
            other.geometry_sha256 == robot.geometry_sha256, key
    # the joint limits are checked waypoint by waypoint, not fingerprinted
    wider = robot_from_dict(robot_data(**{"motor.q_max": [1.6, 1.6, 2.8]}))
    assert wider.sha256 != robot.sha256 and wider.geometry_sha256 == robot.geometry_sha256
    femur = robot_from_dict(robot_data(**{"geometry.l2": 0.11}))
    assert femur.geometry_sha256 != robot.geometry_sha256
    assert femur.calibration_sha256 != robot.calibration_sha256
    # the servo map is the calibration's, not the gait's; bitrates and gains are neither
    cg = load_robot(GAITS / "robot-cybergear.yaml")
    assert (cg.sha256, cg.geometry_sha256) == (robot.sha256, robot.geometry_sha256)
    assert cg.calibration_sha256 != robot.calibration_sha256
    data = robot_data()
    data["servos"] = {"channels": {"can0": {"bitrate": 500000}},
                      "joints": {leg: [["can0", 3 * i + j + 1] for j in range(3)]
                                 for i, leg in enumerate(("FL", "FR", "RL", "RR"))}}
    data["actuator"] = {"run_kp": 12.0, "run_kd": 0.4, "damping_kd": 1.0,
                        "reply_timeout": 0.004}
    assert robot_from_dict(data).calibration_sha256 == robot.calibration_sha256
    data["servos"]["joints"]["RR"][2][1] = 13
    assert robot_from_dict(data).calibration_sha256 != robot.calibration_sha256


def test_files_record_the_fingerprints_they_depend_on(robot, trot_sprint):
    assert trot_sprint.to_dict()["robot"] == {"name": "default", "sha256": robot.sha256,
                                              "geometry_sha256": robot.geometry_sha256}
    assert Calibration.identity(robot).to_dict()["robot"] == {
        "name": "default", "sha256": robot.sha256,
        "calibration_sha256": robot.calibration_sha256}


@pytest.mark.parametrize("key", ["sha256", "geometry_sha256", "calibration_sha256"])
def test_a_damaged_fingerprint_is_refused_naming_it(robot, trot_sprint, key):
    d = copy.deepcopy(trot_sprint.to_dict())  # to_dict shares the session gait's dicts
    d["robot"][key] = "B9E0"
    with pytest.raises(FileFormatError, match=rf"g\.yaml: robot\.{key}: must be 64 "
                       "lowercase hex digits"):
        gait_from_dict(d, "g.yaml", robot)


# ------------------------------------------------------- a mass change keeps them all


def test_a_mass_change_keeps_the_calibration_and_evaluates_with_one_warning(
        tmp_path, robot, heavy, capsys):
    cal = Calibration.identity(robot).save(tmp_path / "cal.yaml")  # made on the default
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        back = load_calibration(cal, load_robot(heavy))
    np.testing.assert_array_equal(back.offset, 0.0)
    assert len(said) == 1 and said[0].category is OtherRobotWarning
    assert "calibration_sha256" in str(said[0].message)

    assert main(["evaluate", "sprint", "--robot", str(heavy)]) == 0
    out, err = capsys.readouterr()
    assert out.startswith("sprint: score +")
    assert len(lines(err)) == 1, err
    line = lines(err)[0]
    assert line.startswith("warning: ") and "sprint.yaml: made for robot 'default' " \
        f"({SHIPPED[:12]}…), used on robot 'heavy' ({load_robot(heavy).sha256[:12]}…)" in line
    assert f"same leg geometry (geometry_sha256 {robot.geometry_sha256[:12]}…)" in line


def test_a_mass_change_plays_the_gait_on_the_physics(heavy, capsys):
    """Played and judged (the shipped sprint hops: its verdict is FAIL, exit 1), not
    refused (exit 2)."""
    # the hopping sprint: exit 1 is its own FAIL verdict (static walking), not a refusal
    assert main(["physics", "sprint-dynamic", "--robot", str(heavy), "--cycles", "1"]) == 1
    out, err = capsys.readouterr()
    assert lines(out)[-1].startswith("verdict: FAIL (exit 1)")
    assert len(lines(err)) == 1 and lines(err)[0].startswith("warning: ") \
        and "used on robot 'heavy'" in err, err


def test_upload_force_on_another_mass_says_each_thing_once(tmp_path, robot, heavy, capsys):
    """The gait is read twice by upload: its warning is said once. The calibration (made
    on the default robot) is kept; the report, made on the default robot, is not this
    robot's: --force installs it with that warning."""
    cal = Calibration.identity(robot).save(tmp_path / "cal.yaml")
    args = ["upload", "sprint-dynamic", "--robot", str(heavy), "--calibration", str(cal),
            "--store", str(tmp_path / "store")]
    assert main([*args, "--force"]) == 0
    err = lines(capsys.readouterr().err)
    assert len(err) == 3, err
    assert sum("sprint-dynamic.yaml: made for robot 'default'" in x for x in err) == 1
    assert sum("cal.yaml: made for robot 'default'" in x for x in err) == 1
    assert "evaluation.robustness: records no robot, so it is read as made on the gait's " \
        "robot" in err[2] and err[2].startswith("warning: installed with --force")
    assert (tmp_path / "store" / "sprint-dynamic.yaml").exists()


# ---------------------------------------------- the robustness report is this robot's


def report_made_on(tmp_path, robot, made_on):
    """trot-rotation with a passing report made on ``made_on`` (None: no key)."""
    from tests.test_upload import with_report

    path = with_report(tmp_path, robot, success=0.9)
    if made_on is not None:
        d = yaml.safe_load(path.read_text())
        d["evaluation"]["robustness"]["robot"] = {"name": made_on.name,
                                                  "sha256": made_on.sha256}
        path.write_text(yaml.safe_dump(d))
    return path


def test_upload_refuses_a_report_made_on_another_robot(tmp_path, robot, heavy, capsys):
    cal = Calibration.identity(robot).save(tmp_path / "cal.yaml")
    other = load_robot(heavy)

    def upload(path, robot_file=None):
        args = ["upload", str(path), "--calibration", str(cal), "--store",
                str(tmp_path / "store")] + (["--robot", str(robot_file)] if robot_file else [])
        code = main(args)
        return code, lines(capsys.readouterr().err)

    path = report_made_on(tmp_path, robot, other)
    code, err = upload(path)  # on the default robot: the report is heavy's
    assert code == 2 and len(err) == 1, err
    assert f"{path}: evaluation.robustness.robot: made on robot 'heavy' " \
        f"({other.sha256[:12]}…), not this robot 'default' ({robot.sha256[:12]}…): its " \
        "figures are another robot's" in err[0]
    assert err[0].endswith(f"make it again on this robot: `firmware-tools robustness {path} "
                           "--write` (or upload --force)")
    assert not (tmp_path / "store" / "rob.yaml").exists()
    code, err = upload(path, heavy)  # on heavy: its own report; gait and calibration warn
    assert code == 0 and len(err) == 2, err
    assert all(x.startswith("warning: ") and "used on robot 'heavy'" in x for x in err)
    assert (tmp_path / "store" / "rob.yaml").exists()


def test_a_report_without_its_robot_is_the_gaits_robots(tmp_path, robot, heavy, capsys):
    """Made before reports recorded their robot: read as made on the gait's robot (the
    only robot `robustness --write` and `optimise --recheck` accepted then)."""
    cal = Calibration.identity(robot).save(tmp_path / "cal.yaml")
    path = report_made_on(tmp_path, robot, None)
    store = ["--calibration", str(cal), "--store", str(tmp_path / "store")]
    assert main(["upload", str(path), *store, "--robot", str(heavy)]) == 2
    err = lines(capsys.readouterr().err)
    assert len(err) == 3 and all(x.startswith("warning: ") for x in err[:2]), err
    assert "evaluation.robustness: records no robot, so it is read as made on the gait's " \
        "robot" in err[2] and "`firmware-tools robustness" in err[2]
    assert main(["upload", str(path), *store]) == 0  # on the gait's own robot: as before
    assert capsys.readouterr().err == ""


def test_the_report_records_the_robot_it_was_made_on(robot):
    from firmware_tools.physics.robustness import RobustnessReport

    rep = RobustnessReport("g", "sprint", 20, 1, robot={"name": "x", "sha256": robot.sha256})
    assert rep.to_dict()["robot"] == {"name": "x", "sha256": robot.sha256}
    assert "robot" not in RobustnessReport("g", "sprint", 20, 1).to_dict()


# ---------------------------------------------------- another geometry refuses them


def test_another_geometry_refuses_the_gait_saying_what_to_do(long_femur, capsys):
    assert main(["evaluate", "sprint", "--robot", str(long_femur)]) == 2
    err = lines(capsys.readouterr().err)
    assert len(err) == 1, err
    assert "sprint.yaml: robot.geometry_sha256: made for robot 'default'" in err[0]
    assert "but this robot 'long-femur'" in err[0] and "has another leg geometry" in err[0]
    assert "its waypoints would put the feet elsewhere; remake it for this robot " \
        "(`firmware-tools trot` or `crawl`" in err[0]


def test_another_geometry_or_servo_map_refuses_the_calibration(tmp_path, robot, long_femur):
    d = Calibration.identity(robot).to_dict()
    with pytest.raises(FileFormatError, match=r"c\.yaml: robot\.calibration_sha256: made for "
                       r"robot 'default' .* has another servo map and leg geometry .* "
                       r"calibrate this robot: `firmware-tools calibrate`"):
        calibration_from_dict(d, "c.yaml", load_robot(long_femur))
    with pytest.raises(FileFormatError, match="robot.calibration_sha256: made for robot"):
        calibration_from_dict(d, "c.yaml", load_robot(GAITS / "robot-cybergear.yaml"))


# -------------------------------------------------------------- old files still load


def old_gait(tmp_path, **robot_record):
    d = shipped("sprint")
    del d["robot"]["geometry_sha256"]
    d["robot"].update(robot_record)
    path = tmp_path / "old.yaml"
    path.write_text(yaml.safe_dump(d))
    return path


def load_warned(path, robot, loader=load_gait):
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        obj = loader(path, robot)
    return obj, [str(w.message) for w in said if w.category is OtherRobotWarning]


def test_an_old_gait_for_the_shipped_robot_knows_its_geometry(tmp_path, robot, heavy,
                                                              long_femur):
    path = old_gait(tmp_path)
    assert load_warned(path, robot)[1] == []  # the same robot: as before
    _, said = load_warned(path, load_robot(heavy))
    assert len(said) == 1 and "the same leg geometry" in said[0]
    with pytest.raises(FileFormatError, match=r"old\.yaml: robot\.sha256: made for robot "
                       r"'default' .*, whose leg geometry \(b9e0d24521d5…\) is not this "
                       r"robot 'long-femur' .*: its waypoints would put the feet elsewhere"):
        load_gait(path, load_robot(long_femur))


def test_an_old_gait_of_an_unknown_robot_is_used_within_the_limits(tmp_path, robot):
    path = old_gait(tmp_path, name="mine", sha256="c" * 64)
    gait, said = load_warned(path, robot)
    assert gait.name == "sprint" and len(said) == 1
    assert "made for robot 'mine' (cccccccccccc…), written before files recorded " \
        "geometry_sha256, so its leg geometry cannot be checked: used on robot 'default'" \
        in said[0]
    d = yaml.safe_load(path.read_text())
    d["legs"]["FR"][2][1] = 1.6  # outside this robot's q2 limit
    path.write_text(yaml.safe_dump(d))
    with pytest.raises(FileFormatError, match=r"old\.yaml: legs\.FR\[2\]\[1\]: q2 = 1\.6 "
                       r"outside its joint limits \[-1\.2, 1\.5\] of robot 'default' \(the "
                       r"gait was made for robot 'mine'\)"):
        load_gait(path, robot)


def test_an_old_calibration_still_loads(tmp_path, robot, heavy, long_femur):
    d = Calibration.identity(robot).to_dict()
    del d["robot"]["calibration_sha256"]
    path = tmp_path / "old-cal.yaml"
    path.write_text(yaml.safe_dump(d))
    assert load_warned(path, robot, load_calibration)[1] == []  # the same robot: as before
    _, said = load_warned(path, load_robot(heavy), load_calibration)
    assert len(said) == 1 and "written before files recorded calibration_sha256" in said[0]
    assert "calibrate this robot: `firmware-tools calibrate`" in said[0]
    with pytest.raises(FileFormatError, match=r"robot\.sha256: made for robot 'default' .*, "
                       "whose leg geometry"):
        load_calibration(path, load_robot(long_femur))
