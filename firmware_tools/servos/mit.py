"""The MIT mini-cheetah CAN protocol: commands, replies and special frames (pure functions).

Commands (8 bytes, to the servo's id), big-endian bit packing:
position 16 bits, velocity 12, kp 12, kd 12, feed-forward torque 12.
Replies (6 bytes, on the master id): servo id, position 16, velocity 12,
torque 12. A value x in [lo, hi] is sent as ``int((x - lo) * (2^bits - 1) / (hi - lo))``
(truncation, as the firmware does); a value outside its range is the caller's
error, never wrapped.
"""

from __future__ import annotations

from typing import NamedTuple

from firmware_tools.model.hardware import ActuatorRanges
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

ENTER_MOTOR_MODE = bytes([0xFF] * 7 + [0xFC])
EXIT_MOTOR_MODE = bytes([0xFF] * 7 + [0xFD])
SET_ZERO = bytes([0xFF] * 7 + [0xFE])
SPECIAL_FRAMES = {ENTER_MOTOR_MODE: "enter", EXIT_MOTOR_MODE: "exit", SET_ZERO: "zero"}
COMMAND_LENGTH, REPLY_LENGTH = 8, 6


class Reply(NamedTuple):
    servo_id: int
    position: float
    velocity: float
    torque: float


def float_to_uint(x: float, lo: float, hi: float, bits: int, name: str = "value") -> int:
    """``int((x - lo) * (2^bits - 1) / (hi - lo))``; raises outside ``[lo, hi]``."""
    if not lo <= x <= hi:  # also catches nan
        raise CodecRangeError(f"{name} {x!r} outside its encodable range [{lo}, {hi}]")
    return int((x - lo) * ((1 << bits) - 1) / (hi - lo))


class MitCodec:
    """Encoder / decoder for one actuator model, with its scale factors worked out once
    (12 commands and 12 replies take some 30 µs in CPython)."""

    def __init__(self, ranges: ActuatorRanges) -> None:
        self.ranges = ranges
        (self._plo, self._phi), (self._vlo, self._vhi) = ranges.position, ranges.velocity
        (self._kplo, self._kphi), (self._kdlo, self._kdhi) = ranges.kp, ranges.kd
        self._tlo, self._thi = ranges.torque
        # spans; the arithmetic below is the firmware's, operation for operation, so the
        # truncation lands on the same integer: int((x - lo) * (2^bits - 1) / span)
        self._ps = self._phi - self._plo
        self._vs = self._vhi - self._vlo
        self._kps = self._kphi - self._kplo
        self._kds = self._kdhi - self._kdlo
        self._ts = self._thi - self._tlo

    def encode_command(self, p: float, v: float, kp: float, kd: float, t: float) -> bytes:
        """The 8-byte command frame; :class:`CodecRangeError` names a value out of range."""
        if not (self._plo <= p <= self._phi and self._vlo <= v <= self._vhi
                and self._kplo <= kp <= self._kphi and self._kdlo <= kd <= self._kdhi
                and self._tlo <= t <= self._thi):
            self._range_error(p, v, kp, kd, t)
        pu = int((p - self._plo) * 0xFFFF / self._ps)
        vu = int((v - self._vlo) * 0xFFF / self._vs)
        kpu = int((kp - self._kplo) * 0xFFF / self._kps)
        kdu = int((kd - self._kdlo) * 0xFFF / self._kds)
        tu = int((t - self._tlo) * 0xFFF / self._ts)
        return bytes((pu >> 8, pu & 0xFF, vu >> 4, ((vu & 0xF) << 4) | (kpu >> 8), kpu & 0xFF,
                      kdu >> 4, ((kdu & 0xF) << 4) | (tu >> 8), tu & 0xFF))

    def _range_error(self, *values: float) -> None:
        r = self.ranges
        for name, v, bits in zip(("position", "velocity", "kp", "kd", "torque"), values,
                                 (16, 12, 12, 12, 12), strict=True):
            float_to_uint(v, *getattr(r, name), bits, name)

    def decode_command(self, data: bytes) -> Command:
        """What a servo reads from a command frame (the emulator's side)."""
        if len(data) != COMMAND_LENGTH:
            raise ValueError(f"command frame must be {COMMAND_LENGTH} bytes, got {len(data)}")
        p = (data[0] << 8) | data[1]
        v = (data[2] << 4) | (data[3] >> 4)
        kp = ((data[3] & 0xF) << 8) | data[4]
        kd = (data[5] << 4) | (data[6] >> 4)
        t = ((data[6] & 0xF) << 8) | data[7]
        return Command(p * self._ps / 0xFFFF + self._plo, v * self._vs / 0xFFF + self._vlo,
                       kp * self._kps / 0xFFF + self._kplo, kd * self._kds / 0xFFF + self._kdlo,
                       t * self._ts / 0xFFF + self._tlo)

    def encode_reply(self, servo_id: int, p: float, v: float, t: float) -> bytes:
        """The 6-byte reply frame (the emulator's side); the state is saturated to the
        ranges, as a servo reporting it does."""
        p = min(max(p, self._plo), self._phi)
        v = min(max(v, self._vlo), self._vhi)
        t = min(max(t, self._tlo), self._thi)
        pu = int((p - self._plo) * 0xFFFF / self._ps)
        vu = int((v - self._vlo) * 0xFFF / self._vs)
        tu = int((t - self._tlo) * 0xFFF / self._ts)
        return bytes((servo_id & 0xFF, pu >> 8, pu & 0xFF, vu >> 4,
                      ((vu & 0xF) << 4) | (tu >> 8), tu & 0xFF))

    def decode_reply(self, data: bytes) -> Reply:
        """A reply frame as the master reads it."""
        if len(data) != REPLY_LENGTH:
            raise ValueError(f"reply frame must be {REPLY_LENGTH} bytes, got {len(data)}")
        p = (data[1] << 8) | data[2]
        v = (data[3] << 4) | (data[4] >> 4)
        t = ((data[4] & 0xF) << 8) | data[5]
        return Reply(data[0], p * self._ps / 0xFFFF + self._plo, v * self._vs / 0xFFF + self._vlo,
                     t * self._ts / 0xFFF + self._tlo)


def encode_command(cmd: Command | tuple[float, float, float, float, float],
                   r: ActuatorRanges) -> bytes:
    """The 8-byte command frame for ``cmd`` = (position, velocity, kp, kd, torque)."""
    return MitCodec(r).encode_command(*cmd)


def decode_command(data: bytes, r: ActuatorRanges) -> Command:
    return MitCodec(r).decode_command(data)


def encode_reply(servo_id: int, position: float, velocity: float, torque: float,
                 r: ActuatorRanges) -> bytes:
    return MitCodec(r).encode_reply(servo_id, position, velocity, torque)


def decode_reply(data: bytes, r: ActuatorRanges) -> Reply:
    return MitCodec(r).decode_reply(data)


def special_kind(data: bytes) -> str | None:
    """``"enter"``, ``"exit"``, ``"zero"`` for a special frame, else None."""
    return SPECIAL_FRAMES.get(bytes(data))


class MitProtocol(ServoProtocol):
    """The MIT protocol as the CAN transport speaks it: commands to each servo's id, replies
    on the master id with the servo id in the first byte."""

    name = "mit"
    extended_ids = False

    def __init__(self, ranges: ActuatorRanges, master_id: int) -> None:
        super().__init__(ranges, master_id)
        self.codec = MitCodec(ranges)

    def command(self, servo_id: int, position: float, velocity: float, kp: float, kd: float,
                torque: float) -> Frame:
        return Frame(servo_id, self.codec.encode_command(position, velocity, kp, kd, torque))

    def enter(self, servo_id: int) -> Frame:
        return Frame(servo_id, ENTER_MOTOR_MODE)

    def exit(self, servo_id: int) -> Frame:
        return Frame(servo_id, EXIT_MOTOR_MODE)

    def zero(self, servo_id: int) -> Frame:
        return Frame(servo_id, SET_ZERO)

    def parse(self, arbitration_id: int, data: bytes, extended: bool
              ) -> tuple[str, ServoReply | None]:
        if arbitration_id != self.master_id or extended:
            return UNKNOWN, None
        if len(data) != REPLY_LENGTH:
            return MALFORMED, None
        rep = self.codec.decode_reply(data)
        return REPLY, ServoReply(rep.servo_id, rep.position, rep.velocity, rep.torque)

    def bits_per_servo(self) -> int:
        return frame_bits(COMMAND_LENGTH) + frame_bits(REPLY_LENGTH)

    def set_id_refusal(self) -> str:
        return ("the MIT mini-cheetah protocol has no frame that sets a servo's CAN id: set "
                "it with the vendor's tool (the driver's serial setup menu, or e.g. CubeMars' "
                "R-Link configuration software), then change servos.joints in robot.yaml")


# --------------------------------------------------------------------- DBC


def _motorola_start(byte: int, bit: int) -> int:
    """DBC start bit of a big-endian signal whose MSB is ``bit`` (7..0) of ``byte``."""
    return byte * 8 + bit


def dbc_text(servo_ids: list[int], master_id: int, r: ActuatorRanges) -> str:
    """A DBC file describing the command frames of ``servo_ids`` and the reply frame."""

    def sig(name: str, start: int, bits: int, rng: tuple[float, float], unit: str) -> str:
        lo, hi = rng
        factor = (hi - lo) / ((1 << bits) - 1)
        return (f' SG_ {name} : {start}|{bits}@0+ ({factor!r},{lo!r}) [{lo!r}|{hi!r}] '
                f'"{unit}" Vector__XXX')

    lines = ['VERSION ""', "", "NS_ :", "", "BS_:", "", "BU_: Master Servo", ""]
    for sid in servo_ids:
        lines.append(f"BO_ {sid} Command_{sid}: 8 Master")
        lines.append(sig("Position", _motorola_start(0, 7), 16, r.position, "rad"))
        lines.append(sig("Velocity", _motorola_start(2, 7), 12, r.velocity, "rad/s"))
        lines.append(sig("Kp", _motorola_start(3, 3), 12, r.kp, "N.m/rad"))
        lines.append(sig("Kd", _motorola_start(5, 7), 12, r.kd, "N.m.s/rad"))
        lines.append(sig("Torque", _motorola_start(6, 3), 12, r.torque, "N.m"))
        lines.append("")
    lines.append(f"BO_ {master_id} Reply: 6 Servo")
    lines.append(' SG_ ServoId : 7|8@0+ (1,0) [0|255] "" Vector__XXX')
    lines.append(sig("Position", _motorola_start(1, 7), 16, r.position, "rad"))
    lines.append(sig("Velocity", _motorola_start(3, 7), 12, r.velocity, "rad/s"))
    lines.append(sig("Torque", _motorola_start(4, 3), 12, r.torque, "N.m"))
    lines.append("")
    lines.append('CM_ "MIT mini-cheetah servo protocol, generated by firmware-tools";')
    return "\n".join(lines) + "\n"
