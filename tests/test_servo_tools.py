"""``servos jog`` on the ideal servos (simulated time, deterministic): one joint moves, at
a bounded speed and gain, within its limits; it must arrive; every ending (done, a fault,
missed replies, Ctrl-C, an exception) is the runtime's safe stop: damping, then exit
motor mode, the exit the last frame each servo gets."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_tools.calibration.file import random_mounting
from firmware_tools.cli._servotools import (
    EXIT_INTERRUPTED,
    Jog,
    StopFlag,
    jog_options,
    parse_joint,
)
from firmware_tools.io.errors import UserError
from firmware_tools.runtime.summary import EXIT_FAULT, EXIT_OK
from hil.ideal import IdealServos

FOLDED = np.tile((0.0, 0.6, 1.6), (4, 1))
FL_Q2 = 1
RATE = 200.0


def setup(robot, stop=None, **opts):
    truth = random_mounting(np.random.default_rng(3), robot)
    servos = IdealServos(robot, RATE, initial=truth.to_raw(FOLDED).reshape(12))
    said = []
    jog = Jog(servos, robot, truth, FL_Q2, jog_options(robot, rate=RATE, **opts), stop,
              clock=servos.clock, realtime=False, say=said.append)
    return jog, servos, truth, said


def model_q2(servos, truth):
    return truth.to_model(np.array([c.position for c in servos.commands]).reshape(-1, 4, 3)
                          )[:, 0, 1]


def assert_safe_stop(servos, robot):
    """Damping (kp 0, damping kd on the jogged servo) then exit: the last frame to all 12."""
    assert servos.last_frames() == ["exit"] * 12
    damp = servos.commands[-1]
    assert damp.kp[FL_Q2] == 0 and damp.kd[FL_Q2] == robot.actuator.damping_kd
    assert not servos.motor_mode.any()


def test_a_jog_moves_one_joint_at_the_safe_speed_and_gain_and_releases_it(robot):
    jog, servos, truth, said = setup(robot)
    res = jog.run(by=0.05)
    assert res.code == EXIT_OK, res.message
    assert res.target == pytest.approx(0.65, abs=1e-12)
    assert res.final == pytest.approx(0.65, abs=1e-9)  # ideal servos land on it
    # only FL q2 ever entered motor mode; the others got torque-off commands only
    assert servos.frames[FL_Q2] == ["read", "enter", "command", "exit"]
    for k in set(range(12)) - {FL_Q2}:
        assert servos.frames[k] == ["read", "command", "exit"]
    kp = np.array([c.kp for c in servos.commands])
    kd = np.array([c.kd for c in servos.commands])
    others = [k for k in range(12) if k != FL_Q2]
    assert np.all(kp[:, others] == 0) and np.all(kd[:, others] == 0)
    pos = np.array([c.position for c in servos.commands])
    assert np.all(pos[:, others] == pos[0, others])  # left where they were read
    # the default gain is a quarter of run_kp; the speed a tenth of v_m, never exceeded
    moving = kp[:, FL_Q2] > 0
    assert np.all(kp[moving, FL_Q2] == 0.25 * robot.actuator.run_kp)
    q = model_q2(servos, truth)
    assert np.max(np.abs(np.diff(q))) <= 0.1 * robot.v_m / RATE * (1 + 1e-9)
    step = 0.1 * robot.v_m / RATE  # 1.5 mrad a tick at v_m 3
    assert int(moving.sum()) == math.ceil(0.05 / step)  # 34 ticks
    assert_safe_stop(servos, robot)
    assert "arrived at 0.6500 rad" in said[1] and "released" in res.message


def test_to_an_angle_and_hold_for_a_time(robot):
    jog, servos, truth, said = setup(robot, hold=0.5, speed=1.2, kp=10.0)
    res = jog.run(to=0.4)
    assert res.code == EXIT_OK, res.message
    kp = np.array([c.kp[FL_Q2] for c in servos.commands])
    q = model_q2(servos, truth)
    held = (kp == 10.0) & (np.abs(q - 0.4) < 1e-12)
    assert held.sum() == 0.5 * RATE + 1  # the arriving tick, then 100 held
    assert np.max(np.abs(np.diff(q))) <= 1.2 / RATE * (1 + 1e-9)
    assert "holding at 0.4000 rad for 0.5 s" in said[2]
    assert_safe_stop(servos, robot)


def test_ctrl_c_ends_an_indefinite_hold_normally(robot):
    stop = StopFlag()
    jog, servos, _, _ = setup(robot, stop, hold=math.inf)
    servos.at(300, lambda s: stop.request())
    res = jog.run(by=-0.05)
    assert res.code == EXIT_OK, res.message
    assert_safe_stop(servos, robot)


def test_ctrl_c_during_the_move_is_the_safe_stop(robot):
    stop = StopFlag()
    jog, servos, truth, _ = setup(robot, stop)
    servos.at(5, lambda s: stop.request())
    res = jog.run(by=0.3)
    assert res.code == EXIT_INTERRUPTED
    assert res.message.startswith("Ctrl-C during the move; safe stop: FL q2 (id 2 on can0): "
                                  "released")
    # stopped where it was: 5 ticks at the default speed, 0.1 v_m
    assert res.final == pytest.approx(0.6 + 5 * 0.1 * robot.v_m / RATE, abs=1e-9)
    assert_safe_stop(servos, robot)
    damping = [c for c in servos.commands if c.kd[FL_Q2] == robot.actuator.damping_kd]
    assert len(damping) == round(0.3 * RATE)  # the runtime's damping_time


def test_a_stuck_servo_did_not_arrive(robot):
    jog, servos, _, _ = setup(robot)
    servos.inject(FL_Q2, "stuck", at=6)
    res = jog.run(by=0.05)
    assert res.code == EXIT_FAULT
    at = 0.6 + 5 * 0.1 * robot.v_m / RATE  # stuck after 5 ticks at the default speed
    assert f"FL q2 (id 2 on can0) did not arrive: at {at:.4f} rad, target 0.6500 rad, " \
        f"error {0.65 - at:.4f} rad above the tolerance 0.03 rad" in res.message
    assert_safe_stop(servos, robot)


def test_missed_replies_during_the_move_are_the_safe_stop(robot):
    jog, servos, _, _ = setup(robot)
    servos.inject(FL_Q2, "dead", at=4)
    res = jog.run(by=0.3)
    assert res.code == EXIT_FAULT
    assert "no reply from FL q2 (id 2 on can0) for 20 commands in a row" in res.message
    assert servos.last_frames() == ["exit"] * 12  # it still got the exits
    assert res.unacknowledged == (FL_Q2,) and "may still be in motor mode" in res.message


def test_a_fault_the_servo_reports_is_the_safe_stop(robot):
    jog, servos, _, _ = setup(robot)
    collect = servos.collect

    def with_fault(deadline=None):
        res = collect(deadline)
        if servos.ticks >= 7:
            res.faults = np.zeros(12, dtype=int)
            res.faults[FL_Q2] = 0x4
        return res

    servos.collect = with_fault
    servos.describe_faults = lambda bits, joint=None: ["over-temperature"] if bits else []
    res = jog.run(by=0.3)
    assert res.code == EXIT_FAULT
    assert res.message.startswith("FL q2 (id 2 on can0) reports over-temperature; safe stop")
    assert_safe_stop(servos, robot)


def test_an_exception_is_the_safe_stop(robot):
    jog, servos, _, _ = setup(robot)

    def boom(s):
        raise RuntimeError("adapter unplugged")

    servos.at(3, boom)
    res = jog.run(by=0.3)
    assert res.code == EXIT_FAULT and "exception: RuntimeError: adapter unplugged" in res.message
    assert servos.last_frames() == ["exit"] * 12


@pytest.mark.parametrize("kw, match", [
    ({"by": 1.0}, r"FL q2: target 1\.6000 rad is outside its joint limits \[-1\.2, 1\.5\] "
     r"\(motor\.q_max .*nothing moved"),
    ({"to": -1.3}, r"target -1\.3000 rad is outside .*motor\.q_min"),
])
def test_a_target_outside_the_limits_is_refused_before_anything_moves(robot, kw, match):
    jog, servos, _, _ = setup(robot)
    with pytest.raises(UserError, match=match):
        jog.run(**kw)
    assert all(log == ["read"] for log in servos.frames) and servos.ticks == 0


def test_options_are_bounded(robot):
    with pytest.raises(UserError, match=rf"--speed .* at most 0\.5·v_m = {0.5 * robot.v_m:g} "
                       r"rad/s"):
        jog_options(robot, speed=4.0)
    with pytest.raises(UserError, match=r"--kp .* at most the gait's actuator\.run_kp 20"):
        jog_options(robot, kp=25.0)
    with pytest.raises(UserError, match="--kd must be within"):
        jog_options(robot, kd=9.0)
    o = jog_options(robot)
    assert (o.speed, o.kp, o.kd, o.tol) == pytest.approx((0.1 * robot.v_m, 5.0, 0.5, 0.03),
                                                         rel=1e-12)


def test_joint_names_and_ids(robot):
    assert parse_joint("FL.q2", robot) == 1 and parse_joint("rr q3", robot) == 11
    assert parse_joint("5", robot, ids=True) == 4 and parse_joint("can0:12", robot, ids=True) == 11
    with pytest.raises(UserError, match="is not a joint"):
        parse_joint("5", robot)
    with pytest.raises(UserError, match="no servo with id 13"):
        parse_joint("13", robot, ids=True)
