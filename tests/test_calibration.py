"""Calibration: recovers hidden mountings; refuses bad jigs, moving legs and bad files."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from firmware_tools.calibration.file import (
    Calibration,
    calibration_from_dict,
    load_calibration,
    random_mounting,
)
from firmware_tools.calibration.jig import jig_from_dict, load_jig
from firmware_tools.calibration.procedure import CalibrationRefused, CalibrationSettings, calibrate
from firmware_tools.io.errors import FileFormatError
from firmware_tools.servos.canbus import ServoBus
from hil.emulator import EmulatedRobot
from hil.operator import EmulatedOperator
from tests.test_cli import cli

FAST = CalibrationSettings(samples=3, sample_interval=0.0)


@pytest.fixture(scope="module")
def rig(robot):
    emu = EmulatedRobot(robot.servo_map, robot.actuator, Calibration.identity(robot)).start()
    bus = ServoBus.open(robot.servo_map, robot.actuator, interface="virtual",
                        channels=emu.bus_channels())
    yield emu, bus
    bus.close()
    emu.stop()


def test_recovers_200_random_mountings(rig, robot):
    emu, bus = rig
    jig = load_jig(None, robot)
    rng = np.random.default_rng(2026)
    worst = 0.0
    for _ in range(200):
        truth = random_mounting(rng, robot)  # offsets within ±pi/2, random signs
        emu.mounting = truth
        op = EmulatedOperator(emu, robot, rng)  # default placement noise (0.5 mm)
        cal = calibrate(bus, robot, jig, op, [0, 1, 2, 3], FAST).calibration
        assert np.array_equal(cal.sign, truth.sign)
        worst = max(worst, float(np.abs(cal.offset - truth.offset).max()))
    assert worst < 0.002, worst


def test_jig_that_leaves_a_joint_near_zero_is_refused_naming_it(rig, robot):
    emu, bus = rig
    emu.mounting = random_mounting(np.random.default_rng(1), robot)
    data = yaml.safe_load(open(load_jig(None, robot).source))
    for mark in data["marks"]["RL"]:
        mark[0] = 0.01  # RL q1 hardly leaves zero on any mark
    jig = jig_from_dict(data, "flat.yaml", robot)
    op = EmulatedOperator(emu, robot, np.random.default_rng(0))
    with pytest.raises(CalibrationRefused, match=r"RL q1: the jig's marks do not move it"):
        calibrate(bus, robot, jig, op, [0, 1, 2, 3], FAST)


def test_a_leg_that_moves_while_sampling_is_refused(rig, robot):
    emu, bus = rig
    emu.mounting = random_mounting(np.random.default_rng(2), robot)
    op = EmulatedOperator(emu, robot, np.random.default_rng(0), wobble=(1, 2, 0.004))
    with pytest.raises(CalibrationRefused, match=r"FR q3 moved .* mrad while sampling the zero"):
        calibrate(bus, robot, load_jig(None, robot), op, [0, 1, 2, 3], FAST)


def test_placement_far_off_the_marks_is_refused(rig, robot):
    emu, bus = rig
    emu.mounting = random_mounting(np.random.default_rng(3), robot)
    op = EmulatedOperator(emu, robot, np.random.default_rng(0), placement_noise=0.02)
    with pytest.raises(CalibrationRefused, match=r"best residual .* mm .* exceeds 3\.0 mm"):
        calibrate(bus, robot, load_jig(None, robot), op, [0, 1, 2, 3], FAST)


def test_calibration_file_round_trip_and_conversion(tmp_path, robot):
    cal = random_mounting(np.random.default_rng(4), robot)
    q = np.random.default_rng(5).uniform(-1, 1, (7, 4, 3))
    np.testing.assert_allclose(cal.to_model(cal.to_raw(q)), q, atol=1e-12)
    path = cal.save(tmp_path / "c.yaml")
    back = load_calibration(path, robot)
    np.testing.assert_array_equal(back.offset, cal.offset)
    np.testing.assert_array_equal(back.sign, cal.sign)


@pytest.mark.parametrize(
    ("edit", "words"),
    [
        (lambda d: d.update(format="firmware-tools/calibration@0"), "format: expected"),
        (lambda d: d["robot"].update(calibration_sha256="0" * 64),
         "robot.calibration_sha256: made for robot"),
        (lambda d: d["legs"]["FR"]["sign"].__setitem__(1, 0.5), "legs.FR.sign[1]: q2: a sign"),
        (lambda d: d["legs"].pop("RR"), "legs.RR: missing"),
        (lambda d: d["legs"]["FL"]["offset"].__setitem__(0, float("nan")),
         "legs.FL.offset[0]: must be finite"),
    ],
)
def test_damaged_or_foreign_files_are_refused(robot, edit, words):
    d = random_mounting(np.random.default_rng(6), robot).to_dict()
    edit(d)
    with pytest.raises(FileFormatError) as err:
        calibration_from_dict(d, "c.yaml", robot)
    assert words in str(err.value) and "\n" not in str(err.value)


def test_cli_calibration_matches_the_hidden_truth_and_keeps_a_backup(tmp_path, robot):
    truth = tmp_path / "T.yaml"
    random_mounting(np.random.default_rng(11), robot).save(truth)
    out = tmp_path / "C.yaml"
    args = ("calibrate", "--bus", "virtual", "--emulator-truth", str(truth), "--out", str(out))
    res = cli(*args)
    assert res.returncode == 0, res.stderr
    t, c = load_calibration(truth), load_calibration(out, robot)
    assert np.array_equal(t.sign, c.sign) and np.abs(t.offset - c.offset).max() < 0.002
    assert "FL q1" in res.stdout and "mark 2" in res.stdout
    first = out.read_text()
    assert cli(*args).returncode == 0
    assert (tmp_path / "C.yaml.bak").read_text() == first
    # verify: the round trip only, nothing written
    before = out.read_text()
    res = cli("calibrate", "--bus", "virtual", "--emulator-truth", str(truth), "--verify",
              str(out))
    assert res.returncode == 0
    assert res.stdout.splitlines()[-1].startswith("verdict: PASS (exit 0): largest foot "
                                                  "residual ")
    assert out.read_text() == before
    # only some legs: the others come from the existing file
    res = cli(*args, "--legs", "FL,RR")
    assert res.returncode == 0, res.stderr


def test_failed_calibration_leaves_the_old_file(tmp_path, robot):
    out = tmp_path / "C.yaml"
    out.write_text("precious\n")
    jig = yaml.safe_load(open(load_jig(None, robot).source))
    for mark in jig["marks"]["FL"]:
        mark[1] = 0.0
    bad = tmp_path / "jig.yaml"
    bad.write_text(yaml.safe_dump(jig))
    res = cli("calibrate", "--bus", "virtual", "--jig", str(bad), "--out", str(out))
    assert res.returncode == 2
    assert "FL q2" in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert out.read_text() == "precious\n" and not (tmp_path / "C.yaml.bak").exists()


def test_foreign_calibration_refused_on_the_command_line(tmp_path, robot):
    d = random_mounting(np.random.default_rng(6), robot).to_dict()
    d["legs"]["FR"]["sign"][1] = 0.5
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(d))
    res = cli("calibrate", "--bus", "virtual", "--verify", str(p))
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and "legs.FR.sign[1]" in res.stderr


class LazyOperator(EmulatedOperator):
    """Presses Enter at the second mark of FR without moving the foot."""

    def mark(self, leg, index, q, foot):
        if (leg, index) == (1, 1):
            return
        super().mark(leg, index, q, foot)


def test_a_foot_that_did_not_move_since_the_last_mark_is_refused_as_such(rig, robot):
    emu, bus = rig
    emu.mounting = random_mounting(np.random.default_rng(5), robot)
    op = LazyOperator(emu, robot, np.random.default_rng(0))
    with pytest.raises(CalibrationRefused,
                       match=r"the FR foot did not move since mark FR 0 .*place it on mark FR 1"):
        calibrate(bus, robot, load_jig(None, robot), op, [0, 1, 2, 3], FAST)
