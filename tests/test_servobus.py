"""ServoBus with the emulated robot on python-can's virtual bus."""

from __future__ import annotations

import copy
import re
import time

import can
import numpy as np
import pytest
import yaml

from firmware_tools.calibration.file import random_mounting
from firmware_tools.model.robot import DEFAULT_ROBOT_PATH, robot_from_dict
from firmware_tools.servos.canbus import CanTrace, ServoBus
from firmware_tools.servos.load import bus_load, frame_bits
from hil.emulator import EmulatedRobot


def wait_for(condition, timeout=2.0):
    """The emulated servos answer from threads a stalled VM may hold back a little."""
    deadline = time.time() + timeout
    while not condition():
        assert time.time() < deadline, "condition not met in time"
        time.sleep(0.005)


def settled(bus, n=5):
    """The cycle with the fewest missing replies out of ``n``: a virtual machine can stall
    a whole process for tens of ms, which looks like every servo missing one reply."""
    results = [bus.cycle(0.0) for _ in range(n)]
    return min(results, key=lambda r: len(r.missing)), results


@pytest.fixture
def rig(robot):
    mounting = random_mounting(np.random.default_rng(3), robot)
    emu = EmulatedRobot(robot.servo_map, robot.actuator, mounting).start()
    bus = ServoBus.open(robot.servo_map, robot.actuator, interface="virtual",
                        channels=emu.bus_channels())
    yield emu, bus, mounting
    bus.close()
    emu.stop()


def test_a_cycle_gets_all_twelve_replies(rig):
    emu, bus, mounting = rig
    res = bus.cycle(0.0)  # torque off: nobody moves
    if not res.complete:  # a stalled virtual machine; the next one is the real test
        res = bus.cycle(0.0)
    assert res.complete and res.missing == []
    np.testing.assert_allclose(res.position, mounting.to_raw(emu.model_angles()).reshape(12),
                               atol=4e-4)
    assert bus.counters.sent == bus.counters.received


def test_motor_mode_moves_the_joints_and_exit_releases_them(rig):
    emu, bus, mounting = rig
    bus.enter_motor_mode()
    wait_for(lambda: all(emu.in_motor_mode()))
    target = mounting.to_raw(np.full((4, 3), 0.2)).reshape(12)
    for _ in range(150):
        res = bus.cycle(target, 0.0, 20.0, 0.5, 0.0)
        time.sleep(0.002)
    np.testing.assert_allclose(emu.model_angles(), 0.2, atol=5e-3)
    assert res.complete
    bus.exit_motor_mode()
    wait_for(lambda: not any(emu.in_motor_mode()))


def test_dead_servo_is_reported_by_id_within_the_timeout(rig):
    emu, bus, _ = rig
    emu.inject(4, "dead")
    res, results = settled(bus)
    assert all(4 in r.missing for r in results)
    took = min(r.elapsed for r in results)
    assert res.missing == [4]
    assert "FR q2 (id 5 on can0)" in bus.describe_missing(res.missing)
    assert took < bus.timeout + 0.05
    assert np.isnan(res.position[4]) and np.isfinite(np.delete(res.position, 4)).all()


def test_garbage_and_unknown_frames_are_ignored_and_counted(rig):
    emu, bus, _ = rig
    emu.inject(2, "garbage")
    intruder = can.Bus(interface="virtual", channel=emu.bus_channels()["can0"])
    try:
        intruder.send(can.Message(arbitration_id=0x321, data=b"\x01\x02", is_extended_id=False))
        intruder.send(can.Message(arbitration_id=0, data=bytes([99, 0, 0, 0, 0, 0]),
                                  is_extended_id=False))
        intruder.send(can.Message(arbitration_id=0, data=b"\x05\x00", is_extended_id=False))
        res, results = settled(bus)
    finally:
        intruder.shutdown()
    assert res.missing == [2] and all(2 in r.missing for r in results)
    c = bus.counters
    assert c.unknown >= 2  # id 0x321, and servo id 99
    assert c.malformed >= 1
    valid = sum(12 - len(r.missing) for r in results)
    assert c.received == c.unknown + c.malformed + c.stale + valid


def test_late_replies_are_stale_next_cycle_not_taken_as_fresh(rig):
    emu, bus, _ = rig
    emu.inject(7, "late", delay=bus.timeout * 3)
    assert 7 in bus.cycle(0.0).missing
    time.sleep(bus.timeout * 4)
    emu.inject(7, "dead")
    res = bus.cycle(0.0)
    assert 7 in res.missing and bus.counters.stale >= 1


def two_channel_robot():
    data = yaml.safe_load(DEFAULT_ROBOT_PATH.read_text())
    data = copy.deepcopy(data)
    data["servos"]["channels"] = {"front": {"bitrate": 1000000}, "rear": {"bitrate": 500000}}
    for leg, base in (("FL", 1), ("FR", 4), ("RL", 1), ("RR", 4)):
        ch = "front" if leg[0] == "F" else "rear"
        data["servos"]["joints"][leg] = [[ch, base + j] for j in range(3)]
    return robot_from_dict(data, "two.yaml")


def test_servos_spread_over_two_virtual_channels():
    robot = two_channel_robot()
    mounting = random_mounting(np.random.default_rng(8), robot)
    with EmulatedRobot(robot.servo_map, robot.actuator, mounting) as emu:
        with ServoBus.open(robot.servo_map, robot.actuator, interface="virtual",
                           channels=emu.bus_channels()) as bus:
            assert set(bus.buses) == {"front", "rear"}
            res, _ = settled(bus, 3)
            assert res.complete
            expected = mounting.to_raw(emu.model_angles()).reshape(12)
            np.testing.assert_allclose(res.position, expected, atol=4e-4)
            emu.inject(9, "dead")  # RR q1: id 4 on rear (same id as FR q1 on front)
            assert settled(bus, 3)[0].missing == [9]
    loads = {ld.channel: ld for ld in bus_load(robot.servo_map)}
    assert loads["front"].servos == 6 and loads["front"].bits_per_cycle == 6 * 250
    assert loads["rear"].max_rate == pytest.approx(500000 / 1500)


def test_bus_load_figures():
    assert frame_bits(8) == 135 and frame_bits(6) == 115  # worst-case stuffing
    from firmware_tools.model.hardware import default_servo_map

    (ld,) = bus_load(default_servo_map())
    assert ld.bits_per_cycle == 3000 and ld.max_rate == pytest.approx(1e6 / 3000)
    assert ld.load_at(200) == pytest.approx(0.6)


@pytest.mark.parametrize("suffix", [".log", ".asc", ".blf", ".csv"])
def test_can_trace_records_both_directions(rig, tmp_path, suffix, robot):
    emu, _, _ = rig
    path = tmp_path / f"trace{suffix}"
    trace = CanTrace(path)
    bus = ServoBus.open(robot.servo_map, robot.actuator, interface="virtual",
                        channels=emu.bus_channels(), trace=trace)
    try:
        bus.cycle(0.0)
        bus.enter_motor_mode()
        bus.exit_motor_mode()
    finally:
        bus.close()
        trace.close()
    frames = list(can.LogReader(str(path)))
    c = bus.counters
    assert c.sent == 36  # 3 x 12 commands
    # every frame in both directions; replies a stalled VM delayed past a timeout are
    # still recorded when they arrive (as stale ones), so count what the bus saw
    assert len(frames) == trace.frames == c.sent + c.received
    ids = [f.arbitration_id for f in frames]
    assert ids.count(0) == c.received > 0  # the replies, on the master id
    assert sorted(set(ids) - {0}) == list(range(1, 13))
    if suffix == ".asc":
        text = path.read_text()
        assert " Rx " in text and " Tx " in text


def test_watchdog_takes_torque_off_when_commands_stop(rig):
    emu, bus, _ = rig
    emu.watchdog = 0.05
    bus.enter_motor_mode()
    time.sleep(0.12)
    bus.cycle(0.0)  # any frame makes the emulator catch up with time
    wait_for(lambda: not any(emu.in_motor_mode()))
    assert all(s.watchdog_trips == 1 for s in emu.servos)


def test_servos_command_on_the_virtual_bus(tmp_path):
    from tests.test_cli import cli

    log = tmp_path / "t.log"
    res = cli("servos", "--bus", "virtual", "--can-log", str(log))
    assert res.returncode == 0, res.stderr
    assert "FL q1   id 1 can0" in res.stdout and "max 333 Hz" in res.stdout
    sent, received = (int(v) for v in
                      re.search(r"frames: (\d+) sent, (\d+) received", res.stdout).groups())
    assert sent % 12 == 0 and sent >= 12
    assert len(list(can.LogReader(str(log)))) == sent + received
    res = cli("servos", "--bus", "virtual", "--channel", "nope=x")
    assert res.returncode == 2 and "unknown robot channel" in res.stderr


# ------------------------------------------------------------------ mixed robots

MIXED_PATH = DEFAULT_ROBOT_PATH.parent / "robot-mixed.yaml"


def mixed_data():
    return yaml.safe_load(MIXED_PATH.read_text())


def test_protocol_per_channel_and_per_joint_is_read_most_specific_first():
    from firmware_tools.model.hardware import ACTUATOR_RANGES

    robot = robot_from_dict(mixed_data(), MIXED_PATH)
    m = robot.servo_map
    assert m.protocol == "mit" and m.protocols == ("mit", "cybergear") and m.mixed
    assert [m.protocol_of(j) for j in range(12)] == ["mit"] * 6 + ["cybergear"] * 6
    assert m.protocol_field(7) == "servos.channels.can1.protocol"
    assert "protocol" not in m.channels["can1"].options  # never passed to python-can
    # each family its own ranges; the model's ranges are what every joint can carry
    a = robot.actuator
    assert a.ranges_for("mit") == ACTUATOR_RANGES["mit"]
    assert a.ranges_for("cybergear") == ACTUATOR_RANGES["cybergear"]
    assert a.ranges.torque == (-12.0, 12.0) and a.ranges.velocity == (-30.0, 30.0)
    assert a.ranges.position == (-12.5, 12.5)  # MIT's ±12.5 within CyberGear's ±4π
    # per joint: a third element, or the mapping form; the joint beats its channel
    data = mixed_data()
    data["servos"]["joints"]["FL"][2] = ["can0", 3, "cybergear"]
    data["servos"]["joints"]["RR"][0] = {"channel": "can1", "id": 10, "protocol": "mit"}
    data["servos"]["joints"]["RR"][1] = {"channel": "can1", "id": 11}
    m = robot_from_dict(data, MIXED_PATH).servo_map
    assert [m.protocol_of(j) for j in (2, 9, 10)] == ["cybergear", "mit", "cybergear"]
    assert m.protocol_field(2) == "servos.joints.FL[2].protocol"
    # a one-protocol robot keeps today's form: no per-joint tuple at all
    one = robot_from_dict(yaml.safe_load(DEFAULT_ROBOT_PATH.read_text()), "one.yaml")
    assert one.servo_map.joint_protocols == () and not one.servo_map.mixed
    assert one.actuator.ranges == one.actuator.ranges_for("mit") == ACTUATOR_RANGES["mit"]


def _edit(path: tuple, value):
    data = mixed_data()
    node = data
    for key in path[:-1]:
        node = node[key]
    if value is _DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return data


_DELETE = object()


@pytest.mark.parametrize(("path", "value", "words"), [
    (("servos", "joints", "FL", 0), ["can0"], r"servos\.joints\.FL\[0\]: must be \[channel, "
     r"CAN id\], \[channel, CAN id, protocol\] or \{channel: NAME, id: N, protocol: NAME\}"),
    (("servos", "joints", "FL", 0), ["can0", 1, "mit", 4], r"servos\.joints\.FL\[0\]: must be"),
    (("servos", "joints", "FL", 0), {"channel": "can0", "id": 1, "proto": "mit"},
     r"servos\.joints\.FL\[0\].*proto"),
    (("servos", "joints", "FL", 0), {"id": 1}, r"servos\.joints\.FL\[0\]\.channel: missing"),
    (("servos", "joints", "FL", 0), ["can0", 1, 7], r"servos\.joints\.FL\[0\]\.protocol: must "
     "be a non-empty string"),
    (("servos", "channels", "can1", "protocol"), "", r"servos\.channels\.can1\.protocol"),
    (("actuator", "families"), {"canopen": {"model": "mit"}},
     r"actuator\.families\.canopen: no joint speaks 'canopen' \(the joints speak mit, "
     r"cybergear\)"),
    (("actuator", "families"), {"mit": {}, "cybergear": {}},
     r"actuator\.families\.mit: 'mit' is servos\.protocol"),
    (("actuator", "families"), {"cybergear": {"model": "robstride-99"}},
     r"actuator\.families\.cybergear\.model: unknown actuator model 'robstride-99'"),
    (("actuator", "families"), {"cybergear": {"torque": [5, -5]}},
     r"actuator\.families\.cybergear\.torque: needs low < high"),
    (("actuator", "families"), {"cybergear": {"speed": [0, 1]}},
     r"actuator\.families\.cybergear.*speed"),
    (("actuator", "families"), {"cybergear": {"kp": [600, 700]}},
     r"actuator\.kp: the families' kp ranges do not overlap \(mit: \[0\.0, 500\.0\], "
     r"cybergear: \[600\.0, 700\.0\]\)"),
    (("actuator", "run_kd"), 4.5, None),  # within both kd ranges: fine
    (("actuator", "families"), {"cybergear": {"kd": [0, 4]}, }, None),
])
def test_mixed_robot_errors_name_the_field(path, value, words):
    from firmware_tools.io.errors import FileFormatError

    data = _edit(path, value)
    if words is None:
        robot_from_dict(data, MIXED_PATH)
        return
    with pytest.raises(FileFormatError, match=words) as err:
        robot_from_dict(data, MIXED_PATH)
    assert "\n" not in str(err.value) and str(MIXED_PATH) in str(err.value)


def test_gains_must_fit_every_family_and_overrides_narrow_one_family():
    from firmware_tools.io.errors import FileFormatError

    data = _edit(("actuator", "families"), {"cybergear": {"model": "cybergear", "kd": [0, 0.4]}})
    with pytest.raises(FileFormatError, match=r"actuator\.run_kd: 0\.5 outside the encodable "
                       r"range \[0\.0, 0\.4\] \(of every family\)"):
        robot_from_dict(data, MIXED_PATH)
    data = _edit(("actuator", "families"), {"cybergear": {"model": "robstride-01",
                                                          "torque": [-6, 6]}})
    a = robot_from_dict(data, MIXED_PATH).actuator
    assert a.model_for("cybergear") == "robstride-01" and a.model_for("mit") == "mit"
    assert a.ranges_for("cybergear").torque == (-6.0, 6.0)
    assert a.ranges_for("cybergear").velocity == (-44.0, 44.0)  # RS-01's
    assert a.ranges_for("mit").torque == (-18.0, 18.0) and a.ranges.torque == (-6.0, 6.0)
    # actuator.model is for servos.protocol's joints: refused when no joint speaks it
    data = mixed_data()
    data["servos"]["channels"]["can0"]["protocol"] = "cybergear"  # no joint speaks mit
    base = {k: v for k, v in data["actuator"].items() if k not in ("model", "families")}
    data["actuator"] = {**base, "model": "mit"}  # (a section holds its gains: edges)
    with pytest.raises(FileFormatError, match=r"actuator\.model: is for the joints of "
                       r"servos\.protocol 'mit', and no joint speaks it \(they speak "
                       r"cybergear\)"):
        robot_from_dict(data, MIXED_PATH)
    data["actuator"] = {**base, "families": {"cybergear": {"model": "robstride-02"}}}
    assert robot_from_dict(data, MIXED_PATH).actuator.ranges_for("cybergear").velocity == (
        -44.0, 44.0)


def test_a_one_protocol_robot_without_a_model_takes_its_protocols_ranges():
    """servos.protocol cybergear and no actuator.model: CyberGear's ranges (a CyberGear frame
    read with MIT's ±18 N·m would be a different torque), not MIT's."""
    from firmware_tools.model.hardware import ACTUATOR_RANGES

    data = yaml.safe_load((DEFAULT_ROBOT_PATH.parent / "robot-cybergear.yaml").read_text())
    del data["actuator"]["model"]
    assert robot_from_dict(data, "cg.yaml").actuator.ranges == ACTUATOR_RANGES["cybergear"]


def test_unknown_protocols_and_narrow_ids_name_the_joint_or_channel():
    from firmware_tools.io.errors import FileFormatError
    from firmware_tools.servos import factory

    data = _edit(("servos", "joints", "RL", 2), ["can1", 9, "canopen"])
    with pytest.raises(FileFormatError, match=r"servos\.joints\.RL\[2\]\.protocol: unknown "
                       r"protocol 'canopen' \(known: cybergear, mit\)"):
        factory.protocols_for(robot_from_dict(data, MIXED_PATH))
    data = _edit(("servos", "channels", "can1", "protocol"), "canopen")
    del data["actuator"]["families"]  # (else: "no joint speaks 'cybergear' (... canopen)")
    with pytest.raises(FileFormatError, match=r"servos\.channels\.can1\.protocol: unknown "
                       "protocol 'canopen'"):
        factory.check_rate(robot_from_dict(data, MIXED_PATH), 100.0)
    # ids beyond one byte: refused on a CyberGear joint, fine on an MIT one
    data = _edit(("servos", "joints", "FL", 0), ["can0", 300])
    factory.protocols_for(robot_from_dict(data, MIXED_PATH))
    data = _edit(("servos", "joints", "RR", 2), ["can1", 300])
    with pytest.raises(FileFormatError, match=r"servos: RR q3 \(id 300 on can1\).*one byte"):
        factory.protocols_for(robot_from_dict(data, MIXED_PATH))


def test_bus_load_per_channel_from_the_frames_used_there():
    """can0: 6 MIT servos x (135 + 115) = 1500 bits, 1e6 / 1500 = 667 Hz; can1: 6 CyberGear
    servos x (160 + 160) = 1920 bits, 521 Hz. One channel with 9 MIT and 3 CyberGear joints:
    9 x 250 + 3 x 320 = 3210 bits, 311 Hz."""
    from firmware_tools.servos import factory

    robot = robot_from_dict(mixed_data(), MIXED_PATH)
    loads = {ld.channel: ld for ld in bus_load(
        robot.servo_map, factory.joint_bits(robot.servo_map, factory.protocols_for(robot)))}
    assert (loads["can0"].bits_per_cycle, loads["can0"].protocols) == (1500, ("mit",))
    assert (loads["can1"].bits_per_cycle, loads["can1"].protocols) == (1920, ("cybergear",))
    assert int(loads["can1"].max_rate) == 520 and round(loads["can0"].max_rate) == 667
    factory.check_rate(robot, 520.0)
    with pytest.raises(Exception, match=r"channel can1 carries at most 521 Hz \(6 cybergear "
                       r"servos, 1920 bits per cycle"):
        factory.check_rate(robot, 600.0)
    one = one_channel_mixed()
    (ld,) = bus_load(one.servo_map, factory.joint_bits(one.servo_map,
                                                       factory.protocols_for(one)))
    assert ld.bits_per_cycle == 3210 and ld.protocols == ("mit", "cybergear")
    with pytest.raises(ValueError, match="3 figures for 12 joints"):
        bus_load(one.servo_map, [1, 2, 3])


def one_channel_mixed():
    """All 12 on can0: MIT, but the rear right leg's three CyberGear, set per joint."""
    data = mixed_data()
    data["servos"]["channels"] = {"can0": {"bitrate": 1000000}}
    for leg, base in (("FL", 1), ("FR", 4), ("RL", 7)):
        data["servos"]["joints"][leg] = [["can0", base + j] for j in range(3)]
    data["servos"]["joints"]["RR"] = [["can0", 10, "cybergear"],
                                      {"channel": "can0", "id": 11, "protocol": "cybergear"},
                                      ["can0", 12, "cybergear"]]
    return robot_from_dict(data, "one-channel-mixed.yaml")


@pytest.mark.parametrize("make", ["two channels", "one channel"])
def test_a_mixed_robot_on_the_emulator_speaks_each_joints_protocol(make, tmp_path):
    """Each servo answers its own family's frames only; the bus reads both families' replies
    on one channel or two; enter, command and exit reach all 12."""
    from firmware_tools.servos import cybergear as cg
    from firmware_tools.servos import factory
    from hil.emulator import CyberGearFamily, MitFamily

    robot = robot_from_dict(mixed_data(), MIXED_PATH) if make == "two channels" \
        else one_channel_mixed()
    cg_joints = [j for j in range(12) if robot.servo_map.protocol_of(j) == "cybergear"]
    mounting = random_mounting(np.random.default_rng(4), robot)
    trace = CanTrace(tmp_path / "t.log")
    with EmulatedRobot(robot.servo_map, robot.actuator, mounting) as emu:
        assert [type(f) for f in emu.joint_family] == [
            CyberGearFamily if j in cg_joints else MitFamily for j in range(12)]
        with factory.open_can(robot, interface="virtual", channels=emu.bus_channels(),
                              trace=trace) as bus:
            res, _ = settled(bus, 3)
            assert res.complete, res.missing
            np.testing.assert_allclose(res.position, mounting.to_raw(
                emu.model_angles()).reshape(12), atol=ACT_STEP)
            assert np.isnan(res.temperature[0]) and np.isfinite(res.temperature[cg_joints]).all()
            bus.enter_motor_mode()
            wait_for(lambda: all(emu.in_motor_mode()))
            target = mounting.to_raw(np.full((4, 3), 0.2)).reshape(12)
            for _ in range(150):
                bus.cycle(target, 0.0, 20.0, 0.5, 0.0)
                time.sleep(0.002)
            np.testing.assert_allclose(emu.model_angles(), 0.2, atol=5e-3)
            bus.exit_motor_mode()
            wait_for(lambda: not any(emu.in_motor_mode()))
            assert bus.counters.malformed == 0
        trace.close()
    frames = list(can.LogReader(str(tmp_path / "t.log")))
    for m in frames:
        if m.is_extended_id:  # 29-bit frames go to or come from CyberGear joints only
            kind, a, b = cg.split_id(m.arbitration_id)
            sid = b if kind != cg.FEEDBACK else a & 0xFF
            joint = robot.servo_map.joints.index((m.channel, sid))
            assert joint in cg_joints
        elif m.arbitration_id:  # an 11-bit command: to an MIT joint
            assert robot.servo_map.joints.index((m.channel, m.arbitration_id)) not in cg_joints
    stops = {(m.channel, m.arbitration_id & 0xFF) for m in frames
             if m.is_extended_id and cg.split_id(m.arbitration_id)[0] == cg.STOP}
    assert stops == {robot.servo_map.joints[j] for j in cg_joints}  # type 4 to CyberGear only
    exits = {(m.channel, m.arbitration_id) for m in frames if not m.is_extended_id
             and bytes(m.data) == bytes.fromhex("fffffffffffffffd")}
    assert exits == {robot.servo_map.joints[j] for j in range(12) if j not in cg_joints}


ACT_STEP = 4 * np.pi * 2 / 65535 + 1e-9  # one 16-bit position step of the wider range (±4π)


def test_a_mixed_bus_names_faults_in_each_joints_protocol_and_loads_each_channel():
    from firmware_tools.servos import cybergear as cg
    from firmware_tools.servos.mit import MitProtocol

    robot = robot_from_dict(mixed_data(), MIXED_PATH)
    bus = ServoBus(robot.servo_map, robot.actuator, {})  # no factory: built from the map
    assert [type(p) for p in bus.joint_protocol] == [MitProtocol] * 6 + [
        cg.CyberGearProtocol] * 6
    assert bus.joint_protocol[7].ranges.torque == (-12.0, 12.0)  # CyberGear's own ranges
    assert bus.joint_protocol[0].ranges.torque == (-18.0, 18.0)  # MIT's
    assert bus.describe_faults(cg.UNCALIBRATED, joint=7) == ["not calibrated"]
    assert bus.describe_faults(cg.UNCALIBRATED, joint=0) == []  # MIT servos report none
    assert bus.describe_faults(cg.UNCALIBRATED) == ["not calibrated"]  # whoever names it
    assert [(ld.channel, ld.bits_per_cycle) for ld in bus.load()] == [("can0", 1500),
                                                                      ("can1", 1920)]
    bus.check_rate(520.0)
    with pytest.raises(Exception, match="channel can1 carries at most 521 Hz"):
        bus.check_rate(530.0)
    # a CyberGear command is refused with CyberGear's range, an MIT one with MIT's
    from firmware_tools.servos.base import SetpointError

    with pytest.raises(SetpointError, match="torque 13"):
        bus.send(np.zeros(12), 0.0, 0.0, 0.0, np.r_[np.zeros(6), np.full(6, 13.0)])
    bus.buses = {}
