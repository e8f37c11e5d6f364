"""The CyberGear / RobStride protocol: hand-worked frames, round trips, range errors, the DBC
against cantools, per-model ranges, bus load of 29-bit frames, the emulated CyberGear
family (temperature, over-temperature trip) and the runtime on it.

Frames by hand, from the manual (§4.1): identifier = type << 24 | data area 2 << 8 | target;
a value x in [lo, hi] is ``int((x - lo) * 65535 / (hi - lo))``. CyberGear ranges: position
±4π, velocity ±30, kp 0-500, kd 0-5, torque ±12.
"""

from __future__ import annotations

import math
import random
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import can
import cantools
import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

import firmware_tools.servos as servos_pkg
from firmware_tools.calibration.file import load_calibration, random_mounting
from firmware_tools.io.errors import FileFormatError
from firmware_tools.io.paths import packaged
from firmware_tools.model.gait import load_gait
from firmware_tools.model.hardware import ACTUATOR_RANGES
from firmware_tools.model.robot import load_robot, robot_from_dict
from firmware_tools.runtime.loop import EXIT_OK, Runtime
from firmware_tools.runtime.plausibility import emulated_bounds
from firmware_tools.runtime.settings import RuntimeSettings
from firmware_tools.servos import cybergear as cg
from firmware_tools.servos import factory
from firmware_tools.servos.base import SetpointError
from firmware_tools.servos.canbus import CanTrace
from firmware_tools.servos.load import bus_load, frame_bits
from firmware_tools.servos.protocol import MALFORMED, REPLY, UNKNOWN
from hil.emulator import CyberGearFamily, EmulatedRobot, JointDynamics, ThermalModel

R = ACTUATOR_RANGES["cybergear"]
C = cg.CyberGearCodec(R)
DBC = Path(servos_pkg.__file__).parent / "cybergear.dbc"
ROBOT_PATH = packaged("robot-cybergear.yaml")
STEP = {n: R.step(n, 16) for n in ("position", "velocity", "kp", "kd", "torque")}


@pytest.fixture(scope="module")
def cg_robot():
    return load_robot(ROBOT_PATH)


# ------------------------------------------------------------------ frames by hand


def test_hand_worked_command_frames():
    """All zero to motor 1: 0 in a symmetric range is int(65535 / 2) = int(32767.5) = 0x7FFF
    (position, velocity, and the torque in data area 2); kp = kd = 0 are 0x0000.
    identifier 1 << 24 | 0x7FFF << 8 | 0x01 = 0x017FFF01.

    p = 1.0, v = -2.0, kp = 20, kd = 0.5, torque 3.0 to motor 5:
    torque (3 + 12) * 65535 / 24 = 40959.375 -> 40959 = 0x9FFF -> identifier 0x019FFF05;
    position (1 + 4π) * 65535 / 8π = 32767.5 + 2607.56 = 35375.06 -> 0x8A2F;
    velocity 28 * 65535 / 60 = 30583 = 0x7777; kp 20 * 65535 / 500 = 2621.4 -> 0x0A3D;
    kd 0.5 * 65535 / 5 = 6553.5 -> 0x1999."""
    f = C.encode_command(1, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert f.extended and hex(f.arbitration_id) == "0x17fff01"
    assert f.data.hex() == "7fff7fff00000000"
    f = C.encode_command(5, 1.0, -2.0, 20.0, 0.5, 3.0)
    assert hex(f.arbitration_id) == "0x19fff05" and f.data.hex() == "8a2f77770a3d1999"
    # the low ends are 0x0000; kp 500 and kd 5 are 65535 * 500 / 500 = 0xFFFF
    f = C.encode_command(12, -4 * math.pi, -30.0, 500.0, 5.0, -12.0)
    assert hex(f.arbitration_id) == "0x100000c" and f.data.hex() == "00000000ffffffff"


def test_hand_worked_feedback_frames():
    """Feedback 0x02800C00: type 2; data area 2 = 0x800C: mode 0x800C >> 14 = 2 (run),
    faults (0x800C >> 8) & 0x3F = 0, motor 0x0C = 12; target 0x00 = the host.
    Data ffff 0000 7fff 01a4: position 4π, velocity -30, torque 32767 * 24 / 65535 - 12
    = -0.000183, temperature 0x01A4 = 420 -> 42.0 °C.
    0x02210300: data area 2 = 0x2103: mode 0 (reset), faults 0x21 = bits 0 and 5
    (under-voltage, not calibrated), motor 3."""
    fb = C.decode_feedback(0x02800C00, bytes.fromhex("ffff00007fff01a4"))
    assert (fb.servo_id, fb.host_id, fb.mode, fb.faults) == (12, 0, cg.MODE_RUN, 0)
    assert fb.position == pytest.approx(4 * math.pi, abs=1e-12)
    assert fb.velocity == pytest.approx(-30.0, abs=1e-12)
    assert fb.torque == pytest.approx(32767 * 24 / 65535 - 12, abs=1e-12)
    assert fb.temperature == pytest.approx(42.0, abs=1e-9)
    fb = C.decode_feedback(0x02210300, bytes(8))
    assert (fb.servo_id, fb.mode, fb.faults) == (3, cg.MODE_RESET, 0x21)
    assert cg.describe_feedback_faults(fb.faults) == ["under-voltage", "not calibrated"]
    # and the motor's side builds the same identifier: over-temperature is bit 18
    f = C.encode_feedback(3, 0, 0.0, 0.0, 0.0, 81.5, cg.OVER_TEMPERATURE, cg.MODE_RESET)
    assert hex(f.arbitration_id) == "0x2040300"
    assert f.data[6:].hex() == "032f"  # 815 = 0x032F


def test_hand_worked_special_frames():
    """Host 0xFD, motor 7: the host id in identifier bits 15-8 (data area 2 = 0x00FD) for
    enable (type 3: 3 << 24 | 0xFD << 8 | 7 = 0x0300FD07), stop (type 4, 0x0400FD07;
    data[0] = 1 clears faults) and set zero (type 6, 0x0600FD07, data[0] = 1).
    Set CAN id 7 -> 9 (type 7): data area 2 = 9 << 8 | 0xFD = 0x09FD -> 0x0709FD07.
    The answer (type 0): data area 2 = the new id 9, target 0xFE -> 0x000009FE."""
    f = cg.enable(7, 0xFD)
    assert (hex(f.arbitration_id), f.data.hex()) == ("0x300fd07", "00" * 8)
    assert cg.stop(7, 0xFD).data.hex() == "00" * 8
    f = cg.stop(7, 0xFD, clear_faults=True)
    assert (hex(f.arbitration_id), f.data.hex()) == ("0x400fd07", "01" + "00" * 7)
    f = cg.set_zero(7, 0xFD)
    assert (hex(f.arbitration_id), f.data.hex()) == ("0x600fd07", "01" + "00" * 7)
    f = cg.set_can_id(7, 0xFD, 9)
    assert (hex(f.arbitration_id), f.data.hex()) == ("0x709fd07", "01" + "00" * 7)
    assert hex(cg.device_id_reply(9, bytes(8)).arbitration_id) == "0x9fe"  # type 0, 9, 0xFE


def test_hand_worked_parameter_and_fault_frames():
    """Write run_mode (0x7005) = 0 to motor 1, host 0: type 18 = 0x12 -> 0x12000001, data
    05 70 | 00 00 | 00 .. (index little-endian, the uint8 in byte 4). limit_torque (0x700B)
    = 6.5: float32 6.5 = 0x40D00000, little-endian 00 00 d0 40. Read mechPos (0x7019):
    type 17 = 0x11 -> 0x11000001. The motor's answer: 0x11 << 24 | 1 << 8 | 0 = 0x11000100
    (its id in identifier bits 15-8, the host's as target); with host 0xFD, requests are
    0x1200FD01 / 0x1100FD01.
    Fault report (type 21 = 0x15) from motor 1: 0x15000100, fault word 1 (over-temperature)
    and warning word 1, little-endian."""
    f = cg.param_write(1, 0, "run_mode", 0)
    assert (hex(f.arbitration_id), f.data.hex()) == ("0x12000001", "0570000000000000")
    assert cg.param_write(1, 0, "limit_torque", 6.5).data.hex() == "0b7000000000d040"
    f = cg.param_read(1, 0, "mechPos")
    assert (hex(f.arbitration_id), f.data.hex()) == ("0x11000001", "1970000000000000")
    assert hex(cg.param_read(1, 0xFD, "mechPos").arbitration_id) == "0x1100fd01"
    assert hex(cg.param_write(1, 0xFD, "run_mode", 0).arbitration_id) == "0x1200fd01"
    f = cg.param_reply(1, 0, "mechPos", 1.5)
    assert hex(f.arbitration_id) == "0x11000100"
    p, value = cg.decode_param(f.data)
    assert p.name == "mechPos" and value == 1.5  # exact in float32
    f = cg.fault_report(1, 0, 1, 1)
    assert (hex(f.arbitration_id), f.data.hex()) == ("0x15000100", "0100000001000000")
    faults, warnings = cg.decode_fault_report(f.data)
    assert cg.describe_fault_report(faults, warnings) == [
        "motor over-temperature (default 80 °C)", "motor over-temperature warning (default 75 °C)"]
    assert "overload (0x03)" in cg.describe_fault_report(0x0300)


def test_truncation_not_rounding():
    # 0.9999 of a step above a code still sends that code (the manual's float_to_uint)
    x = -4 * math.pi + 10 * STEP["position"] + 0.9999 * STEP["position"]
    assert struct.unpack(">H", C.encode_command(1, x, 0, 0, 0, 0).data[:2])[0] == 10


@settings(max_examples=300, deadline=None)
@given(st.integers(1, 255), st.floats(-4 * math.pi, 4 * math.pi), st.floats(-30, 30),
       st.floats(0, 500), st.floats(0, 5), st.floats(-12, 12))
def test_command_round_trip_within_one_step(sid, p, v, kp, kd, t):
    f = C.encode_command(sid, p, v, kp, kd, t)
    got_id, back = C.decode_command(f.arbitration_id, f.data)
    assert got_id == sid
    for name, sent, got in zip(("position", "velocity", "kp", "kd", "torque"),
                               (p, v, kp, kd, t), back, strict=True):
        assert abs(sent - got) < STEP[name] + 1e-12, name


@settings(max_examples=300, deadline=None)
@given(st.integers(1, 255), st.integers(0, 255), st.floats(-4 * math.pi, 4 * math.pi),
       st.floats(-30, 30), st.floats(-12, 12), st.floats(-40, 200), st.integers(0, 0x3F),
       st.sampled_from([0, 1, 2]))
def test_feedback_round_trip(sid, host, p, v, t, temp, faults, mode):
    f = C.encode_feedback(sid, host, p, v, t, temp, faults, mode)
    fb = C.decode_feedback(f.arbitration_id, f.data)
    assert (fb.servo_id, fb.host_id, fb.faults, fb.mode) == (sid, host, faults, mode)
    assert abs(fb.position - p) < STEP["position"] + 1e-12
    assert abs(fb.velocity - v) < STEP["velocity"] + 1e-12
    assert abs(fb.torque - t) < STEP["torque"] + 1e-12
    assert abs(fb.temperature - max(temp, 0.0)) <= 0.05 + 1e-9  # 0.1 °C steps, rounded


@pytest.mark.parametrize(
    ("args", "name"),
    [((12.6, 0, 0, 0, 0), "position"), ((0, -30.5, 0, 0, 0), "velocity"),
     ((0, 0, -1, 0, 0), "kp"), ((0, 0, 0, 5.1, 0), "kd"), ((0, 0, 0, 0, 12.01), "torque"),
     ((float("nan"), 0, 0, 0, 0), "position")],
)
def test_out_of_range_is_an_error_never_clamped(args, name):
    with pytest.raises(cg.CodecRangeError, match=name) as exc:
        C.encode_command(1, *args)
    assert isinstance(exc.value, SetpointError)


def test_ids_and_lengths_are_checked():
    with pytest.raises(ValueError, match="one byte"):
        C.encode_command(256, 0, 0, 0, 0, 0)
    with pytest.raises(ValueError, match="one byte"):
        cg.enable(1, 300)
    with pytest.raises(ValueError, match="8 bytes"):
        C.decode_feedback(0x02800100, b"\x01\x02")
    with pytest.raises(ValueError, match="unknown parameter"):
        cg.param_read(1, 0, "no_such")
    with pytest.raises(ValueError, match="integer"):
        cg.param_write(1, 0, "run_mode", 1.5)


# ------------------------------------------------------------------ the transport's view


def test_protocol_parse_sorts_frames():
    proto = cg.CyberGearProtocol(R, 0)
    fb = C.encode_feedback(4, 0, 0.5, 0.0, 1.0, 33.3, cg.OVER_TEMPERATURE)
    kind, rep = proto.parse(fb.arbitration_id, fb.data, True)
    assert kind == REPLY and rep.servo_id == 4 and rep.faults == cg.OVER_TEMPERATURE
    assert rep.temperature == pytest.approx(33.3, abs=1e-9)
    assert proto.describe_faults(rep.faults) == ["over-temperature"]
    assert proto.parse(fb.arbitration_id, fb.data, False)[0] == UNKNOWN  # 11-bit: not ours
    other_host = C.encode_feedback(4, 9, 0.5, 0.0, 1.0, 33.3)
    assert proto.parse(other_host.arbitration_id, other_host.data, True)[0] == UNKNOWN
    report = cg.fault_report(4, 0, 1)
    assert proto.parse(report.arbitration_id, report.data, True)[0] == UNKNOWN
    assert proto.parse(fb.arbitration_id, fb.data[:6], True)[0] == MALFORMED
    assert proto.exit(4) == cg.stop(4, 0) and proto.enter(4) == cg.enable(4, 0)
    assert proto.zero(4) == cg.set_zero(4, 0)


def test_extended_frame_bus_load():
    """Davis et al. (2007): worst-case stuffed length 8n + g + 13 + floor((g + 8n - 1) / 4),
    g = 34 (11-bit) or 54 (29-bit): 8 bytes 64 + 34 + 13 + floor(97 / 4) = 135 bits, and
    64 + 54 + 13 + floor(117 / 4) = 160 bits. A CyberGear cycle is 12 x (160 + 160) = 3840
    bits: 1e6 / 3840 = 260 Hz on one 1 Mbit/s channel (MIT: 12 x (135 + 115) -> 333 Hz)."""
    assert frame_bits(8) == 135 and frame_bits(6) == 115
    assert frame_bits(8, extended=True) == 160
    robot = load_robot(ROBOT_PATH)
    proto = factory.protocol_for(robot)
    assert proto.bits_per_servo() == 320
    (ld,) = bus_load(robot.servo_map, proto.bits_per_servo())
    assert ld.bits_per_cycle == 3840 and int(ld.max_rate) == 260
    factory.check_rate(robot, 250.0)
    with pytest.raises(Exception, match="carries at most 260 Hz"):
        factory.check_rate(robot, 300.0)


def test_registry_and_robot_description(cg_robot):
    assert factory.protocol_class("cybergear") is cg.CyberGearProtocol
    assert cg_robot.servo_map.protocol == "cybergear" and cg_robot.actuator.model == "cybergear"
    assert cg_robot.actuator.ranges == R
    assert cg_robot.sha256 == load_robot(packaged("robot.yaml")).sha256  # same model


def _robot_data(**actuator):
    data = yaml.safe_load(ROBOT_PATH.read_text())
    data["actuator"].update(actuator)
    return data


def test_per_model_ranges_and_overrides():
    rs01 = robot_from_dict(_robot_data(model="robstride-01"), ROBOT_PATH).actuator.ranges
    assert rs01.velocity == (-44.0, 44.0) and rs01.torque == (-17.0, 17.0)
    assert rs01.position == pytest.approx((-4 * math.pi, 4 * math.pi), abs=1e-12)
    rs04 = ACTUATOR_RANGES["robstride-04"]
    assert rs04.torque == (-120.0, 120.0) and rs04.kp == (0.0, 5000.0) and rs04.kd == (0, 100)
    custom = robot_from_dict(_robot_data(torque=[-6.0, 6.0]), ROBOT_PATH).actuator.ranges
    assert custom.torque == (-6.0, 6.0) and custom.velocity == (-30.0, 30.0)
    with pytest.raises(FileFormatError, match=r"actuator\.model: unknown actuator model"):
        robot_from_dict(_robot_data(model="robstride-99"), ROBOT_PATH)
    # an RS-01 frame carries what a CyberGear frame cannot
    cg.CyberGearCodec(rs01).encode_command(1, 0.0, 40.0, 0.0, 0.0, 15.0)
    with pytest.raises(cg.CodecRangeError, match="velocity 40.0"):
        C.encode_command(1, 0.0, 40.0, 0.0, 0.0, 0.0)


def test_ids_beyond_one_byte_are_refused_before_opening_anything():
    data = yaml.safe_load(ROBOT_PATH.read_text())
    data["servos"]["joints"]["RR"][2] = ["can0", 300]
    with pytest.raises(FileFormatError, match=r"servos: RR q3 \(id 300 on can0\).*one byte"):
        factory.protocol_for(robot_from_dict(data, ROBOT_PATH))
    data = yaml.safe_load(ROBOT_PATH.read_text())
    data["servos"]["master_id"] = 0x7F0
    with pytest.raises(FileFormatError, match="master_id 2032"):
        factory.protocol_for(robot_from_dict(data, ROBOT_PATH))


# ------------------------------------------------------------------ DBC


def test_shipped_dbc_is_the_generated_one():
    assert DBC.read_text() == cg.dbc_text(list(range(1, 13)), 0, R)


def test_codec_and_cantools_agree_on_random_frames():
    db = cantools.database.load_file(DBC)
    rng = random.Random(7)
    for _ in range(300):
        sid = rng.randint(1, 12)
        vals = (rng.uniform(-4 * math.pi, 4 * math.pi), rng.uniform(-30, 30),
                rng.uniform(0, 500), rng.uniform(0, 5), rng.uniform(-12, 12))
        f = C.encode_command(sid, *vals)
        _, ours = C.decode_command(f.arbitration_id, f.data)
        msg = db.get_message_by_frame_id(cg.dbc_key(f.arbitration_id))
        assert msg.name == f"Control_{sid}" and msg.is_extended_frame
        theirs = msg.decode(f.data)
        for name, key in (("position", "Position"), ("velocity", "Velocity"), ("kp", "Kp"),
                          ("kd", "Kd")):
            assert abs(theirs[key] - getattr(ours, name)) <= STEP[name] * 1e-6
        fb = C.encode_feedback(sid, 0, vals[0], vals[1], vals[4], 55.5, rng.randint(0, 63))
        dec = db.get_message_by_frame_id(cg.dbc_key(fb.arbitration_id)).decode(fb.data)
        mine = C.decode_feedback(fb.arbitration_id, fb.data)
        assert abs(dec["Torque"] - mine.torque) <= STEP["torque"] * 1e-6
        assert dec["Temperature"] == pytest.approx(55.5, abs=1e-9)
        # cantools encodes (it rounds where the manual truncates): within one step
        enc = msg.encode(dict(zip(("Position", "Velocity", "Kp", "Kd"), vals, strict=False)))
        back = C.decode_command(f.arbitration_id, enc)[1]
        assert abs(back.position - vals[0]) <= STEP["position"] * 1.001
    w = cg.param_write(3, 0, "limit_spd", 12.25)
    dec = db.get_message_by_frame_id(w.arbitration_id).decode(w.data)
    assert dec == {"Index": 0x7017, "Value": 12.25}


# ------------------------------------------------------------------ the emulated family


def test_thermal_model_matches_the_manual():
    """12 N·m peak: P = 0.675 Ω (12 / 0.87)² = 128.4 W; from 25 °C the winding reaches the
    manual's 120 °C limit in ~29 s (manual: 28 s); at the 4 N·m rated load it settles
    just under the 75 °C warning."""
    th = ThermalModel()
    t_120 = -th.r_th * th.capacity * math.log(
        (25 + th.r_th * th.power(144) - 120) / (th.r_th * th.power(144)))
    assert 25 < t_120 < 33
    assert th.step(25.0, 144.0, t_120) == pytest.approx(120.0, abs=1e-6)
    assert 74.0 < th.step(25.0, 16.0, 1e5) < 75.0
    assert th.step(60.0, 0.0, 1e5) == pytest.approx(25.0, abs=1e-9)  # cools to ambient


def _msg(frame):
    return can.Message(arbitration_id=frame.arbitration_id, data=frame.data,
                       is_extended_id=frame.extended)


def test_emulated_servo_heats_trips_and_clears_on_simulated_time(cg_robot):
    """A stalled joint (speed limit 0) held at 12 N·m: P = 128.4 W, steady 474.5 °C, time
    constant 122.5 s: 80 °C at 122.5 ln(449.5 / 394.5) = 16.0 s. Then it reports the fault,
    sends one type 21 report, refuses to run; cooled below 75 °C and cleared, it runs."""
    emu = EmulatedRobot(cg_robot.servo_map, cg_robot.actuator,
                        random_mounting(np.random.default_rng(1), cg_robot),
                        JointDynamics(torque_limit=12.0, speed_limit=0.0))
    proto = factory.protocol_for(cg_robot)

    def send(frame, t):
        return emu._handle("can0", 0, _msg(frame), t)

    (rep,) = send(proto.enter(1), 0.0)
    assert proto.parse(rep.arbitration_id, bytes(rep.data), True)[1].faults == 0
    assert C.decode_feedback(rep.arbitration_id, bytes(rep.data)).mode == cg.MODE_RUN
    tripped_at, report = None, None
    t = 0.0
    while t < 20.0 and tripped_at is None:
        t += 0.01
        out = send(proto.command(1, 0.0, 0.0, 0.0, 0.0, 12.0), t)
        fb = C.decode_feedback(out[0].arbitration_id, bytes(out[0].data))
        if fb.faults & cg.OVER_TEMPERATURE:
            tripped_at, report = t, out[1:]
    assert tripped_at == pytest.approx(16.0, abs=0.1)
    assert fb.mode == cg.MODE_RESET and fb.temperature >= 80.0 and not emu.servos[0].motor_mode
    assert len(report) == 1 and cg.split_id(report[0].arbitration_id)[0] == cg.FAULT_REPORT
    assert cg.decode_fault_report(bytes(report[0].data)) == (1, 1)
    send(proto.enter(1), t + 0.01)
    assert not emu.servos[0].motor_mode  # refuses to run while faulted
    send(proto.clear_faults(1), t + 0.02)
    assert emu.servos[0].tripped  # still above 75 °C: the fault stays
    (rep,) = send(proto.clear_faults(1), t + 60.0)  # a minute later, torque off
    assert C.decode_feedback(rep.arbitration_id, bytes(rep.data)).faults == 0
    assert emu.temperatures()[0] < 75.0
    send(proto.enter(1), t + 60.01)
    assert emu.servos[0].motor_mode


def test_emulated_parameters_set_id_and_run_mode(cg_robot):
    emu = EmulatedRobot(cg_robot.servo_map, cg_robot.actuator,
                        random_mounting(np.random.default_rng(2), cg_robot))
    (rep,) = emu._handle("can0", 2, _msg(cg.param_read(3, 0, "VBUS")), 0.0)
    assert cg.split_id(rep.arbitration_id) == (cg.PARAM_READ, 3, 0)
    assert cg.decode_param(bytes(rep.data))[1] == pytest.approx(24.0)
    emu._handle("can0", 1, _msg(cg.param_write(2, 0, "limit_torque", 0.5)), 0.0)
    emu._handle("can0", 1, _msg(cg.enable(2, 0)), 0.0)
    emu._handle("can0", 1, _msg(C.encode_command(2, 0.0, 0.0, 0.0, 0.0, 3.0)), 0.001)
    (rep,) = emu._handle("can0", 1, _msg(C.encode_command(2, 0.0, 0.0, 0.0, 0.0, 3.0)), 0.01)
    fb = C.decode_feedback(rep.arbitration_id, bytes(rep.data))
    assert fb.torque == pytest.approx(0.5, abs=STEP["torque"])  # limit_torque holds it
    emu._handle("can0", 2, _msg(cg.param_write(3, 0, "run_mode", 2)), 0.001)
    emu._handle("can0", 2, _msg(C.encode_command(3, 1.0, 0.0, 5.0, 0.1, 0.0)), 0.002)
    assert emu.servos[2].cmd == (0.0, 0.0, 0.0, 0.0, 0.0)  # not in operation-control mode
    (rep,) = emu._handle("can0", 2, _msg(cg.set_can_id(3, 0, 42)), 0.003)
    assert cg.split_id(rep.arbitration_id) == (cg.DEVICE_ID, 42, cg.DEVICE_ID_TARGET)
    assert emu.servos[2].servo_id == 42
    emu.set_fault_bits(5, cg.UNCALIBRATED)
    (rep,) = emu._handle("can0", 5, _msg(cg.enable(6, 0)), 0.004)
    fb = C.decode_feedback(rep.arbitration_id, bytes(rep.data))
    assert fb.faults == cg.UNCALIBRATED and fb.mode == cg.MODE_RESET


def test_family_follows_the_robot_description(cg_robot, robot):
    mounting = random_mounting(np.random.default_rng(3), cg_robot)
    assert isinstance(EmulatedRobot(cg_robot.servo_map, cg_robot.actuator, mounting).family,
                      CyberGearFamily)
    assert EmulatedRobot(robot.servo_map, robot.actuator, mounting).family.name == "mit"


@pytest.fixture
def rig(cg_robot):
    mounting = random_mounting(np.random.default_rng(3), cg_robot)
    emu = EmulatedRobot(cg_robot.servo_map, cg_robot.actuator, mounting).start()
    bus = factory.open_can(cg_robot, interface="virtual", channels=emu.bus_channels())
    yield emu, bus, mounting
    bus.close()
    emu.stop()


def _wait_for(condition, timeout=2.0):
    """The emulated servos answer from threads a stalled VM may hold back a little."""
    deadline = time.time() + timeout
    while not condition():
        assert time.time() < deadline, "condition not met in time"
        time.sleep(0.005)


def test_servobus_reads_positions_on_the_emulated_cybergear_robot(rig):
    emu, bus, mounting = rig
    res = bus.read_positions()
    if not res.complete:  # a stalled virtual machine; the next one is the real test
        res = bus.read_positions()
    assert res.complete
    np.testing.assert_allclose(res.position, mounting.to_raw(emu.model_angles()).reshape(12),
                               atol=STEP["position"])
    assert bus.counters.unknown == 0 and bus.counters.malformed == 0


def test_servobus_enter_command_exit_on_the_emulated_cybergear_robot(rig):
    emu, bus, mounting = rig
    bus.enter_motor_mode()
    _wait_for(lambda: all(emu.in_motor_mode()))
    target = mounting.to_raw(np.full((4, 3), 0.2)).reshape(12)
    for _ in range(150):
        res = bus.cycle(target, 0.0, 20.0, 0.5, 0.0)
        time.sleep(0.002)
    np.testing.assert_allclose(emu.model_angles(), 0.2, atol=5e-3)
    assert res.complete
    assert all(25.0 <= t < 30.0 for t in emu.temperatures())  # holding costs little heat
    bus.exit_motor_mode()
    _wait_for(lambda: not any(emu.in_motor_mode()))
    with pytest.raises(SetpointError, match="torque 13"):
        bus.send(target, 0.0, 20.0, 0.5, 13.0)


def test_shipped_trot_runs_on_the_emulated_cybergear_robot(cg_robot):
    """The runtime, unchanged, on the CyberGear robot; every servo is told to stop (type 4)
    at the end, and the CAN trace decodes with the DBC."""
    gait = load_gait(packaged("trot-sprint.yaml"), cg_robot)
    mounting = random_mounting(np.random.default_rng(5), cg_robot)
    with tempfile.TemporaryDirectory() as tmp:
        trace_path = Path(tmp) / "trace.log"
        trace = CanTrace(trace_path)
        with EmulatedRobot(cg_robot.servo_map, cg_robot.actuator, mounting) as emu:
            with factory.open_can(cg_robot, interface="virtual", channels=emu.bus_channels(),
                                  trace=trace) as bus:
                rt = Runtime(gait, cg_robot, mounting, bus, RuntimeSettings(cycles=1))
                rt.bounds = emulated_bounds(rt.bounds)  # the emulator shares this process
                summary = rt.run()
            trace.close()
            _wait_for(lambda: not any(emu.in_motor_mode()))
        frames = list(can.LogReader(str(trace_path)))
    assert summary.exit_code == EXIT_OK, summary.stop
    assert summary.cycles >= 1
    assert all(m.is_extended_id for m in frames)
    stops = {m.arbitration_id & 0xFF for m in frames
             if cg.split_id(m.arbitration_id)[0] == cg.STOP}
    assert stops == set(range(1, 13))
    db = cantools.database.load_file(DBC)
    kinds = {}
    for m in frames:
        msg = db.get_message_by_frame_id(cg.dbc_key(m.arbitration_id))
        msg.decode(bytes(m.data))
        kinds[msg.name.split("_")[0]] = kinds.get(msg.name.split("_")[0], 0) + 1
    assert {"Control", "Feedback", "Enable", "Stop"} <= set(kinds)


def test_servobus_without_a_protocol_speaks_the_one_the_map_names(cg_robot):
    """ServoBus.open (the demo's and older callers' way in) follows servos.protocol; it never
    falls back to MIT frames on a CyberGear robot."""
    from firmware_tools.servos.canbus import ServoBus

    bus = ServoBus(cg_robot.servo_map, cg_robot.actuator, {})
    assert isinstance(bus.protocol, cg.CyberGearProtocol) and bus.protocol.master_id == 0


class _KillAt:
    """A recorder that, at a tick, makes one emulated servo go silent."""

    def __init__(self, emu, at, joint):
        self.emu, self.at, self.joint = emu, at, joint

    def tick(self, tick, *args):
        if tick == self.at:
            self.emu.inject(self.joint, "dead")

    def event(self, *args, **kwargs):
        pass

    def close(self):
        pass


def test_dead_cybergear_servo_mid_run_is_a_safe_stop_with_stop_frames(cg_robot):
    from firmware_tools.runtime.loop import EXIT_FAULT

    gait = load_gait(packaged("trot-sprint.yaml"), cg_robot)
    mounting = random_mounting(np.random.default_rng(6), cg_robot)
    with tempfile.TemporaryDirectory() as tmp:
        trace_path = Path(tmp) / "trace.log"
        trace = CanTrace(trace_path)
        with EmulatedRobot(cg_robot.servo_map, cg_robot.actuator, mounting) as emu:
            with factory.open_can(cg_robot, interface="virtual", channels=emu.bus_channels(),
                                  trace=trace) as bus:
                summary = Runtime(gait, cg_robot, mounting, bus, RuntimeSettings(cycles=20),
                                  _KillAt(emu, 60, 4)).run()
            trace.close()
            _wait_for(lambda: not any(emu.in_motor_mode()[j] for j in range(12) if j != 4))
        frames = list(can.LogReader(str(trace_path)))
    assert summary.exit_code == EXIT_FAULT
    assert any("FR q2" in f for f in summary.faults), summary.faults
    stops = {m.arbitration_id & 0xFF for m in frames
             if cg.split_id(m.arbitration_id)[0] == cg.STOP}
    assert stops == set(range(1, 13))  # the safe stop ends in this family's stop frames


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "firmware_tools", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=120)


def test_servos_command_on_the_emulated_cybergear_robot(tmp_path):
    """`firmware-tools servos --robot robot-cybergear.yaml --bus virtual`, unchanged: all 12
    answer, the load is that of 29-bit frames, and the trace decodes with the DBC."""
    res = _cli("servos", "--robot", str(ROBOT_PATH), "--bus", "virtual", "--can-log",
               str(tmp_path / "servos.log"), cwd=tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "3840 bits/cycle" in res.stdout and "max 260 Hz" in res.stdout
    db = cantools.database.load_file(DBC)
    names = {db.get_message_by_frame_id(cg.dbc_key(m.arbitration_id)).name.split("_")[0]
             for m in can.LogReader(str(tmp_path / "servos.log"))}
    assert names == {"Control", "Feedback"}
    res = _cli("servos", "--robot", str(ROBOT_PATH), "--bus", "virtual", "--rate", "300",
               cwd=tmp_path)
    assert "115% at 300 Hz (max 260 Hz) TOO SLOW" in res.stdout  # 3840 x 300 / 1e6 = 1.152


# ------------------------------------------------------------------ a mixed robot

MIXED_PATH = packaged("robot-mixed.yaml")
MIT_DBC = Path(servos_pkg.__file__).parent / "mit_cheetah.dbc"
MIT_EXIT = bytes.fromhex("fffffffffffffffd")


def _decode_trace_per_channel(path):
    """Every frame of a mixed robot's trace decoded with its channel's own DBC: can0 (FL, FR)
    with the MIT one, can1 (RL, RR) with the CyberGear one. Returns {channel: {name: n}}."""
    dbcs = {"can0": cantools.database.load_file(MIT_DBC),
            "can1": cantools.database.load_file(DBC)}
    seen: dict[str, dict[str, int]] = {"can0": {}, "can1": {}}
    for m in can.LogReader(str(path)):
        assert m.is_extended_id == (m.channel == "can1"), m  # 11-bit on can0, 29-bit on can1
        key = cg.dbc_key(m.arbitration_id) if m.is_extended_id else m.arbitration_id
        msg = dbcs[m.channel].get_message_by_frame_id(key)
        msg.decode(bytes(m.data))
        seen[m.channel][msg.name] = seen[m.channel].get(msg.name, 0) + 1
    return seen


def test_mixed_robot_servos_calibration_and_run_through_the_cli(tmp_path):
    """FL/FR on MIT servos (can0), RL/RR on CyberGear servos (can1), emulated: `servos` and
    `run` unchanged, a calibration as the demo makes it; each channel's trace decodes with
    its own DBC; the run ends with MIT exit frames on can0 and CyberGear type 4 stops on
    can1."""
    robot = load_robot(MIXED_PATH)
    truth = tmp_path / "truth.yaml"
    random_mounting(np.random.default_rng(7), robot).save(truth)
    res = _cli("servos", "--robot", str(MIXED_PATH), "--bus", "virtual", "--emulator-truth",
               str(truth), "--can-log", str(tmp_path / "servos.log"), cwd=tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    # can0: 6 x (135 + 115) = 1500 bits, 667 Hz; can1: 6 x (160 + 160) = 1920 bits, 521 Hz
    assert "channel can0: 6 servos, 1500 bits/cycle" in res.stdout and "max 667 Hz" in res.stdout
    assert "channel can1: 6 servos, 1920 bits/cycle" in res.stdout and "max 521 Hz" in res.stdout
    rows = {ln[:5]: ln for ln in res.stdout.splitlines() if ln[:2] in ("FL", "FR", "RL", "RR")}
    assert "25.0" in rows["RL q1"] and "—" in rows["FL q1"].split("N·m")[-1]  # °C: CyberGear's
    seen = _decode_trace_per_channel(tmp_path / "servos.log")
    assert set(seen["can0"]) == {f"Command_{i}" for i in range(1, 7)} | {"Reply"}
    assert set(seen["can1"]) == ({f"Control_{i}" for i in range(7, 13)}
                                 | {f"Feedback_{i}" for i in range(7, 13)})

    # the calibration as the demo makes it (in-process: `calibrate`'s first read is not
    # retried, and two emulator threads of a loaded test process can miss its 5 ms)
    from firmware_tools.calibration.jig import load_jig
    from firmware_tools.calibration.procedure import calibrate
    from hil.operator import EmulatedOperator

    mounting = load_calibration(truth)
    with EmulatedRobot(robot.servo_map, robot.actuator, mounting) as emu:
        with factory.open_can(robot, interface="virtual", channels=emu.bus_channels()) as bus:
            result = calibrate(bus, robot, load_jig(None, robot),
                               EmulatedOperator(emu, robot, np.random.default_rng(7)),
                               [0, 1, 2, 3])
    cal = result.calibration.save(tmp_path / "C.yaml")
    assert np.array_equal(result.calibration.sign, mounting.sign)
    assert np.abs(result.calibration.offset - mounting.offset).max() < 0.002

    res = _cli("run", str(packaged("trot-sprint.yaml")), "--robot", str(MIXED_PATH), "--bus",
               "virtual", "--emulator-truth", str(truth), "--calibration", str(cal),
               "--cycles", "1", "--force", "--can-log", str(tmp_path / "run.log"), cwd=tmp_path)
    assert res.returncode == EXIT_OK, res.stdout + res.stderr
    assert "controlled stop (completed 1 cycles)" in res.stdout
    seen = _decode_trace_per_channel(tmp_path / "run.log")
    assert {"Enable_7", "Stop_12", "Control_9", "Feedback_10"} <= set(seen["can1"])
    frames = list(can.LogReader(str(tmp_path / "run.log")))
    exits = {m.arbitration_id for m in frames if m.channel == "can0" and not m.is_rx
             and bytes(m.data) == MIT_EXIT}
    stops = {m.arbitration_id & 0xFF for m in frames if m.channel == "can1"
             and cg.split_id(m.arbitration_id)[0] == cg.STOP}
    assert exits == set(range(1, 7)) and stops == set(range(7, 13))


def test_dead_servo_on_a_mixed_robot_is_a_safe_stop_in_each_familys_frames():
    """A CyberGear servo (RL q2, id 8 on can1) goes silent mid-run: the safe stop damps, then
    tells every servo to stop in its own family's frames."""
    from firmware_tools.runtime.loop import EXIT_FAULT

    robot = load_robot(MIXED_PATH)
    gait = load_gait(packaged("trot-sprint.yaml"), robot)
    mounting = random_mounting(np.random.default_rng(6), robot)
    with tempfile.TemporaryDirectory() as tmp:
        trace_path = Path(tmp) / "trace.log"
        trace = CanTrace(trace_path)
        with EmulatedRobot(robot.servo_map, robot.actuator, mounting) as emu:
            with factory.open_can(robot, interface="virtual", channels=emu.bus_channels(),
                                  trace=trace) as bus:
                summary = Runtime(gait, robot, mounting, bus, RuntimeSettings(cycles=20),
                                  _KillAt(emu, 60, 7)).run()
            trace.close()
            _wait_for(lambda: not any(emu.in_motor_mode()[j] for j in range(12) if j != 7))
        frames = list(can.LogReader(str(trace_path)))
    assert summary.exit_code == EXIT_FAULT
    assert any("RL q2 (id 8 on can1)" in f for f in summary.faults), summary.faults
    exits = {m.arbitration_id for m in frames if m.channel == "can0" and not m.is_rx
             and bytes(m.data) == MIT_EXIT}
    stops = {m.arbitration_id & 0xFF for m in frames if m.channel == "can1"
             and cg.split_id(m.arbitration_id)[0] == cg.STOP}
    assert exits == set(range(1, 7)) and stops == set(range(7, 13))
    # no frame crossed families: nothing 29-bit on can0, nothing 11-bit on can1
    assert all(m.is_extended_id == (m.channel == "can1") for m in frames)
