"""The Xiaomi CyberGear / RobStride private CAN protocol (pure functions, no I/O).

CAN 2.0 at 1 Mbit/s, 29-bit extended identifiers, every frame 8 data bytes::

    identifier bits 28-24  communication type
                    23-8   data area 2 (16 bits: a value; or, in identifier bits 15-8, its low
                           byte, the sender's id: the host's to a motor, the motor's to the host)
                    7-0    target id (the motor's id to a motor, the host's to the host)

Communication types spoken here (Xiaomi CyberGear instruction manual §4.1):

* 0  device id: the motor's answer to type 7, ``(0, motor id, 0xFE)``, 64-bit MCU id.
* 1  operation control: data area 2 = feed-forward torque; data = position, velocity,
  kp, kd, each a big-endian uint16 over the model's range.
* 2  feedback (motor -> host): data area 2 = mode (bits 23-22: 0 reset, 1 calibration,
  2 run), fault bits (21-16: uncalibrated, HALL encoder, magnetic encoder,
  over-temperature, over-current, under-voltage) and the motor id (15-8); target = host
  id; data = position, velocity, torque (big-endian uint16 over the ranges),
  winding temperature (big-endian uint16, °C x 10).
* 3  enable; 4 stop (``data[0] = 1``: also clear faults); 6 set mechanical zero
  (``data[0] = 1``); all answered by a type 2 feedback frame.
* 7  set CAN id: data area 2 = new id << 8 | host id, ``data[0] = 1``; answered by type 0.
* 17 / 18  parameter read / write: data = index (little-endian uint16), 2 zero bytes,
  value (little-endian: float32, or uint8 / int16 in the first bytes); a read is answered
  by type 17 from the motor (motor id in bits 15-8, host id as target), a write by type 2.
* 21 fault feedback: data = fault word, warning word (little-endian uint32 each).

A value x in [lo, hi] is sent as ``int((x - lo) * 65535 / (hi - lo))`` (truncation, as
the manual's ``float_to_uint``); read back as ``u * (hi - lo) / 65535 + lo``. The motor
firmware clamps an out-of-range value; here it is the caller's error
(:class:`CodecRangeError`, naming the value), never clamped or wrapped.

Ranges are per actuator model (:data:`firmware_tools.model.hardware.ACTUATOR_RANGES`):
CyberGear position ±4π (the manual's frame tables; its sample code's ``P_MIN -12.5`` is a
leftover of the MIT driver it was copied from), velocity ±30 rad/s, kp 0-500, kd 0-5,
torque ±12 N·m; RobStride RS-01 ±44 rad/s, ±17 N·m and so on.

Sources: Xiaomi CyberGear micromotor instruction manual, §4 "Driver communication
protocol", English translation github.com/belovictor/cybergear-docs
(instructionmanual/instructionmanual.md); project-sternbergia/cybergear_m5
(src/cybergear_driver.cpp, cybergear_driver_defs.hh: identifier layout, parameter
indices, little-endian parameter bytes); RobStride Dynamics' Python SDK
``robstride_dynamics`` 0.0.1 (table.py: the RobStride ranges). Byte order of the type 21
words is not stated in the manual; little-endian is assumed, as for the parameters
(the drive's MCU, a GD32F303, is little-endian).
"""

from __future__ import annotations

import math
import struct
from typing import NamedTuple

from firmware_tools.io.errors import UserError
from firmware_tools.model.hardware import ActuatorRanges, ServoMap
from firmware_tools.servos.load import frame_bits
from firmware_tools.servos.protocol import (
    MALFORMED,
    REPLY,
    UNKNOWN,
    CodecRangeError,
    Command,
    Frame,
    ServoProtocol,
    ServoReply,
)

# communication types
DEVICE_ID, CONTROL, FEEDBACK, ENABLE, STOP = 0, 1, 2, 3, 4
SET_ZERO, SET_CAN_ID, PARAM_READ, PARAM_WRITE, FAULT_REPORT = 6, 7, 17, 18, 21
FRAME_LENGTH = 8
DEVICE_ID_TARGET = 0xFE  # the target byte of a type 0 answer
MAX_ID = 0xFF  # motor and host ids are one byte
#: The motor ids type 7 gives: the CAN_ID parameter (0x200A) is a uint8 of 0-127 (manual
#: §3.3.3); 0 is left to the host (servos.master_id is 0 by default).
SETTABLE_IDS = range(1, 128)

# feedback frame (type 2): mode in identifier bits 23-22, fault bits in 21-16
MODES = {0: "reset", 1: "calibration", 2: "run"}
MODE_RESET, MODE_CALIBRATION, MODE_RUN = 0, 1, 2
UNDER_VOLTAGE, OVER_CURRENT, OVER_TEMPERATURE = 1 << 0, 1 << 1, 1 << 2
MAGNETIC_ENCODER, HALL_ENCODER, UNCALIBRATED = 1 << 3, 1 << 4, 1 << 5
FEEDBACK_FAULTS = {
    UNDER_VOLTAGE: "under-voltage",
    OVER_CURRENT: "over-current",
    OVER_TEMPERATURE: "over-temperature",
    MAGNETIC_ENCODER: "magnetic encoder fault",
    HALL_ENCODER: "HALL encoder fault",
    UNCALIBRATED: "not calibrated",
}

# fault feedback frame (type 21): bits of the fault word and of the warning word
FAULT_WORD_BITS = {
    0: "motor over-temperature (default 80 °C)",
    1: "driver chip fault",
    2: "under-voltage",
    3: "over-voltage",
    4: "phase B current sampling over-current",
    5: "phase C current sampling over-current",
    7: "encoder not calibrated",
    16: "phase A current sampling over-current",
}
OVERLOAD_BITS = 0xFF00  # bits 15-8: overload fault
WARNING_WORD_BITS = {0: "motor over-temperature warning (default 75 °C)"}


class Param(NamedTuple):
    index: int
    name: str
    fmt: str  # struct format of the value (little-endian), from byte 4


#: Single parameters readable and writable with types 17 / 18 (manual §4.1.12).
PARAMS: dict[str, Param] = {p.name: p for p in (
    Param(0x7005, "run_mode", "<B"),  # 0 operation control, 1 position, 2 speed, 3 current
    Param(0x7006, "iq_ref", "<f"),
    Param(0x700A, "spd_ref", "<f"),
    Param(0x700B, "limit_torque", "<f"),
    Param(0x7010, "cur_kp", "<f"),
    Param(0x7011, "cur_ki", "<f"),
    Param(0x7014, "cur_filt_gain", "<f"),
    Param(0x7016, "loc_ref", "<f"),
    Param(0x7017, "limit_spd", "<f"),
    Param(0x7018, "limit_cur", "<f"),
    Param(0x7019, "mechPos", "<f"),
    Param(0x701A, "iqf", "<f"),
    Param(0x701B, "mechVel", "<f"),
    Param(0x701C, "VBUS", "<f"),
    Param(0x701D, "rotation", "<h"),
    Param(0x701E, "loc_kp", "<f"),
    Param(0x701F, "spd_kp", "<f"),
    Param(0x7020, "spd_ki", "<f"),
)}
PARAMS_BY_INDEX: dict[int, Param] = {p.index: p for p in PARAMS.values()}
RUN_MODES = {"operation": 0, "position": 1, "speed": 2, "current": 3}


class Feedback(NamedTuple):
    servo_id: int
    host_id: int
    position: float
    velocity: float
    torque: float
    temperature: float  # °C
    faults: int  # FEEDBACK_FAULTS bits
    mode: int  # MODES


# --------------------------------------------------------------- identifier


def make_id(comm_type: int, data2: int, target: int) -> int:
    """The 29-bit identifier ``type << 24 | data2 << 8 | target``; raises for a field that
    does not fit (never masked into a neighbouring field)."""
    if not 0 <= comm_type <= 0x1F:
        raise ValueError(f"communication type {comm_type} does not fit 5 bits")
    if not 0 <= data2 <= 0xFFFF:
        raise ValueError(f"data area 2 value {data2} does not fit 16 bits")
    _check_id(target, "target id")
    return comm_type << 24 | data2 << 8 | target


def split_id(arbitration_id: int) -> tuple[int, int, int]:
    """(communication type, data area 2, target id) of an identifier."""
    return (arbitration_id >> 24) & 0x1F, (arbitration_id >> 8) & 0xFFFF, arbitration_id & 0xFF


def _check_id(value: int, what: str) -> None:
    if not 0 <= value <= MAX_ID:
        raise ValueError(f"{what} {value} does not fit the protocol's one byte (0-255)")


def _frame(comm_type: int, data2: int, target: int, data: bytes = bytes(8)) -> Frame:
    return Frame(make_id(comm_type, data2, target), bytes(data), extended=True)


# --------------------------------------------------------------- values


def float_to_uint(x: float, lo: float, hi: float, name: str = "value") -> int:
    """``int((x - lo) * 65535 / (hi - lo))``; raises outside ``[lo, hi]`` (also for nan)."""
    if not lo <= x <= hi:
        raise CodecRangeError(f"{name} {x!r} outside its encodable range [{lo:g}, {hi:g}]")
    return int((x - lo) * 0xFFFF / (hi - lo))


def uint_to_float(u: int, lo: float, hi: float) -> float:
    return u * (hi - lo) / 0xFFFF + lo


class CyberGearCodec:
    """Operation-control commands and feedback frames for one actuator model."""

    def __init__(self, ranges: ActuatorRanges) -> None:
        self.ranges = ranges
        self._names = ("position", "velocity", "kp", "kd", "torque")
        self._r = [getattr(ranges, n) for n in self._names]

    def _u(self, i: int, x: float) -> int:
        lo, hi = self._r[i]
        return float_to_uint(x, lo, hi, self._names[i])

    def _f(self, i: int, u: int) -> float:
        lo, hi = self._r[i]
        return uint_to_float(u, lo, hi)

    def encode_command(self, servo_id: int, p: float, v: float, kp: float, kd: float,
                       t: float) -> Frame:
        """Type 1 to ``servo_id``; :class:`CodecRangeError` names a value out of range."""
        pu, vu, kpu, kdu, tu = (self._u(i, x) for i, x in enumerate((p, v, kp, kd, t)))
        return _frame(CONTROL, tu, servo_id, struct.pack(">HHHH", pu, vu, kpu, kdu))

    def decode_command(self, arbitration_id: int, data: bytes) -> tuple[int, Command]:
        """(servo id, command) of a type 1 frame (the motor's side)."""
        kind, tu, target = split_id(arbitration_id)
        if kind != CONTROL:
            raise ValueError(f"communication type {kind} is not operation control (1)")
        if len(data) != FRAME_LENGTH:
            raise ValueError(f"command frame must be {FRAME_LENGTH} bytes, got {len(data)}")
        pu, vu, kpu, kdu = struct.unpack(">HHHH", data)
        return target, Command(self._f(0, pu), self._f(1, vu), self._f(2, kpu), self._f(3, kdu),
                               self._f(4, tu))

    def encode_feedback(self, servo_id: int, host_id: int, p: float, v: float, t: float,
                        temperature: float, faults: int = 0, mode: int = MODE_RUN) -> Frame:
        """Type 2 from ``servo_id`` to ``host_id`` (the motor's side); the state is saturated
        to the ranges, as a motor reporting it does."""
        _check_id(servo_id, "motor id")
        if not 0 <= faults <= 0x3F or mode not in MODES:
            raise ValueError(f"fault bits {faults:#x} / mode {mode} do not fit the identifier")
        us = []
        for i, x in ((0, p), (1, v), (4, t)):
            lo, hi = self._r[i]
            us.append(float_to_uint(min(max(x, lo), hi), lo, hi, self._names[i]))
        tc = min(max(round(temperature * 10), 0), 0xFFFF)
        data2 = mode << 14 | faults << 8 | servo_id
        return _frame(FEEDBACK, data2, host_id, struct.pack(">HHHH", *us, tc))

    def decode_feedback(self, arbitration_id: int, data: bytes) -> Feedback:
        """A type 2 frame as the host reads it."""
        kind, data2, host = split_id(arbitration_id)
        if kind != FEEDBACK:
            raise ValueError(f"communication type {kind} is not feedback (2)")
        if len(data) != FRAME_LENGTH:
            raise ValueError(f"feedback frame must be {FRAME_LENGTH} bytes, got {len(data)}")
        pu, vu, tu, tc = struct.unpack(">HHHH", data)
        return Feedback(data2 & 0xFF, host, self._f(0, pu), self._f(1, vu), self._f(4, tu),
                        tc / 10.0, (data2 >> 8) & 0x3F, (data2 >> 14) & 0x3)


# --------------------------------------------------------------- other frames


def enable(servo_id: int, host_id: int) -> Frame:
    """Type 3: run (motor mode on); answered by feedback."""
    _check_id(host_id, "host id")
    return _frame(ENABLE, host_id, servo_id)


def stop(servo_id: int, host_id: int, clear_faults: bool = False) -> Frame:
    """Type 4: stop (torque off, reset mode); ``clear_faults`` sets ``data[0] = 1``."""
    _check_id(host_id, "host id")
    return _frame(STOP, host_id, servo_id, bytes([1 if clear_faults else 0]) + bytes(7))


def set_zero(servo_id: int, host_id: int) -> Frame:
    """Type 6: the present position becomes the mechanical zero (lost at power off)."""
    _check_id(host_id, "host id")
    return _frame(SET_ZERO, host_id, servo_id, bytes([1]) + bytes(7))


def set_can_id(servo_id: int, host_id: int, new_id: int) -> Frame:
    """Type 7: the motor takes ``new_id`` at once; it answers with a type 0 frame (from its
    new id). Data area 2 is ``new_id << 8 | host_id`` (identifier bits 23-16: the new id,
    15-8: the host id), ``data[0] = 1`` (manual §4.1.7)."""
    _check_id(servo_id, "motor id")
    _check_id(host_id, "host id")
    if new_id not in SETTABLE_IDS:
        raise ValueError(f"new motor id {new_id} is outside the motor's CAN_ID range "
                         f"({SETTABLE_IDS.start}-{SETTABLE_IDS.stop - 1})")
    return _frame(SET_CAN_ID, new_id << 8 | host_id, servo_id, bytes([1]) + bytes(7))


def device_id_reply(servo_id: int, unique_id: bytes) -> Frame:
    """Type 0 from the motor: its id in data area 2, target 0xFE, its 64-bit MCU id."""
    _check_id(servo_id, "motor id")
    if len(unique_id) != 8:
        raise ValueError("the MCU unique id is 8 bytes")
    return _frame(DEVICE_ID, servo_id, DEVICE_ID_TARGET, unique_id)


def _param(name_or_index: str | int) -> Param:
    p = (PARAMS.get(name_or_index) if isinstance(name_or_index, str)
         else PARAMS_BY_INDEX.get(name_or_index))
    if p is None:
        raise ValueError(f"unknown parameter {name_or_index!r} (known: {', '.join(PARAMS)})")
    return p


def _param_data(p: Param, value: float | None) -> bytes:
    raw = b"" if value is None else struct.pack(p.fmt, int(value) if p.fmt != "<f" else value)
    return struct.pack("<H", p.index) + bytes(2) + raw + bytes(4 - len(raw))


def param_read(servo_id: int, host_id: int, param: str | int) -> Frame:
    """Type 17: ask for one parameter; answered by :func:`param_reply`."""
    _check_id(host_id, "host id")
    return _frame(PARAM_READ, host_id, servo_id, _param_data(_param(param), None))


def param_write(servo_id: int, host_id: int, param: str | int, value: float) -> Frame:
    """Type 18: set one parameter (lost at power off); answered by feedback."""
    _check_id(host_id, "host id")
    p = _param(param)
    if p.fmt == "<f" and not math.isfinite(value):
        raise ValueError(f"parameter {p.name} must be a finite number, got {value!r}")
    if p.fmt != "<f" and value != int(value):
        raise ValueError(f"parameter {p.name} takes an integer, got {value!r}")
    return _frame(PARAM_WRITE, host_id, servo_id, _param_data(p, value))


def param_reply(servo_id: int, host_id: int, param: str | int, value: float) -> Frame:
    """Type 17 from the motor (the motor's side): motor id in bits 15-8, host as target."""
    _check_id(servo_id, "motor id")
    return _frame(PARAM_READ, servo_id, host_id, _param_data(_param(param), value))


def decode_param(data: bytes) -> tuple[Param, float]:
    """(parameter, value) of a type 17 reply or a type 18 request."""
    if len(data) != FRAME_LENGTH:
        raise ValueError(f"parameter frame must be {FRAME_LENGTH} bytes, got {len(data)}")
    p = _param(struct.unpack_from("<H", data)[0])
    (value,) = struct.unpack_from(p.fmt, data, 4)
    return p, float(value)


def fault_report(servo_id: int, host_id: int, faults: int, warnings: int = 0) -> Frame:
    """Type 21 from the motor (the motor's side)."""
    _check_id(servo_id, "motor id")
    return _frame(FAULT_REPORT, servo_id, host_id, struct.pack("<II", faults, warnings))


def decode_fault_report(data: bytes) -> tuple[int, int]:
    """(fault word, warning word) of a type 21 frame."""
    if len(data) != FRAME_LENGTH:
        raise ValueError(f"fault frame must be {FRAME_LENGTH} bytes, got {len(data)}")
    faults, warnings = struct.unpack("<II", data)
    return faults, warnings


def describe_feedback_faults(bits: int) -> list[str]:
    """Names of the fault bits of a feedback frame."""
    return [name for bit, name in FEEDBACK_FAULTS.items() if bits & bit]


def describe_fault_report(faults: int, warnings: int = 0) -> list[str]:
    """Names of the bits of a type 21 frame's fault and warning words."""
    out = [name for bit, name in FAULT_WORD_BITS.items() if faults >> bit & 1]
    if faults & OVERLOAD_BITS:
        out.append(f"overload ({(faults & OVERLOAD_BITS) >> 8:#04x})")
    known = sum(1 << b for b in FAULT_WORD_BITS) | OVERLOAD_BITS
    if faults & ~known:
        out.append(f"unknown fault bits {faults & ~known:#x}")
    out += [name for bit, name in WARNING_WORD_BITS.items() if warnings >> bit & 1]
    return out


# --------------------------------------------------------------- transport's view


class CyberGearProtocol(ServoProtocol):
    """The protocol as the CAN transport speaks it: operation control to each motor's id,
    feedback on the host (master) id with the motor's id in the identifier."""

    name = "cybergear"
    extended_ids = True

    def __init__(self, ranges: ActuatorRanges, master_id: int) -> None:
        if not 0 <= master_id <= MAX_ID:
            raise UserError(f"servos.master_id {master_id} does not fit the CyberGear "
                            f"protocol's one-byte host id: use 0-255")
        super().__init__(ranges, master_id)
        self.codec = CyberGearCodec(ranges)

    @staticmethod
    def id_problem(servo_map: ServoMap) -> str | None:
        """Why the map's ids cannot be spoken (one byte each), or None."""
        if servo_map.master_id > MAX_ID:
            return (f"master_id {servo_map.master_id}: the CyberGear host id is one byte "
                    f"(0-255)")
        for i, (_, sid) in enumerate(servo_map.joints):
            if sid > MAX_ID and servo_map.protocol_of(i) == CyberGearProtocol.name:
                return (f"{servo_map.describe(i)}: CyberGear motor ids are one byte (1-255), "
                        f"got {sid}")
        return None

    def command(self, servo_id: int, position: float, velocity: float, kp: float, kd: float,
                torque: float) -> Frame:
        return self.codec.encode_command(servo_id, position, velocity, kp, kd, torque)

    def enter(self, servo_id: int) -> Frame:
        return enable(servo_id, self.master_id)

    def exit(self, servo_id: int) -> Frame:
        return stop(servo_id, self.master_id)

    def zero(self, servo_id: int) -> Frame:
        return set_zero(servo_id, self.master_id)

    def clear_faults(self, servo_id: int) -> Frame:
        """Stop and clear the motor's latched faults."""
        return stop(servo_id, self.master_id, clear_faults=True)

    def parse(self, arbitration_id: int, data: bytes, extended: bool
              ) -> tuple[str, ServoReply | None]:
        if not extended:
            return UNKNOWN, None
        kind, _, target = split_id(arbitration_id)
        if kind != FEEDBACK or target != self.master_id:
            return UNKNOWN, None  # fault reports, parameter answers, other hosts' traffic
        if len(data) != FRAME_LENGTH:
            return MALFORMED, None
        fb = self.codec.decode_feedback(arbitration_id, data)
        return REPLY, ServoReply(fb.servo_id, fb.position, fb.velocity, fb.torque,
                                 fb.temperature, fb.faults)

    def bits_per_servo(self) -> int:
        return 2 * frame_bits(FRAME_LENGTH, extended=True)

    def describe_faults(self, faults: int) -> list[str]:
        return describe_feedback_faults(faults)

    settable_ids = SETTABLE_IDS

    def set_id_refusal(self) -> None:
        return None

    def set_id(self, servo_id: int, new_id: int) -> Frame:
        return set_can_id(servo_id, self.master_id, new_id)

    def id_answer(self, arbitration_id: int, data: bytes, extended: bool) -> int | None:
        if not extended or len(data) != FRAME_LENGTH:
            return None
        kind, data2, target = split_id(arbitration_id)
        if kind != DEVICE_ID or target != DEVICE_ID_TARGET:
            return None
        return data2 & 0xFF


# --------------------------------------------------------------- DBC


def dbc_key(arbitration_id: int) -> int:
    """The identifier under which the DBC describes a frame: the identifier with the values
    it carries cleared (torque of type 1; mode and fault bits of type 2; the new id of
    type 7), since a DBC
    matches identifiers exactly and describes signals of the data bytes only."""
    kind, data2, target = split_id(arbitration_id)
    if kind == CONTROL:
        data2 = 0
    elif kind == FEEDBACK:
        data2 &= 0xFF
    elif kind == SET_CAN_ID:
        data2 &= 0xFF  # the new id (bits 23-16) is a value
    return kind << 24 | data2 << 8 | target


def dbc_text(servo_ids: list[int], host_id: int, r: ActuatorRanges) -> str:
    """A DBC describing every frame to and from ``servo_ids`` (identifiers as
    :func:`dbc_key` gives them; the type 1 torque and the type 2 mode / fault bits are in the
    identifier, decoded by :func:`split_id`)."""

    def be(name: str, byte: int, rng: tuple[float, float], unit: str) -> str:
        lo, hi = rng
        return (f' SG_ {name} : {byte * 8 + 7}|16@0+ ({(hi - lo) / 0xFFFF!r},{lo!r}) '
                f'[{lo!r}|{hi!r}] "{unit}" Vector__XXX')

    def msg(frame_id: int, name: str, sender: str) -> str:
        return f"BO_ {frame_id | 0x80000000} {name}: 8 {sender}"

    lines = ['VERSION ""', "", "NS_ :", "", "BS_:", "", "BU_: Host Motor", ""]
    floats = []
    for sid in servo_ids:
        lines.append(msg(make_id(CONTROL, 0, sid), f"Control_{sid}", "Host"))
        lines.append(be("Position", 0, r.position, "rad"))
        lines.append(be("Velocity", 2, r.velocity, "rad/s"))
        lines.append(be("Kp", 4, r.kp, "N.m/rad"))
        lines.append(be("Kd", 6, r.kd, "N.m.s/rad"))
        lines.append("")
        lines.append(msg(make_id(FEEDBACK, sid, host_id), f"Feedback_{sid}", "Motor"))
        lines.append(be("Position", 0, r.position, "rad"))
        lines.append(be("Velocity", 2, r.velocity, "rad/s"))
        lines.append(be("Torque", 4, r.torque, "N.m"))
        lines.append(' SG_ Temperature : 55|16@0+ (0.1,0) [0|6553.5] "degC" Vector__XXX')
        lines.append("")
        for kind, name, sig in ((ENABLE, "Enable", None), (STOP, "Stop", "ClearFaults"),
                                (SET_ZERO, "SetZero", "Set")):
            lines.append(msg(make_id(kind, host_id, sid), f"{name}_{sid}", "Host"))
            if sig:
                lines.append(f' SG_ {sig} : 0|8@1+ (1,0) [0|1] "" Vector__XXX')
            lines.append("")
        for kind, name, sender, data2, target in (
                (PARAM_READ, "ParamRead", "Host", host_id, sid),
                (PARAM_WRITE, "ParamWrite", "Host", host_id, sid),
                (PARAM_READ, "ParamReply", "Motor", sid, host_id)):
            lines.append(msg(make_id(kind, data2, target), f"{name}_{sid}", sender))
            lines.append(' SG_ Index : 0|16@1+ (1,0) [0|65535] "" Vector__XXX')
            if kind == PARAM_WRITE or sender == "Motor":
                lines.append(' SG_ Value : 32|32@1- (1,0) [0|0] "" Vector__XXX')
                floats.append(make_id(kind, data2, target))
            lines.append("")
        lines.append(msg(make_id(SET_CAN_ID, host_id, sid), f"SetCanId_{sid}", "Host"))
        lines.append(' SG_ Set : 0|8@1+ (1,0) [0|1] "" Vector__XXX')
        lines.append("")
        lines.append(msg(make_id(DEVICE_ID, sid, DEVICE_ID_TARGET), f"DeviceId_{sid}",
                         "Motor"))
        lines.append(' SG_ McuId : 0|64@1+ (1,0) [0|18446744073709551615] "" Vector__XXX')
        lines.append("")
        lines.append(msg(make_id(FAULT_REPORT, sid, host_id), f"FaultReport_{sid}",
                         "Motor"))
        lines.append(' SG_ Faults : 0|32@1+ (1,0) [0|4294967295] "" Vector__XXX')
        lines.append(' SG_ Warnings : 32|32@1+ (1,0) [0|4294967295] "" Vector__XXX')
        lines.append("")
    lines.append('CM_ "CyberGear / RobStride private protocol (29-bit identifiers), generated '
                 'by firmware-tools; look frames up by firmware_tools.servos.cybergear.dbc_key'
                 '(identifier); SetCanId: the new id is identifier bits 23-16. ParamWrite / '
                 'ParamReply Value is the float32 form (uint8 and '
                 'int16 parameters sit in its low bytes).";')
    for fid in floats:
        lines.append(f"SIG_VALTYPE_ {fid | 0x80000000} Value : 1;")
    return "\n".join(lines) + "\n"
