"""``servos set-id``: the CyberGear / RobStride type 7 frame (set motor CAN id) against the
DBC, the emulated round trip (the servo answers at its new id), and the refusals (id out
of range, id already used, the MIT protocol) as one line each with nothing sent.

Type 7 by hand (manual §4.1.7): identifier = 7 << 24 | new id << 16 | host id << 8 | motor
id, data[0] = 1; answered by type 0 from the motor: 0 << 24 | motor id << 8 | 0xFE, the
64-bit MCU id as data.
"""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import can
import cantools
import numpy as np
import pytest

import firmware_tools.servos as servos_pkg
from firmware_tools.calibration.file import random_mounting
from firmware_tools.io.paths import packaged
from firmware_tools.model.robot import load_robot
from firmware_tools.servos import cybergear as cg
from firmware_tools.servos import factory
from firmware_tools.servos.canbus import ServoBus
from firmware_tools.servos.mit import MitProtocol
from hil.emulator import EmulatedRobot

DBC = Path(servos_pkg.__file__).parent / "cybergear.dbc"
CG_ROBOT = packaged("robot-cybergear.yaml")


@pytest.fixture(scope="module")
def cg_robot():
    return load_robot(CG_ROBOT)


def _cli(*args: str, cwd: Path, stdin: str | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "firmware_tools", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=120, input=stdin)


# ------------------------------------------------------------------ the frame


def test_type_7_frame_by_hand_and_against_the_dbc():
    """Motor 3 -> 42, host 0: 0x07 << 24 | 42 << 16 | 0 << 8 | 3 = 0x072A0003, data 01 00 ..;
    host 0xFD: 0x072AFD03. The DBC names it SetCanId_3 (the new id is a value, cleared by
    dbc_key) with Set = 1; the answer from 42 is 0x00002AFE, from 9 DeviceId_9."""
    f = cg.set_can_id(3, 0, 42)
    assert (hex(f.arbitration_id), f.data.hex(), f.extended) == ("0x72a0003", "01" + "00" * 7,
                                                                 True)
    assert hex(cg.set_can_id(3, 0xFD, 42).arbitration_id) == "0x72afd03"
    db = cantools.database.load_file(DBC)
    msg = db.get_message_by_frame_id(cg.dbc_key(f.arbitration_id))
    assert msg.name == "SetCanId_3" and msg.is_extended_frame
    assert msg.decode(f.data) == {"Set": 1}
    assert msg.encode({"Set": 1}) == f.data
    # the answer: type 0 from the motor's (new) id, target 0xFE, the MCU id little-endian
    rep = cg.device_id_reply(9, bytes(range(8)))
    dec = db.get_message_by_frame_id(cg.dbc_key(rep.arbitration_id))
    assert dec.name == "DeviceId_9"
    assert dec.decode(rep.data)["McuId"] == int.from_bytes(bytes(range(8)), "little")
    proto = cg.CyberGearProtocol(cg_ranges(), 0)
    assert proto.set_id(3, 42) == f
    assert proto.id_answer(rep.arbitration_id, rep.data, True) == 9
    # a feedback frame or a standard frame is no answer
    fb = cg.CyberGearCodec(cg_ranges()).encode_feedback(9, 0, 0, 0, 0, 25)
    assert proto.id_answer(fb.arbitration_id, fb.data, True) is None
    assert proto.id_answer(rep.arbitration_id, rep.data, False) is None


def cg_ranges():
    from firmware_tools.model.hardware import ACTUATOR_RANGES

    return ACTUATOR_RANGES["cybergear"]


@pytest.mark.parametrize("new_id", [0, 128, 255, -1])
def test_type_7_refuses_ids_outside_the_can_id_parameter_range(new_id):
    with pytest.raises(ValueError, match="CAN_ID range"):
        cg.set_can_id(3, 0, new_id)
    assert cg.set_can_id(3, 0, 127).arbitration_id >> 16 & 0xFF == 127


def test_mit_protocol_has_no_set_id_frame_and_says_how():
    from firmware_tools.model.hardware import ACTUATOR_RANGES

    p = MitProtocol(ACTUATOR_RANGES["mit"], 0)
    why = p.set_id_refusal()
    assert "no frame that sets" in why and "vendor's tool" in why and "servos.joints" in why
    with pytest.raises(ValueError, match="vendor's tool"):
        p.set_id(3, 4)
    assert p.id_answer(0, bytes(8), False) is None


# ------------------------------------------------------------------ the emulated round trip


def test_set_id_on_the_virtual_bus_then_read_back_at_the_new_id(cg_robot):
    """The emulated CyberGear takes the type 7 frame, answers type 0 from its new id, and a
    bus opened with the new id in the map reads all 12 (the old id is silent)."""
    mounting = random_mounting(np.random.default_rng(5), cg_robot)
    emu = EmulatedRobot(cg_robot.servo_map, cg_robot.actuator, mounting).start()
    try:
        with factory.open_can(cg_robot, interface="virtual",
                              channels=emu.bus_channels()) as bus:
            assert bus.probe(2, 42) is None  # nobody at 42 yet
            assert bus.probe(2, 4) is not None  # FR q1 is 4
            announced, reply = bus.set_servo_id(2, 42)
            assert announced and reply is not None and reply.servo_id == 42
            assert bus.probe(2, 3) is None  # the old id is silent now
        assert emu.servos[2].servo_id == 42
        joints = list(cg_robot.servo_map.joints)
        joints[2] = ("can0", 42)
        moved = replace(cg_robot.servo_map, joints=tuple(joints))
        with ServoBus.open(moved, cg_robot.actuator, interface="virtual",
                           channels=emu.bus_channels()) as bus:
            res = bus.read_positions()
            if not res.complete:  # a stalled machine: once more
                res = bus.read_positions()
            assert res.complete
            np.testing.assert_allclose(res.position[2],
                                       mounting.to_raw(emu.model_angles()).reshape(12)[2],
                                       atol=1e-3)
    finally:
        emu.stop()


def test_set_id_cli_on_the_virtual_bus(tmp_path):
    log = tmp_path / "set-id.log"
    res = _cli("servos", "set-id", "FL.q3", "--new-id", "42", "--yes", "--robot",
               str(CG_ROBOT), "--bus", "virtual", "--can-log", str(log), cwd=tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "CAN id 3 -> 42; it answers at id 42" in res.stdout
    assert "FL: [[can0, 1], [can0, 2], [can0, 42]]" in res.stdout
    db = cantools.database.load_file(DBC)
    frames = list(can.LogReader(str(log)))
    sent = [m for m in frames if cg.split_id(m.arbitration_id)[0] == cg.SET_CAN_ID]
    assert len(sent) >= 1
    assert db.get_message_by_frame_id(cg.dbc_key(sent[0].arbitration_id)).name == "SetCanId_3"
    assert cg.split_id(sent[0].arbitration_id) == (cg.SET_CAN_ID, 42 << 8 | 0, 3)
    answers = [m for m in frames if m.arbitration_id == cg.make_id(cg.DEVICE_ID, 42, 0xFE)]
    assert answers  # the servo announced its new id


@pytest.mark.parametrize(("answer", "code"), [("yes", 0), ("y", 1), ("", 1)])
def test_set_id_asks_for_a_typed_yes(monkeypatch, capsys, answer, code):
    """On a terminal without --yes: only a typed `yes` sends the frame."""
    from firmware_tools.cli import _confirm, main

    monkeypatch.setattr(_confirm, "stdin_is_terminal", lambda stream=None: True)
    monkeypatch.setattr("builtins.input", lambda prompt: answer)
    rc = main(["servos", "set-id", "FL.q3", "--new-id", "42", "--robot", str(CG_ROBOT),
               "--bus", "virtual"])
    out, err = capsys.readouterr()
    assert rc == code
    assert ("CAN id 3 -> 42" in out) == (code == 0)
    assert ("id not set: nothing sent" in err) == (code == 1)


def test_set_id_without_a_terminal_needs_yes(tmp_path):
    # no terminal and no --yes: one line, nothing sent
    res = _cli("servos", "set-id", "3", "--new-id", "42", "--robot", str(CG_ROBOT), "--bus",
               "virtual", cwd=tmp_path, stdin="yes\n")
    assert res.returncode == 2
    assert res.stderr.strip().splitlines() == [
        "firmware-tools servos: error: servos set-id 3: no terminal to confirm on: nothing "
        "sent; add --yes to go on without asking"]


@pytest.mark.parametrize(("joint", "new_id", "words"), [
    ("FL.q3", "128", "--new-id 128: a CyberGear / RobStride servo's CAN id is 1-127"),
    ("FL.q3", "0", "--new-id 0: a CyberGear / RobStride servo's CAN id is 1-127"),
    ("FL.q3", "4", "--new-id 4 is already FR q1's id on can0 in the robot description"),
    ("can0:3", "3", "FL q3 (id 3 on can0) already has id 3: nothing to do"),
])
def test_set_id_refusals_are_one_line(tmp_path, joint, new_id, words):
    log = tmp_path / "refused.log"
    res = _cli("servos", "set-id", joint, "--new-id", new_id, "--yes", "--robot",
               str(CG_ROBOT), "--bus", "virtual", "--can-log", str(log), cwd=tmp_path)
    assert res.returncode == 2, res.stdout + res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], res.stderr
    assert "Traceback" not in res.stderr
    assert not log.exists() or not list(can.LogReader(str(log)))  # nothing sent


def test_set_id_on_an_mit_robot_is_refused_saying_how(tmp_path):
    res = _cli("servos", "set-id", "FL.q3", "--new-id", "42", "--yes", "--bus", "virtual",
               cwd=tmp_path)
    assert res.returncode == 2
    (line,) = res.stderr.strip().splitlines()
    assert "MIT mini-cheetah protocol has no frame that sets a servo's CAN id" in line
    assert "vendor's tool" in line


def test_set_id_refused_when_another_servo_answers_at_the_new_id(cg_robot, monkeypatch,
                                                                 capsys):
    """A servo on the channel not in the robot description already at the new id: found by
    the probe, refused in one line before the type 7 frame goes out."""
    from firmware_tools.cli import main

    sent: list[int] = []
    real = ServoBus.set_servo_id
    monkeypatch.setattr(ServoBus, "probe", lambda self, joint, sid, tries=3: object())
    monkeypatch.setattr(ServoBus, "set_servo_id",
                        lambda self, *a, **k: sent.append(1) or real(self, *a, **k))
    code = main(["servos", "set-id", "FL.q3", "--new-id", "42", "--yes", "--robot",
                 str(CG_ROBOT), "--bus", "virtual"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and not sent
    assert err == ["firmware-tools servos: error: set-id: a servo already answers at id 42 "
                   "on can0: id not set (nothing sent to it); pick a free id"]


def test_emulated_servo_ignores_a_type_7_frame_without_its_flag(cg_robot):
    """data[0] = 1 is part of the frame (manual §4.1.7): without it the id stays."""
    emu = EmulatedRobot(cg_robot.servo_map, cg_robot.actuator,
                        random_mounting(np.random.default_rng(2), cg_robot))
    f = cg.set_can_id(3, 0, 42)
    bad = can.Message(arbitration_id=f.arbitration_id, data=bytes(8), is_extended_id=True)
    (rep,) = emu._handle("can0", 2, bad, 0.0)
    assert cg.split_id(rep.arbitration_id)[0] == cg.FEEDBACK and emu.servos[2].servo_id == 3
    good = can.Message(arbitration_id=f.arbitration_id, data=f.data, is_extended_id=True)
    (rep,) = emu._handle("can0", 2, good, 0.001)
    assert cg.split_id(rep.arbitration_id) == (cg.DEVICE_ID, 42, cg.DEVICE_ID_TARGET)
    assert emu.servos[2].servo_id == 42


def test_set_id_on_a_mixed_robot_per_joint_protocol(tmp_path):
    """robot-mixed.yaml: the rear legs are CyberGear servos on can1 (set-id works there),
    the front legs MIT servos on can0 (refused, saying how)."""
    mixed = str(packaged("robot-mixed.yaml"))
    res = _cli("servos", "set-id", "RL.q2", "--new-id", "30", "--yes", "--robot", mixed,
               "--bus", "virtual", cwd=tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "it answers at id 30" in res.stdout and "RL: [[can1, " in res.stdout
    res = _cli("servos", "set-id", "FL.q2", "--new-id", "30", "--yes", "--robot", mixed,
               "--bus", "virtual", cwd=tmp_path)
    assert res.returncode == 2 and "MIT mini-cheetah protocol has no frame" in res.stderr


def test_set_id_keeps_a_joints_own_protocol_in_the_printed_line(tmp_path):
    """A CyberGear joint on the MIT channel ({channel, id, protocol}): set there, and the
    line to change keeps its protocol."""
    import yaml

    d = yaml.safe_load(packaged("robot-mixed.yaml").read_text())
    d["servos"]["joints"]["RL"] = [["can1", 7], {"channel": "can0", "id": 20,
                                                 "protocol": "cybergear"}, ["can1", 9]]
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(d))
    res = _cli("servos", "set-id", "can0:20", "--new-id", "21", "--yes", "--robot", str(path),
               "--bus", "virtual", cwd=tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "RL: [[can1, 7], [can0, 21, cybergear], [can1, 9]]" in res.stdout
