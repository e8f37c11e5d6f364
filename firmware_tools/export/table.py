"""A gait table as fixed-point data a microcontroller can play: a C header or a binary.

Robots whose gait player runs on a microcontroller (as OpenCat's skills are compiled in
as ``const int8_t`` tables) cannot read YAML. This module turns a gait into integers and
writes them as a C header or as a versioned little-endian binary; the byte layout is
documented in ``docs/HARDWARE.md`` ("Gaits for firmware").

Encoding (both formats):

- every angle is an ``int16`` count of :data:`STEP_RAD` = 1e-4 rad (0.1 mrad), rounded to
  the nearest count, so the range is ±3.2767 rad and the rounding error at most 0.5e-4 rad;
  a value outside the range is a one-line error naming the leg, waypoint and joint;
- without a calibration the table holds model angles ``q``; with one it holds servo angles
  ``raw = sign·q + offset`` (the calibration's offsets, in the same counts, and signs are
  included too, so the firmware can go back to model angles);
- ``rp`` as K bytes 0/1 and as a mask: bit k set = waypoint k is in support;
- the phase structure (model/phases.py), the lift-off rule and the motion as the 12-byte
  phase block: groups G, sync code, motion code, first group on turn, each leg's group
  (FL, FR, RL, RR), each leg's start waypoint (every export carries it, two-group gaits
  their default phases);
- the table CRC is ``zlib.crc32`` over the waypoints as int16 little-endian in the order
  (leg FL, FR, RL, RR; waypoint 0..K-1; joint q1, q2, q3), then the K rp bytes, then the
  12 phase-block bytes: what the player plays, not only the angles.
"""

from __future__ import annotations

import re
import struct
import zlib
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from firmware_tools import JOINTS, LEGS, __version__
from firmware_tools.calibration.file import Calibration
from firmware_tools.io.errors import UserError
from firmware_tools.model.gait import GaitTable
from firmware_tools.model.motor import MOTIONS
from firmware_tools.model.phases import SYNC_CODES
from firmware_tools.model.robot import RobotDescription

#: One count of the fixed-point angles, radians.
STEP_RAD = 1e-4
STEP_NRAD = 100_000  # the same, in nano-radians (exact, as the binary records it)
INT16_MIN, INT16_MAX = -32768, 32767
#: The rp mask is a uint64: one bit per waypoint.
MAX_K = 64

MAGIC = b"FTGT"
#: Version 2 appends the phase block (version 1 had none); the header is version 1's.
BIN_VERSION = 2
FLAG_SERVO_ANGLES = 1  # bit 0: the table holds servo angles (calibration applied)
FLAG_CALIBRATION = 2  # bit 1: the calibration block (offsets, signs) is present
# (no flag for the phase block: from version 2 on every file has it)
#: The binary's fixed header (see docs/HARDWARE.md): little-endian, no padding.
HEADER = struct.Struct("<4sHHIBBHIIQI32s32s")
NAME_BYTES = 32
#: The phase block (see docs/HARDWARE.md): groups, sync, motion, first turn, group[4],
#: start[4], all uint8.
PHASES = struct.Struct("<BBBB4B4B")


@dataclass(frozen=True)
class FixedGait:
    """A gait as the firmware gets it: integers only, shaped (leg, waypoint, joint)."""

    name: str
    event: str
    waypoints: np.ndarray  # int16 (4, K, 3), counts of STEP_RAD
    rp: tuple[bool, ...]
    robot_name: str
    robot_sha256: str  # 64 hex
    channels: tuple[str, ...]  # CAN channel names, in the robot description's order
    servo_channel: np.ndarray  # uint8 (4, 3): index into channels
    servo_id: np.ndarray  # uint16 (4, 3)
    offsets: np.ndarray | None  # int16 (4, 3) counts, with a calibration
    signs: np.ndarray | None  # int8 (4, 3), with a calibration
    n_groups: int  # G, 2..4: the phase structure's leg groups, numbered in lift-off order
    sync: int  # the lift-off rule's code (SYNC_CODES: report 0, pair 1, sequence 2)
    motion: int  # the motion's code (MOTIONS: joints 0, beat 1)
    first_turn: int  # the group that lifts off first (the sequence rule's turn at start)
    group: np.ndarray  # uint8 (4,): each leg's group (legs FL, FR, RL, RR)
    start: np.ndarray  # uint8 (4,): each leg's start waypoint

    @property
    def K(self) -> int:  # noqa: N802 - the SPEC's name
        return len(self.rp)

    @property
    def servo_angles(self) -> bool:
        """True when the table holds servo angles (a calibration was applied)."""
        return self.offsets is not None

    @property
    def rp_mask(self) -> int:
        return sum(1 << k for k, v in enumerate(self.rp) if v)

    def phase_bytes(self) -> bytes:
        """The phase block: G, sync, motion, first turn, group of each leg, start of each."""
        return PHASES.pack(self.n_groups, self.sync, self.motion, self.first_turn,
                           *(int(g) for g in self.group), *(int(k) for k in self.start))

    def table_bytes(self) -> bytes:
        """The bytes the table CRC covers: waypoints int16 LE (leg, waypoint, joint), rp
        bytes, the phase block."""
        return (self.waypoints.astype("<i2").tobytes(order="C")
                + bytes(1 if v else 0 for v in self.rp) + self.phase_bytes())

    @property
    def crc32(self) -> int:
        return zlib.crc32(self.table_bytes()) & 0xFFFFFFFF


def _counts(values: np.ndarray, where: Callable[[tuple[int, ...]], str], hint: str) -> np.ndarray:
    """Radians -> int16 counts of :data:`STEP_RAD`; the first entry that does not fit is a
    one-line error naming it (``where(index)``) and what to do (``hint``)."""
    values = np.asarray(values, dtype=float)
    with np.errstate(invalid="ignore"):
        counts = np.rint(values / STEP_RAD)
        bad = ~np.isfinite(counts) | (counts < INT16_MIN) | (counts > INT16_MAX)
    if np.any(bad):
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise UserError(
            f"{where(idx)} = {float(values[idx]):.6f} rad does not fit the int16 fixed point "
            f"(counts of {STEP_RAD:g} rad, range ±{INT16_MAX * STEP_RAD:.4f} rad): {hint}")
    return counts.astype(np.int16)


def fixed_gait(gait: GaitTable, robot: RobotDescription,
               calibration: Calibration | None = None) -> FixedGait:
    """Encode ``gait`` for ``robot`` (servo ids from its servo map), through ``calibration``
    when given (then the table holds servo angles ``sign·q + offset``)."""
    if gait.K > MAX_K:
        raise UserError(f"gait {gait.name!r} has K = {gait.K} waypoints; the export's rp mask "
                        f"carries at most {MAX_K}")
    src = gait.source or gait.name

    def waypoint(idx: tuple[int, ...]) -> str:
        leg, k, j = idx
        return f"{src}: leg {LEGS[leg]}, waypoint {k}, joint {JOINTS[j]}: {kind}"

    if calibration is None:
        kind, hint = "model angle", "the gait's joint angles must lie within that range"
        angles = gait.waypoints
        offsets = signs = None
    else:
        kind = "servo angle sign*q + offset"
        hint = ("re-zero that servo so its calibration offset is small, then recalibrate; or "
                "export model angles (without --calibration)")
        # (4, K, 3): the calibration's (4, 3) broadcast over the waypoints
        angles = calibration.sign[:, None, :] * gait.waypoints + calibration.offset[:, None, :]
        csrc = calibration.source or "calibration"
        offsets = _counts(calibration.offset,
                          lambda i: f"{csrc}: legs.{LEGS[i[0]]}.offset[{i[1]}] "
                                    f"({JOINTS[i[1]]})", hint)
        signs = calibration.sign.astype(np.int8)
    wp = _counts(angles, waypoint, hint)
    smap = robot.servo_map
    channels = tuple(smap.channels)
    chan = np.array([channels.index(ch) for ch, _ in smap.joints], dtype=np.uint8).reshape(4, 3)
    ids = np.array([sid for _, sid in smap.joints], dtype=np.uint16).reshape(4, 3)
    ph = gait.phases
    return FixedGait(gait.name, gait.event, wp, tuple(bool(v) for v in gait.rp), robot.name,
                     robot.sha256, channels, chan, ids, offsets, signs,
                     n_groups=ph.n_groups, sync=SYNC_CODES[gait.sync],
                     motion=MOTIONS[gait.motion], first_turn=ph.first_turn(gait.rp),
                     group=ph.group_of.astype(np.uint8), start=ph.start_k.astype(np.uint8))


# ----------------------------------------------------------------------------- binary


def to_binary(fg: FixedGait) -> bytes:
    """The versioned little-endian binary (layout in docs/HARDWARE.md, "Gaits for firmware"):
    header, waypoints, rp, servo channels and ids, [offsets, signs], the phase block, then a
    CRC-32 of all the bytes before it."""
    name = fg.name.encode("utf-8")
    if len(name) >= NAME_BYTES:
        raise UserError(f"gait name {fg.name!r} is {len(name)} bytes of UTF-8; the binary "
                        f"holds at most {NAME_BYTES - 1}: rename the gait")
    flags = (FLAG_SERVO_ANGLES | FLAG_CALIBRATION) if fg.servo_angles else 0
    body = [fg.waypoints.astype("<i2").tobytes(), bytes(1 if v else 0 for v in fg.rp),
            fg.servo_channel.astype("u1").tobytes(), fg.servo_id.astype("<u2").tobytes()]
    if fg.servo_angles:
        assert fg.offsets is not None and fg.signs is not None
        body += [fg.offsets.astype("<i2").tobytes(), fg.signs.astype("i1").tobytes()]
    body.append(fg.phase_bytes())
    payload = b"".join(body)
    total = HEADER.size + len(payload) + 4
    header = HEADER.pack(MAGIC, BIN_VERSION, HEADER.size, total, 4, 3, fg.K, flags, STEP_NRAD,
                         fg.rp_mask, fg.crc32, bytes.fromhex(fg.robot_sha256), name)
    data = header + payload
    return data + struct.pack("<I", zlib.crc32(data) & 0xFFFFFFFF)


# ---------------------------------------------------------------------------- C header


def c_identifier(name: str) -> str:
    """A C identifier from a gait name: ``trot-sprint`` -> ``trot_sprint``."""
    ident = re.sub(r"[^0-9A-Za-z_]", "_", name).strip("_") or "gait"
    return f"gait_{ident}" if ident[0].isdigit() else ident


def _rows(a: np.ndarray, indent: str) -> str:
    """A nested C initialiser of an integer array, one innermost row per line."""
    if a.ndim == 1:
        return "{" + ", ".join(str(int(v)) for v in a) + "}"
    inner = f",\n{indent}  ".join(_rows(x, indent + "  ") for x in a)
    return "{\n" + indent + "  " + inner + "\n" + indent + "}"


def to_c_header(fg: FixedGait, ident: str | None = None) -> str:
    """The C header: ``static const`` tables and ``#define`` sizes, prefixed ``ident``."""
    p = c_identifier(ident or fg.name)
    P = p.upper()  # noqa: N806 - the macro prefix
    kind = ("servo angles: raw = sign*q + offset (calibration applied)" if fg.servo_angles
            else "model angles q (no calibration applied)")
    lines = [
        f"/* Gait {fg.name!r} (event {fg.event}) for robot {fg.robot_name!r}.",
        f" * Written by firmware-tools {__version__} export; do not edit, export again.",
        f" * Angles: int16 counts of {STEP_RAD:g} rad (angle = count * {P}_STEP_RAD),",
        f" * {kind}.",
        " * Arrays are [leg][waypoint][joint]: legs FL, FR, RL, RR; joints q1, q2, q3.",
        f" * {P}_CRC32 = CRC-32 (zlib/IEEE 802.3) over the waypoints as int16 little-endian in",
        f" * array order, then the {fg.K} rp bytes (0/1), then the 12 phase bytes {P}_GROUPS,",
        f" * {P}_SYNC, {P}_MOTION, {P}_FIRST_TURN, {p}_group[4], {p}_start[4]. */",
        f"#ifndef FIRMWARE_TOOLS_GAIT_{P}_H",
        f"#define FIRMWARE_TOOLS_GAIT_{P}_H",
        "",
        "#include <stdint.h>",
        "",
        f"#define {P}_FORMAT_VERSION {BIN_VERSION}",
        f"#define {P}_LEGS 4",
        f"#define {P}_JOINTS 3",
        f"#define {P}_K {fg.K}",
        f"#define {P}_STEP_RAD {STEP_RAD:g}",
        f"#define {P}_SERVO_ANGLES {1 if fg.servo_angles else 0}"
        "  /* 1: table in servo angles, 0: model angles */",
        f"#define {P}_RP_MASK 0x{fg.rp_mask:X}ull  /* bit k set: waypoint k in support */",
        f"#define {P}_CRC32 0x{fg.crc32:08X}ul",
        f'#define {P}_ROBOT_NAME "{_c_string(fg.robot_name)}"',
        f'#define {P}_ROBOT_SHA256 "{fg.robot_sha256}"',
        f'#define {P}_ROBOT_SHA256_16 "{fg.robot_sha256[:16]}"',
        f"#define {P}_CHANNELS {len(fg.channels)}",
        "",
        f"static const char *const {p}_channel_names[{P}_CHANNELS] = {{"
        + ", ".join(f'"{_c_string(c)}"' for c in fg.channels) + "};",
        "",
        f"static const int16_t {p}_waypoints[{P}_LEGS][{P}_K][{P}_JOINTS] = "
        + _rows(fg.waypoints, "") + ";",
        "",
        f"static const uint8_t {p}_rp[{P}_K] = " + _rows(np.array(fg.rp, dtype=int), "") + ";",
        "",
        "/* CAN channel (index into the channel names) and id of each joint's servo. */",
        f"static const uint8_t {p}_servo_channel[{P}_LEGS][{P}_JOINTS] = "
        + _rows(fg.servo_channel, "") + ";",
        f"static const uint16_t {p}_servo_id[{P}_LEGS][{P}_JOINTS] = "
        + _rows(fg.servo_id, "") + ";",
    ]
    sync_name = {code: name for name, code in SYNC_CODES.items()}[fg.sync]
    motion_name = {code: name for name, code in MOTIONS.items()}[fg.motion]
    lines += [
        "",
        "/* The phase structure (docs/HARDWARE.md, \"Gaits for firmware\"; SPEC section 5):",
        f" * {fg.n_groups} leg groups numbered in lift-off order, {p}_group[leg] = a leg's group,",
        f" * {p}_start[leg] = its start waypoint (grounded); {P}_FIRST_TURN = the group that",
        " * lifts off first. The lift-off rule and the motion between waypoints: */",
        f"#define {P}_GROUPS {fg.n_groups}",
        *(f"#define {P}_SYNC_{name.upper()} {code}"
          for name, code in sorted(SYNC_CODES.items(), key=lambda item: item[1])),
        f"#define {P}_SYNC {P}_SYNC_{sync_name.upper()}",
        *(f"#define {P}_MOTION_{name.upper()} {code}"
          for name, code in sorted(MOTIONS.items(), key=lambda item: item[1])),
        f"#define {P}_MOTION {P}_MOTION_{motion_name.upper()}",
        f"#define {P}_FIRST_TURN {fg.first_turn}",
        f"static const uint8_t {p}_group[{P}_LEGS] = " + _rows(fg.group, "") + ";",
        f"static const uint8_t {p}_start[{P}_LEGS] = " + _rows(fg.start, "") + ";",
    ]
    if fg.servo_angles:
        assert fg.offsets is not None and fg.signs is not None
        lines += [
            "",
            "/* The calibration: raw = sign*q + offset; offsets in counts of STEP_RAD. */",
            f"#define {P}_HAS_CALIBRATION 1",
            f"static const int16_t {p}_offset[{P}_LEGS][{P}_JOINTS] = "
            + _rows(fg.offsets, "") + ";",
            f"static const int8_t {p}_sign[{P}_LEGS][{P}_JOINTS] = " + _rows(fg.signs, "") + ";",
        ]
    else:
        lines += ["", f"#define {P}_HAS_CALIBRATION 0"]
    lines += ["", f"#endif /* FIRMWARE_TOOLS_GAIT_{P}_H */", ""]
    return "\n".join(lines)


def _c_string(text: str) -> str:
    return text.replace("\\", "\\\\").replace('"', '\\"')
