"""The robot's hardware configuration: servo map and actuator model (robot description).

Kept apart from the model (geometry, masses, limits): wiring and gains do not
change what a gait does in the model, so they are not part of the robot hash
that gait tables record. Sections of the robot YAML::

    servos:
      protocol: mit                          # firmware_tools.servos.factory.PROTOCOLS
      master_id: 0
      channels: {can0: {bitrate: 1000000}}   # other keys go to python-can (interface, ...)
      joints:                                # per leg, (q1, q2, q3): [channel, CAN id]
        FL: [[can0, 1], [can0, 2], [can0, 3]]
        ...
    actuator:
      model: mit                             # ACTUATOR_RANGES: cybergear, robstride-01, ...
                                             # (default: servos.protocol's own ranges)
      position: [-12.5, 12.5]                # encodable ranges (override the model's)
      velocity: [-65, 65]
      kp: [0, 500]
      kd: [0, 5]
      torque: [-18, 18]
      run_kp: 20.0                           # runtime gains
      run_kd: 0.5
      damping_kd: 1.0                        # safe stop: kp = 0, this kd
      reply_timeout: 0.004                   # s, to collect a cycle's replies
      watchdog: 0.25                         # s of silence after which the servos go limp
      stance_feedforward: 1.0                # share of the stance load sent as tau_ff
      # the physical servo (the MuJoCo plant, physics/plant.py; defaults: Dynamixel XL430-W250)
      stall_torque: 1.4                      # N·m at zero speed
      no_load_speed: 5.97                    # rad/s at zero torque (the torque-speed line)
      torque_limit: 1.4                      # N·m, |kp term + kd term| together
      armature: 0.003                        # kg·m², reflected rotor inertia
      friction: 0.03                         # N·m, Coulomb joint friction
      damping: 0.02                          # N·m·s/rad, viscous joint friction
      command_latency: 0                     # ticks from a command's send to its effect
      reply_latency: 0                       # ticks the reply's joint state is old
      encoder_noise: 0.00044                 # rad, std of the reported position

An ``actuator:`` section that is given (and not empty) must hold run_kp, run_kd,
damping_kd and reply_timeout, and the physical servo's nine figures all or none: a
section cut short is refused naming the first missing field (docs/FORMATS.md).

A robot whose servos speak more than one protocol (a *mixed* robot) names the protocol
per channel or per joint; the most specific wins (joint, then channel, then
``servos.protocol``)::

    servos:
      protocol: mit                          # the default
      channels:
        can0: {bitrate: 1000000}             # mit
        can1: {bitrate: 1000000, protocol: cybergear}
      joints:
        FL: [[can0, 1], [can0, 2], [can0, 3]]
        RL: [[can1, 7], [can1, 8], {channel: can1, id: 9, protocol: cybergear}]
        RR: [[can1, 10], [can1, 11], [can1, 12, cybergear]]   # or a third element
    actuator:
      model: mit                             # the ranges of servos.protocol's joints
      families:                              # every other protocol's: model and overrides
        cybergear: {model: robstride-01, torque: [-12, 12]}

Each protocol's joints are encoded with their own family's ranges (a family left out of
``families`` takes its protocol's own row of ACTUATOR_RANGES); :attr:`ActuatorModel.ranges`
is what *every* joint can carry (the intersection), which is what the checks that treat
the 12 joints alike (gains, the pre-flight, upload, the physics torque) use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from firmware_tools import JOINTS, LEGS
from firmware_tools.io.schema import Reader

DEFAULT_BITRATE = 1_000_000
#: Most CAN channels a robot may list (12 servos: one channel each at most, and some spare).
MAX_CHANNELS = 16
#: Plausible bounds of the actuator section, (low, high, unit); docs/FORMATS.md. Ranges are
#: what a frame can carry (MIT: ±12.5 rad, ±65 rad/s, kp 0-500, kd 0-5, ±18 N·m), with room
#: for other servos; reply_timeout is the time to collect one cycle's replies.
ACTUATOR_BOUNDS: dict[str, tuple[float, float, str]] = {
    "position": (-100.0, 100.0, "rad"),
    "velocity": (-1000.0, 1000.0, "rad/s"),
    "kp": (0.0, 10_000.0, "N·m/rad"),
    "kd": (0.0, 1000.0, "N·m·s/rad"),
    "torque": (-1000.0, 1000.0, "N·m"),
    "run_kp": (0.0, 10_000.0, "N·m/rad"),
    "run_kd": (0.0, 1000.0, "N·m·s/rad"),
    "damping_kd": (0.0, 1000.0, "N·m·s/rad"),
    "reply_timeout": (0.0, 1.0, "s"),
    "watchdog": (0.0, 10.0, "s"),
    "stance_feedforward": (0.0, 2.0, "of the stance legs' load"),
    # The physical servo (physics/plant.py): a torque-speed line, one torque limit for the
    # whole law, reflected inertia, joint friction, latencies, encoder noise.
    "stall_torque": (0.0, 1000.0, "N·m"),
    "no_load_speed": (0.0, 1000.0, "rad/s"),
    "torque_limit": (0.0, 1000.0, "N·m"),
    "armature": (0.0, 1.0, "kg·m²"),
    "friction": (0.0, 100.0, "N·m"),
    "damping": (0.0, 100.0, "N·m·s/rad"),
    "command_latency": (0, 100, "ticks"),
    "reply_latency": (0, 100, "ticks"),
    "encoder_noise": (0.0, 0.1, "rad"),
}
#: Fields of the physical servo that must be > 0 (the others may be 0).
_POSITIVE = ("stall_torque", "no_load_speed", "torque_limit")
_TICKS = ("command_latency", "reply_latency")
PHYSICAL_FIELDS = ("stall_torque", "no_load_speed", "torque_limit", "armature", "friction",
                   "damping", "command_latency", "reply_latency", "encoder_noise")
#: The runtime's gains and reply timeout: required in an ``actuator:`` section that is
#: given (every shipped robot gives them; they belong to the servos, so a section that
#: names the servos without them was cut short or left half-written).
RUNTIME_FIELDS = ("run_kp", "run_kd", "damping_kd", "reply_timeout")
#: Gains that must be > 0: a gait run with no position gain, or a safe stop with no
#: damping, would let the robot fall.
_POSITIVE_GAINS = ("run_kp", "damping_kd")


@dataclass(frozen=True)
class ActuatorRanges:
    """Encodable ranges of the actuator model (what a frame can carry)."""

    position: tuple[float, float] = (-12.5, 12.5)
    velocity: tuple[float, float] = (-65.0, 65.0)
    kp: tuple[float, float] = (0.0, 500.0)
    kd: tuple[float, float] = (0.0, 5.0)
    torque: tuple[float, float] = (-18.0, 18.0)

    def step(self, name: str, bits: int) -> float:
        """One quantisation step of ``name`` sent on ``bits`` bits."""
        lo, hi = getattr(self, name)
        return (hi - lo) / ((1 << bits) - 1)


_4PI = 4 * math.pi

#: Encodable ranges per actuator model (position, velocity, kp, kd, torque), from the
#: manufacturers' tables: CyberGear, Xiaomi's instruction manual §4.1.2 (English
#: translation: github.com/belovictor/cybergear-docs); RobStride, the MIT-frame tables of
#: RobStride Dynamics' own Python SDK (robstride_dynamics/table.py, PyPI 0.0.1). The
#: kscalelabs/robstride driver gives other figures for RS-00 (±33 rad/s, ±14 N·m) and
#: RS-03 (±20 rad/s); the manufacturer's are taken. Any range can be overridden in the file.
ACTUATOR_RANGES: dict[str, ActuatorRanges] = {
    "mit": ActuatorRanges(),
    "cybergear": ActuatorRanges((-_4PI, _4PI), (-30.0, 30.0), (0.0, 500.0), (0.0, 5.0),
                                (-12.0, 12.0)),
    "robstride-00": ActuatorRanges((-_4PI, _4PI), (-50.0, 50.0), (0.0, 500.0), (0.0, 5.0),
                                   (-17.0, 17.0)),
    "robstride-01": ActuatorRanges((-_4PI, _4PI), (-44.0, 44.0), (0.0, 500.0), (0.0, 5.0),
                                   (-17.0, 17.0)),
    "robstride-02": ActuatorRanges((-_4PI, _4PI), (-44.0, 44.0), (0.0, 500.0), (0.0, 5.0),
                                   (-17.0, 17.0)),
    "robstride-03": ActuatorRanges((-_4PI, _4PI), (-50.0, 50.0), (0.0, 5000.0), (0.0, 100.0),
                                   (-60.0, 60.0)),
    "robstride-04": ActuatorRanges((-_4PI, _4PI), (-15.0, 15.0), (0.0, 5000.0), (0.0, 100.0),
                                   (-120.0, 120.0)),
}


def intersect_ranges(ranges: list[ActuatorRanges]) -> ActuatorRanges:
    """What every one of ``ranges`` can carry (per field: the highest low, the lowest high)."""
    fields = {}
    for name in RANGE_FIELDS:
        lows, highs = zip(*(getattr(r, name) for r in ranges), strict=True)
        fields[name] = (max(lows), min(highs))
    return ActuatorRanges(**fields)


RANGE_FIELDS = ("position", "velocity", "kp", "kd", "torque")


@dataclass(frozen=True)
class ActuatorModel:
    ranges: ActuatorRanges = ActuatorRanges()  # what every joint can carry (all families)
    run_kp: float = 20.0
    run_kd: float = 0.5
    damping_kd: float = 1.0
    reply_timeout: float = 0.004
    model: str = "mit"  # a row of ACTUATOR_RANGES (the ranges above may override it)
    # The servo-side watchdog (s): a servo given no command for this long goes limp. The
    # runtime refuses rates too slow for it and ends a run whose host stalled longer.
    # MIT servos set it in their own setup menu (CAN_TIMEOUT, in 25 µs loop cycles: the
    # firmware default 1000 = 25 ms); the emulated ones in hil/ use 0.25 s.
    watchdog: float = 0.25
    # The stance legs' share of the robot's weight fed forward as joint torque (the MIT
    # law's tau_ff; model/load.py): 1.0 carries the whole load, so a loaded joint does not
    # droop by load / run_kp below its waypoint; 0.0 sends no torque (as before).
    stance_feedforward: float = 1.0
    # Per protocol family spoken by the robot: (protocol, actuator model, encodable ranges).
    # Empty for a model built without a servo map: every protocol then uses ``ranges``.
    families: tuple[tuple[str, str, ActuatorRanges], ...] = ()

    def ranges_for(self, protocol: str) -> ActuatorRanges:
        """The encodable ranges of the joints that speak ``protocol`` (their frames')."""
        for name, _, rng in self.families:
            if name == protocol:
                return rng
        return self.ranges

    def model_for(self, protocol: str) -> str:
        """The actuator model (a row of ACTUATOR_RANGES) of ``protocol``'s joints."""
        for name, model, _ in self.families:
            if name == protocol:
                return model
        return self.model
    # The physical servo, as the MuJoCo plant applies it (physics/plant.py). Defaults: the
    # Dynamixel XL430-W250 at 11.1 V (ROBOTIS e-manual: 57 g, stall 1.4 N·m, no load 57 rpm
    # = 5.97 rad/s, 258.5:1), the figures and their sources are in data/robot.yaml. The
    # MIT ranges above stay what a frame can carry; these are what the servo can do.
    stall_torque: float = 1.4  # N·m at zero speed: the torque-speed line's foot
    no_load_speed: float = 5.97  # rad/s where the line reaches zero torque
    torque_limit: float = 1.4  # N·m: |kp (q* - q) + kd (dq* - dq)| never exceeds it
    armature: float = 0.003  # kg·m²: the rotor's inertia through the gears (N² J_rotor)
    friction: float = 0.03  # N·m: Coulomb friction of the gear train (MuJoCo frictionloss)
    damping: float = 0.02  # N·m·s/rad: viscous friction (the back-EMF is in the line)
    command_latency: int = 0  # ticks from a command's send to the servo acting on it
    reply_latency: int = 0  # ticks the joint state in a reply is old
    encoder_noise: float = 0.00044  # rad, std of the reported position (12 bits: 2π/4096/√12)

    def available_torque(self, speed: Any) -> tuple[Any, Any]:
        """(lowest, highest) torque the servo can give at joint ``speed`` (rad/s, scalar or
        array): a DC motor's line ``stall (1 - w / w0)`` in the direction of motion and
        ``stall (1 + w / w0)`` against it, each capped by the torque limit. Why a line: at a
        fixed supply voltage the back-EMF eats into the current as the motor speeds up."""
        w = np.asarray(speed, dtype=float) / self.no_load_speed
        lim = self.torque_limit
        hi = np.clip(self.stall_torque * (1.0 - w), -lim, lim)
        lo = np.clip(-self.stall_torque * (1.0 + w), -lim, lim)
        return lo, hi


@dataclass(frozen=True)
class ServoChannel:
    name: str
    bitrate: int = DEFAULT_BITRATE
    options: dict[str, Any] = field(default_factory=dict)  # passed to can.Bus
    protocol: str | None = None  # the channel's protocol (None: servos.protocol)


@dataclass(frozen=True)
class ServoMap:
    """Which CAN channel and id drive each of the 12 joints (order FL q1 ... RR q3)."""

    master_id: int
    channels: dict[str, ServoChannel]
    joints: tuple[tuple[str, int], ...]  # 12 x (channel name, CAN id)
    protocol: str = "mit"  # the default: a row of firmware_tools.servos.factory.PROTOCOLS
    # Per joint (12, order FL q1 ... RR q3): its protocol, and the field that set it (for
    # errors); empty: every joint speaks ``protocol``.
    joint_protocols: tuple[str, ...] = ()
    protocol_fields: tuple[str, ...] = ()

    def protocol_of(self, index: int) -> str:
        """The protocol joint ``index`` speaks."""
        return self.joint_protocols[index] if self.joint_protocols else self.protocol

    def protocol_field(self, index: int) -> str:
        """The field of the robot description that chose joint ``index``'s protocol."""
        return self.protocol_fields[index] if self.protocol_fields else "servos.protocol"

    @property
    def protocols(self) -> tuple[str, ...]:
        """The protocols the joints speak, in joint order of first use."""
        return tuple(dict.fromkeys(self.protocol_of(i) for i in range(len(self.joints))))

    @property
    def mixed(self) -> bool:
        """More than one protocol on the robot."""
        return len(self.protocols) > 1

    def ids_on(self, channel: str) -> list[int]:
        return [i for ch, i in self.joints if ch == channel]

    def joints_on(self, channel: str) -> list[int]:
        """Indices of the joints on ``channel``."""
        return [j for j, (ch, _) in enumerate(self.joints) if ch == channel]

    def joint_name(self, index: int) -> str:
        return f"{LEGS[index // 3]} {JOINTS[index % 3]}"

    def describe(self, index: int) -> str:
        ch, sid = self.joints[index]
        return f"{self.joint_name(index)} (id {sid} on {ch})"


def default_servo_map() -> ServoMap:
    """All 12 servos on one channel at 1 Mbit/s, ids 1-12 in the order FL q1 ... RR q3."""
    return ServoMap(0, {"can0": ServoChannel("can0")},
                    tuple(("can0", i + 1) for i in range(12)))


def servo_map_from_dict(data: Any, path: str | Path | None) -> ServoMap:
    r = Reader(path)
    sec = r.mapping(data, "servos")
    r.only_keys(sec, ("protocol", "master_id", "channels", "joints"), "servos")
    protocol = r.string(sec.get("protocol", "mit"), "servos.protocol", max_len=64)
    master = r.integer(sec.get("master_id", 0), "servos.master_id", 0, 0x7FF)
    chans_raw = r.mapping(r.key(sec, "channels", "servos"), "servos.channels")
    if len(chans_raw) > MAX_CHANNELS:
        raise r.fail("servos.channels", f"lists {len(chans_raw)} channels; at most "
                     f"{MAX_CHANNELS} are accepted")
    channels = {}
    for name, cfg in chans_raw.items():
        r.string(name, f"servos.channels.{name}", max_len=64)
        where = f"servos.channels.{name}"
        cfg = dict(r.mapping(cfg or {}, where))
        for key in cfg:
            if not isinstance(key, str):
                raise r.fail(f"{where}.{key}", "option names must be text (python-can options)")
        bitrate = r.integer(cfg.pop("bitrate", DEFAULT_BITRATE), f"{where}.bitrate", 10_000,
                            8_000_000)
        ch_protocol = None
        if "protocol" in cfg:  # the tool's, not python-can's
            ch_protocol = r.string(cfg.pop("protocol"), f"{where}.protocol", max_len=64)
        channels[str(name)] = ServoChannel(str(name), bitrate, cfg, ch_protocol)
    if not channels:
        raise r.fail("servos.channels", "needs at least one channel")
    joints_raw = r.mapping(r.key(sec, "joints", "servos"), "servos.joints")
    r.only_keys(joints_raw, LEGS, "servos.joints")
    joints: list[tuple[str, int]] = []
    protocols: list[str] = []
    fields: list[str] = []
    seen: dict[tuple[str, int], str] = {}
    for leg in LEGS:
        entries = r.key(joints_raw, leg, "servos.joints")
        if not isinstance(entries, list) or len(entries) != 3:
            raise r.fail(f"servos.joints.{leg}", "must list 3 [channel, id] pairs (q1, q2, q3)")
        for j, entry in enumerate(entries):
            where = f"servos.joints.{leg}[{j}]"
            ch, raw_id, joint_protocol = _joint_entry(r, entry, where)
            if not isinstance(ch, str):
                raise r.fail(where, f"channel must be a name from servos.channels, got "
                             f"{ch!r}"[:200])
            if ch not in channels:
                raise r.fail(where, f"channel {ch!r} is not in servos.channels")
            if joint_protocol is not None:
                protocols.append(r.string(joint_protocol, f"{where}.protocol", max_len=64))
                fields.append(f"{where}.protocol")
            elif channels[ch].protocol is not None:
                protocols.append(channels[ch].protocol)
                fields.append(f"servos.channels.{ch}.protocol")
            else:
                protocols.append(protocol)
                fields.append("servos.protocol")
            sid = r.integer(raw_id, where, 1, 0x7FF)
            if sid == master:
                raise r.fail(where, f"id {sid} is the master id")
            if (ch, sid) in seen:
                raise r.fail(where, f"id {sid} on {ch} is already {seen[(ch, sid)]}")
            seen[(ch, sid)] = f"{leg} {JOINTS[j]}"
            joints.append((ch, sid))
    if all(p == protocol for p in protocols):
        return ServoMap(master, channels, tuple(joints), protocol)
    return ServoMap(master, channels, tuple(joints), protocol, tuple(protocols), tuple(fields))


_JOINT_FORMS = ("must be [channel, CAN id], [channel, CAN id, protocol] or "
                "{channel: NAME, id: N, protocol: NAME}")


def _joint_entry(r: Reader, entry: Any, where: str) -> tuple[Any, Any, Any]:
    """(channel, id, protocol or None) of one ``servos.joints`` entry, in either form."""
    if isinstance(entry, list) and len(entry) in (2, 3):
        return entry[0], entry[1], entry[2] if len(entry) == 3 else None
    if isinstance(entry, dict):
        r.only_keys(entry, ("channel", "id", "protocol"), where)
        return (r.key(entry, "channel", where), r.key(entry, "id", where),
                entry.get("protocol"))
    raise r.fail(where, _JOINT_FORMS)


def _check_complete(r: Reader, sec: Any) -> None:
    """A given ``actuator:`` section holds the runtime's fields, and the physical servo's
    figures all or none: a section that lacks them was cut short, and would otherwise run
    on defaults made for another servo (the MIT gains, the XL430-W250's figures)."""
    if not sec:  # `actuator: {}`: every default, as if the section were not there
        return
    todo = "; give it (firmware_tools/data/robot.yaml shows every field)"
    for k in RUNTIME_FIELDS:
        if k not in sec:
            raise r.fail(f"actuator.{k}", "missing: an actuator section needs "
                         f"{', '.join(RUNTIME_FIELDS)}{todo}")
    given = [k for k in PHYSICAL_FIELDS if k in sec]
    if given:
        for k in PHYSICAL_FIELDS:
            if k not in sec:
                raise r.fail(f"actuator.{k}", f"missing: the physical servo's figures "
                             f"({', '.join(PHYSICAL_FIELDS)}) go together, and "
                             f"{given[0]} is given{todo}, or leave them all out for the "
                             "XL430-W250's")


def _ranges_section(r: Reader, sec: Any, where: str, default_model: str
                    ) -> tuple[str, ActuatorRanges]:
    """(model name, ranges) of an actuator section or family entry: the model's row of
    ACTUATOR_RANGES with the ranges given in the section instead."""
    prefix = f"{where}." if where else ""
    model_name = r.string(sec.get("model", default_model), f"{prefix}model")
    if model_name not in ACTUATOR_RANGES:
        raise r.fail(f"{prefix}model", f"unknown actuator model {model_name!r} (known: "
                     f"{', '.join(ACTUATOR_RANGES)}); or give its ranges and leave it out")
    ranges = {}
    for k in RANGE_FIELDS:
        if k in sec:
            b_lo, b_hi, unit = ACTUATOR_BOUNDS[k]
            lo, hi = r.vector(sec[k], f"{prefix}{k}", 2, lo=b_lo, hi=b_hi, unit=unit)
            if not lo < hi:
                raise r.fail(f"{prefix}{k}", f"needs low < high, got [{lo}, {hi}]")
            ranges[k] = (lo, hi)
    return model_name, replace(ACTUATOR_RANGES[model_name], **ranges)


def _default_model(protocol: str) -> str:
    """A protocol's own row of ACTUATOR_RANGES (its frames' ranges), else MIT's."""
    return protocol if protocol in ACTUATOR_RANGES else "mit"


def actuator_from_dict(data: Any, path: str | Path | None,
                       servo_map: ServoMap | None = None) -> ActuatorModel:
    """The actuator section; with the robot's ``servo_map``, the ranges of every protocol
    family its joints speak (``model`` and the ranges for ``servos.protocol``'s joints,
    ``families.NAME`` for the others)."""
    r = Reader(path)
    sec = r.mapping(data, "actuator")
    r.only_keys(sec, ("model", *RANGE_FIELDS, "run_kp", "run_kd", "damping_kd",
                      "reply_timeout", "watchdog", "stance_feedforward", "families",
                      *PHYSICAL_FIELDS), "actuator")
    _check_complete(r, sec)
    primary = servo_map.protocol if servo_map is not None else "mit"
    used = servo_map.protocols if servo_map is not None else (primary,)
    model_name, base = _ranges_section(r, sec, "actuator", _default_model(primary))
    families: list[tuple[str, str, ActuatorRanges]] = []
    if primary in used:
        families.append((primary, model_name, base))
    elif any(k in sec for k in ("model", *RANGE_FIELDS)):
        given = "model" if "model" in sec else next(k for k in RANGE_FIELDS if k in sec)
        raise r.fail(f"actuator.{given}", f"is for the joints of servos.protocol "
                     f"{primary!r}, and no joint speaks it (they speak {', '.join(used)}): "
                     f"give their ranges under actuator.families.NAME instead")
    fam_raw = r.mapping(sec.get("families", {}) or {}, "actuator.families")
    for name in fam_raw:
        where = f"actuator.families.{name}"
        if name == primary:
            raise r.fail(where, f"{name!r} is servos.protocol: its ranges are actuator.model "
                         "and the ranges above, not a family entry")
        if name not in used:
            raise r.fail(where, f"no joint speaks {name!r} (the joints speak "
                         f"{', '.join(used)})")
    for name in used:
        if name == primary:
            continue
        entry = r.mapping(fam_raw.get(name, {}) or {}, f"actuator.families.{name}")
        r.only_keys(entry, ("model", *RANGE_FIELDS), f"actuator.families.{name}")
        families.append((name, *_ranges_section(r, entry, f"actuator.families.{name}",
                                                _default_model(name))))
    ranges = intersect_ranges([rng for _, _, rng in families])
    for k in RANGE_FIELDS:
        lo, hi = getattr(ranges, k)
        if not lo < hi:
            raise r.fail(f"actuator.{k}", f"the families' {k} ranges do not overlap "
                         f"({', '.join(f'{n}: {list(getattr(g, k))}' for n, _, g in families)})")
    scalars = {}
    for k in ("run_kp", "run_kd", "damping_kd", "reply_timeout", "watchdog",
              "stance_feedforward"):
        if k in sec:
            b_lo, b_hi, unit = ACTUATOR_BOUNDS[k]
            scalars[k] = r.number(sec[k], f"actuator.{k}", positive=k in _POSITIVE_GAINS,
                                  non_negative=True, lo=b_lo, hi=b_hi, unit=unit)
    for k in PHYSICAL_FIELDS:
        if k not in sec:
            continue
        b_lo, b_hi, unit = ACTUATOR_BOUNDS[k]
        where = f"actuator.{k}"
        if k in _TICKS:
            scalars[k] = r.integer(sec[k], where, int(b_lo), int(b_hi))
        else:
            scalars[k] = r.number(sec[k], where, positive=k in _POSITIVE, non_negative=True,
                                  lo=b_lo, hi=b_hi, unit=unit)
    model = ActuatorModel(ranges, **scalars, model=model_name,
                          families=tuple(families) if servo_map is not None else ())
    for name, value in (("run_kp", model.run_kp), ("run_kd", model.run_kd),
                        ("damping_kd", model.damping_kd)):
        rng = model.ranges.kp if name == "run_kp" else model.ranges.kd
        if not rng[0] <= value <= rng[1]:
            raise r.fail(f"actuator.{name}", f"{value} outside the encodable range {list(rng)}"
                         + (" (of every family)" if len(families) > 1 else ""))
    if model.reply_timeout <= 0:
        raise r.fail("actuator.reply_timeout", "must be > 0")
    if model.watchdog <= 0:
        raise r.fail("actuator.watchdog", "must be > 0 (seconds of silence before the servos "
                     "go limp)")
    return model
