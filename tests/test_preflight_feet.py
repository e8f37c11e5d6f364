"""Pre-flight's feet test (issue 15 item 4): the calibration must fit the robot on the bus.

Before any motion the robot rests on its four feet, so the feet forward kinematics puts
at the calibrated readings lie below their hips and on one plane; a calibration made for
another mounting is refused before motor mode. Runs on the ideal servos (simulated time).
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml

from firmware_tools.calibration.file import Calibration, random_mounting
from firmware_tools.io.errors import FileFormatError
from firmware_tools.model import kinematics
from firmware_tools.model.robot import DEFAULT_ROBOT_PATH, robot_from_dict
from firmware_tools.runtime.loop import EXIT_FAULT, EXIT_OK, EXIT_PREFLIGHT, Runtime
from firmware_tools.runtime.plausibility import (
    DEFAULT_FEET_TOL,
    check_feet,
    check_feet_at_start,
    start_bounds,
)
from firmware_tools.runtime.settings import RuntimeSettings
from firmware_tools.runtime.supervisor import PreflightError
from hil.emulator import EmulatedRobot
from hil.ideal import IdealServos

FOLDED = np.tile((0.0, 0.6, 1.6), (4, 1))  # the emulators' rest pose


def robot_with_runtime(**values):
    data = copy.deepcopy(yaml.safe_load(DEFAULT_ROBOT_PATH.read_text()))
    data.setdefault("runtime", {}).update(values)
    return robot_from_dict(data, DEFAULT_ROBOT_PATH)


def mounting(robot, seed=5):
    return random_mounting(np.random.default_rng(seed), robot)


def flipped_sign(cal, leg, joint):
    sign = cal.sign.copy()
    sign[leg, joint] *= -1
    return Calibration(cal.offset.copy(), sign, cal.robot)


def shifted(cal, leg, joint, by):
    off = cal.offset.copy()
    off[leg, joint] += by
    return Calibration(off, cal.sign.copy(), cal.robot)


def ideal_run(robot, gait, truth, cal, pose=FOLDED, before=None, feet_check=True):
    servos = IdealServos(robot, 200.0, initial=truth.to_raw(pose).reshape(12))
    if before is not None:
        before(servos)
    rt = Runtime(gait, robot, cal, servos, RuntimeSettings(cycles=1), clock=servos.clock,
                 realtime=False, feet_check=feet_check)
    return rt.run(), servos


def test_the_rest_pose_passes_and_its_feet_are_below_the_hips_on_one_plane(robot):
    feet = check_feet(FOLDED, robot)
    assert np.all(feet[:, 2] < -0.1)  # 126 mm below the hips
    np.testing.assert_allclose(feet[:, 2], feet[0, 2], atol=1e-12)
    # the emulated robot starts there, and is put back there by rest()
    emu = EmulatedRobot(robot.servo_map, robot.actuator, mounting(robot))
    np.testing.assert_allclose(emu.model_angles(), FOLDED, atol=1e-12)
    emu.set_model_angles(np.zeros((4, 3)))
    emu.rest()
    np.testing.assert_allclose(emu.model_angles(), FOLDED, atol=1e-12)


def test_the_right_calibration_runs(robot, trot_sprint):
    truth = mounting(robot)
    summary, servos = ideal_run(robot, trot_sprint, truth, truth)
    assert summary.exit_code == EXIT_OK, summary.format()
    assert summary.cycles >= 1


@pytest.mark.parametrize("leg", [0, 3])
def test_a_calibration_with_a_q2_sign_flipped_is_refused_before_anything_moves(
        robot, trot_sprint, leg):
    truth = mounting(robot)
    summary, servos = ideal_run(robot, trot_sprint, truth, flipped_sign(truth, leg, 1))
    assert summary.exit_code == EXIT_PREFLIGHT, summary.format()
    name = ("FL", "FR", "RL", "RR")[leg]
    # q2 read as -0.6 instead of 0.6: that foot 87 mm higher than the other three
    assert f"{name} foot at rest is 87 mm off the plane of the other three feet" in summary.stop
    assert "recalibrate" in summary.stop
    assert all("enter" not in log and "command" not in log for log in servos.frames)
    assert servos.last_frames() == ["exit"] * 12 and servos.ticks == 0


@pytest.mark.parametrize("by, mm", [(0.3, 14), (-0.3, 21)])
def test_a_calibration_with_a_q3_offset_of_0_3_rad_is_refused(robot, trot_sprint, by, mm):
    truth = mounting(robot)
    summary, servos = ideal_run(robot, trot_sprint, truth, shifted(truth, 1, 2, by))
    assert summary.exit_code == EXIT_PREFLIGHT, summary.format()
    assert f"FR foot at rest is {mm} mm off the plane" in summary.stop
    assert "preflight_feet_tol 10 mm" in summary.stop and "recalibrate" in summary.stop
    assert all("enter" not in log for log in servos.frames) and servos.ticks == 0


def test_without_the_feet_check_the_same_wrong_calibration_would_have_moved(robot,
                                                                           trot_sprint):
    """What the test adds: with it off (the physics' runs) the flipped sign gets through
    the limits and start-move checks and the servos enter motor mode."""
    truth = mounting(robot)
    summary, servos = ideal_run(robot, trot_sprint, truth, flipped_sign(truth, 0, 1),
                                feet_check=False)
    assert summary.exit_code != EXIT_PREFLIGHT
    assert "enter" in servos.frames[0]


def test_a_foot_above_its_hip_is_refused(robot):
    q = FOLDED.copy()
    q[2] = (0.0, -0.5, 0.3)  # RL up: its foot above the hip
    with pytest.raises(PreflightError, match=r"RL foot at rest is \d+ mm above its hip .*"
                       "rest on its four feet.*recalibrate"):
        check_feet(q, robot)


def test_a_tilted_plane_passes(robot):
    """Four feet on one plane that is not level (the robot resting on a slope, or its
    body tilted on its legs) pass: only the plane is checked."""
    feet = kinematics.feet(FOLDED, robot)
    tilt = feet.copy()
    tilt[:, 2] += 0.15 * tilt[:, 0]  # a 8.5° slope along x
    q = kinematics.ik_robot(tilt, robot)
    check_feet(q, robot)


def test_the_tolerance_comes_from_the_runtime_section(robot):
    q = FOLDED.copy()
    q[0, 2] -= 0.3  # FL foot 14 mm down
    with pytest.raises(PreflightError, match="14 mm off the plane"):
        check_feet(q, robot)
    loose = robot_with_runtime(preflight_feet_tol=0.02)
    assert start_bounds(loose).preflight_feet_tol == 0.02
    assert start_bounds(robot).preflight_feet_tol == DEFAULT_FEET_TOL
    check_feet(q, loose)
    with pytest.raises(FileFormatError, match=r"runtime\.preflight_feet_tol.*at most 0\.1 m"):
        start_bounds(robot_with_runtime(preflight_feet_tol=0.5))
    with pytest.raises(FileFormatError, match=r"runtime\.preflight_feet_tol"):
        start_bounds(robot_with_runtime(preflight_feet_tol=-0.01))


def test_a_servo_that_does_not_reach_the_start_pose_ends_in_the_safe_stop(robot,
                                                                        trot_sprint):
    """After the start move the feet must be where FK puts them at the start pose: FL q2
    stuck at rest leaves the FL foot 36 mm off; damping, then exit on every servo."""
    truth = mounting(robot)
    summary, servos = ideal_run(robot, trot_sprint, truth, truth,
                                before=lambda s: s.inject(1, "stuck", at=1))
    assert summary.exit_code == EXIT_FAULT, summary.format()
    assert "pre-flight at the start pose: FL foot at the start pose is" in summary.stop
    assert "from where FK puts it" in summary.stop and "recalibrate" in summary.stop
    assert servos.last_frames() == ["exit"] * 12
    last = servos.commands[-1]  # the damping: kp = 0, damping kd, before the exits
    assert np.all(last.kp == 0) and np.all(last.kd == robot.actuator.damping_kd)


def test_at_the_start_pose_a_gait_s_own_twist_is_allowed(robot, trot_sprint):
    start = trot_sprint.waypoints[np.arange(4), [0, 0, 0, 0]]
    raised = start.copy()
    feet = kinematics.feet(start, robot)
    feet[0, 2] += 0.015  # the start pose has FL 15 mm high
    raised = kinematics.ik_robot(feet, robot)
    check_feet_at_start(raised, raised, robot)  # as the gait says: passes
    with pytest.raises(PreflightError, match="FL foot at rest is 15 mm off"):
        check_feet(raised, robot)  # but not as a rest pose
    with pytest.raises(PreflightError, match="FL foot at the start pose is 15 mm from where"):
        check_feet_at_start(start, raised, robot)


def test_run_on_the_emulated_robot_refuses_another_mounting_with_no_motor_mode_frame(
        tmp_path, robot):
    """``run --bus virtual``: the emulated robot rests folded; a calibration with RL q2's
    sign flipped is refused (exit 4) and the CAN trace holds no enter-motor-mode frame."""
    import subprocess
    import sys

    import can

    from firmware_tools.servos.mit import special_kind
    from tests.conftest import GAITS, REPO_ROOT

    truth = mounting(robot, seed=3)
    truth.save(tmp_path / "truth.yaml")
    flipped_sign(truth, 2, 1).save(tmp_path / "bad.yaml")

    def run(cal, log):
        return subprocess.run(
            [sys.executable, "-m", "firmware_tools", "run", str(GAITS / "trot-sprint.yaml"),
             "--bus", "virtual", "--emulator-truth", str(tmp_path / "truth.yaml"),
             "--calibration", str(tmp_path / cal), "--cycles", "1", "--force", "--can-log",
             str(tmp_path / log)], capture_output=True, text=True, cwd=REPO_ROOT, timeout=120)

    res = run("bad.yaml", "bad.log")
    assert res.returncode == EXIT_PREFLIGHT, res.stdout + res.stderr
    assert "pre-flight failed: RL foot at rest is 87 mm off the plane" in res.stdout
    assert "recalibrate" in res.stdout
    kinds = {special_kind(bytes(m.data)) for m in can.LogReader(str(tmp_path / "bad.log"))
             if m.arbitration_id != 0}
    assert "enter" not in kinds and "exit" in kinds
    good = run("truth.yaml", "good.log")
    assert good.returncode == EXIT_OK, good.stdout + good.stderr
