"""ServoBus: the robot's 12 MIT servos on one or more python-can channels.

The robot description maps each joint to a (channel, CAN id); python-can's own
configuration (``interface``, ``channel``, ``bitrate``, its config file and
environment variables) picks the adapter, so socketcan, pcan, slcan, gs_usb
and the rest work unchanged. One *cycle* sends the 12 commands and collects
the 12 replies within a timeout; a missing reply is reported per servo, never
raised. Frames from unknown ids or of the wrong length are counted and ignored.

A cycle is two halves, :meth:`ServoBus.send` and :meth:`ServoBus.collect`, so
that a fixed-rate loop can wait for the replies *as* its sleep to the next
tick (the reply window is the whole period, and the loop's own work never
waits on the bus); :meth:`ServoBus.cycle` is both with the actuator's timeout.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import can
import numpy as np

from firmware_tools.bus.mit import (
    ENTER_MOTOR_MODE,
    EXIT_MOTOR_MODE,
    REPLY_LENGTH,
    SET_ZERO,
    MitCodec,
)
from firmware_tools.hardware import ActuatorModel, ServoMap


def frame_bits(n_bytes: int) -> int:
    """Worst-case bits on the wire of a classical CAN frame with an 11-bit id and
    ``n_bytes`` of data, bit stuffing included (Davis et al., 2007):
    ``47 + 8n + floor((34 + 8n - 1) / 4)``."""
    return 47 + 8 * n_bytes + (34 + 8 * n_bytes - 1) // 4


@dataclass(frozen=True)
class ChannelLoad:
    channel: str
    bitrate: int
    servos: int
    bits_per_cycle: int

    @property
    def max_rate(self) -> float:
        """Highest command/reply cycle rate (Hz) the channel can carry."""
        return self.bitrate / self.bits_per_cycle if self.bits_per_cycle else float("inf")

    def load_at(self, rate: float) -> float:
        """Fraction of the channel's bitrate used at ``rate`` cycles/s."""
        return self.bits_per_cycle * rate / self.bitrate


def bus_load(servo_map: ServoMap) -> list[ChannelLoad]:
    """Bits per cycle (a command and a reply per servo) against each channel's bitrate."""
    out = []
    for name, ch in servo_map.channels.items():
        n = len(servo_map.ids_on(name))
        out.append(ChannelLoad(name, ch.bitrate, n, n * (frame_bits(8) + frame_bits(6))))
    return out


@dataclass
class CycleResult:
    """Raw servo readings of one cycle, per joint (order FL q1 ... RR q3); NaN where missing."""

    position: np.ndarray
    velocity: np.ndarray
    torque: np.ndarray
    missing: list[int] = field(default_factory=list)  # joint indices with no reply
    elapsed: float = 0.0

    @property
    def complete(self) -> bool:
        return not self.missing


@dataclass
class BusCounters:
    sent: int = 0
    received: int = 0
    unknown: int = 0  # frames from ids that are not ours (or not the master id)
    malformed: int = 0  # frames of the wrong length
    stale: int = 0  # replies left over from an earlier cycle, or duplicates


class CanTrace:
    """Every frame in both directions, written by python-can's writer for the file's
    suffix (``.log`` candump, ``.asc``, ``.blf``, ``.csv``, ...). Call :meth:`close`."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self._writer = can.Logger(str(self.path))
        except ValueError as exc:
            from firmware_tools.errors import UserError

            raise UserError(f"--can-log {self.path}: {exc}") from None
        self.frames = 0

    def record(self, msg: can.Message) -> None:
        self._writer.on_message_received(msg)
        self.frames += 1

    def close(self) -> None:
        if self._writer is not None:
            self._writer.stop()
            self._writer = None


class Servos(ABC):
    """What the runtime and the tools drive: 12 servos that take one command each and
    reply. Transports (CAN here, MuJoCo in ``physics/bus.py``) give :meth:`send`,
    :meth:`collect` and the mode frames; a cycle is always send then collect."""

    map: ServoMap

    @abstractmethod
    def send(self, position: Iterable[float], velocity: Iterable[float] | float = 0.0,
             kp: Iterable[float] | float = 0.0, kd: Iterable[float] | float = 0.0,
             torque: Iterable[float] | float = 0.0) -> None:
        """One command to each of the 12 servos (raw servo units)."""

    @abstractmethod
    def collect(self, deadline: float | None = None) -> CycleResult:
        """The replies to the last :meth:`send`."""

    @abstractmethod
    def read_positions(self) -> CycleResult: ...

    @abstractmethod
    def enter_motor_mode(self, joints: Iterable[int] = range(12)) -> CycleResult: ...

    @abstractmethod
    def exit_motor_mode(self, joints: Iterable[int] = range(12)) -> CycleResult: ...

    def cycle(self, position: Iterable[float], velocity: Iterable[float] | float = 0.0,
              kp: Iterable[float] | float = 0.0, kd: Iterable[float] | float = 0.0,
              torque: Iterable[float] | float = 0.0) -> CycleResult:
        """One command to each of the 12 servos (raw servo units), and their replies."""
        self.send(position, velocity, kp, kd, torque)
        return self.collect()

    def describe_missing(self, missing: Iterable[int]) -> str:
        return ", ".join(self.map.describe(j) for j in missing)

    def load(self) -> list[ChannelLoad]:
        return bus_load(self.map)


class ServoBus(Servos):
    """The 12 servos of a robot, whatever the channels they sit on."""

    def __init__(
        self,
        servo_map: ServoMap,
        actuator: ActuatorModel,
        buses: dict[str, can.BusABC],
        trace: CanTrace | None = None,
    ) -> None:
        self.map = servo_map
        self.actuator = actuator
        self.codec = MitCodec(actuator.ranges)
        self.buses = buses
        self.trace = trace
        self.counters = BusCounters()
        self.timeout = actuator.reply_timeout
        self._index = {(ch, sid): i for i, (ch, sid) in enumerate(servo_map.joints)}
        self._t0 = time.perf_counter()
        self._pending: dict[str, set[int]] = {ch: set() for ch in buses}

    @classmethod
    def open(
        cls,
        servo_map: ServoMap,
        actuator: ActuatorModel,
        interface: str | None = None,
        channels: dict[str, Any] | None = None,
        trace: CanTrace | None = None,
    ) -> ServoBus:
        """Open one python-can bus per channel of the map.

        ``interface`` overrides every channel's; ``channels`` maps a channel name
        to the adapter's channel (e.g. ``{"can0": "vcan3"}``). Anything not given
        comes from the robot description, then from python-can's config file and
        environment (``CAN_INTERFACE``, ``CAN_CHANNEL``, ...).
        """
        buses: dict[str, can.BusABC] = {}
        try:
            for name, ch in servo_map.channels.items():
                kwargs = dict(ch.options)
                kwargs.setdefault("bitrate", ch.bitrate)
                if interface is not None:
                    kwargs["interface"] = interface
                channel = (channels or {}).get(name, kwargs.pop("channel", name))
                buses[name] = can.Bus(channel=channel, **kwargs)
        except (can.CanError, OSError, ValueError, ImportError) as exc:
            for b in buses.values():
                b.shutdown()
            from firmware_tools.errors import UserError

            raise UserError(f"cannot open CAN channel {name!r}: {exc}") from None
        return cls(servo_map, actuator, buses, trace)

    # ------------------------------------------------------------------ frames
    def _send(self, ch: str, arbitration_id: int, data: bytes) -> None:
        msg = can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False,
                          channel=ch, is_rx=False, timestamp=time.time())
        self.buses[ch].send(msg)
        self.counters.sent += 1
        if self.trace is not None:
            self.trace.record(msg)

    def _drain(self) -> None:
        """Drop (and count) frames left over from an earlier cycle."""
        for ch, bus in self.buses.items():
            while (msg := bus.recv(0.0)) is not None:
                self._classify(ch, msg, None)

    def _classify(self, ch: str, msg: can.Message, pending: set[int] | None) -> int | None:
        """Joint index of a valid reply we are waiting for, else None (counted)."""
        if self.trace is not None:
            msg.channel = ch
            self.trace.record(msg)
        self.counters.received += 1
        if msg.arbitration_id != self.map.master_id or msg.is_extended_id or msg.is_remote_frame:
            self.counters.unknown += 1
            return None
        if msg.dlc != REPLY_LENGTH:
            self.counters.malformed += 1
            return None
        joint = self._index.get((ch, msg.data[0]))
        if joint is None:
            self.counters.unknown += 1
            return None
        if pending is None or joint not in pending:
            self.counters.stale += 1
            return None
        return joint

    def _send_frames(self, frames: Sequence[tuple[int, bytes]]) -> None:
        """Send ``frames`` (joint index, data); a reply from each joint addressed is due."""
        self._drain()
        self._t0 = time.perf_counter()
        self._pending = {ch: set() for ch in self.buses}
        for joint, data in frames:
            ch, sid = self.map.joints[joint]
            self._send(ch, sid, data)
            self._pending[ch].add(joint)

    def collect(self, deadline: float | None = None) -> CycleResult:
        """The replies to the last :meth:`send`, waiting for them until ``deadline``
        (``time.perf_counter()`` time; default: the actuator's reply timeout after the
        send). A deadline already past takes only what has arrived."""
        if deadline is None:
            deadline = self._t0 + self.timeout
        pos = np.full(12, np.nan)
        vel = np.full(12, np.nan)
        tor = np.full(12, np.nan)
        decode = self.codec.decode_reply
        for ch, pending in self._pending.items():
            bus = self.buses[ch]
            while pending:
                remaining = deadline - time.perf_counter()
                msg = bus.recv(max(0.0, remaining))
                if msg is None:
                    break
                joint = self._classify(ch, msg, pending)
                if joint is None:
                    continue
                rep = decode(msg.data)
                pos[joint], vel[joint], tor[joint] = rep.position, rep.velocity, rep.torque
                pending.discard(joint)
        missing = sorted(j for p in self._pending.values() for j in p)
        self._pending = {ch: set() for ch in self.buses}  # what comes later is stale
        return CycleResult(pos, vel, tor, missing, time.perf_counter() - self._t0)

    def _exchange(self, frames: Sequence[tuple[int, bytes]]) -> CycleResult:
        """Send ``frames`` and collect one reply per joint addressed, within the timeout."""
        self._send_frames(frames)
        return self.collect()

    # -------------------------------------------------------------- operations
    def send(self, position: Iterable[float], velocity: Iterable[float] | float = 0.0,
             kp: Iterable[float] | float = 0.0, kd: Iterable[float] | float = 0.0,
             torque: Iterable[float] | float = 0.0) -> None:
        """One command to each of the 12 servos (raw servo units); :meth:`collect` the
        replies. Raises :class:`CodecRangeError` (sending nothing) if one does not encode."""
        cols = [np.broadcast_to(np.asarray(v, dtype=float), (12,))
                for v in (position, velocity, kp, kd, torque)]
        enc = self.codec.encode_command
        frames = [(j, enc(float(cols[0][j]), float(cols[1][j]), float(cols[2][j]),
                          float(cols[3][j]), float(cols[4][j]))) for j in range(12)]
        self._send_frames(frames)

    def read_positions(self) -> CycleResult:
        """Torque off (kp = kd = torque = 0): the servos go limp and report where they are."""
        return self.cycle(0.0)

    def enter_motor_mode(self, joints: Iterable[int] = range(12)) -> CycleResult:
        return self._exchange([(j, ENTER_MOTOR_MODE) for j in joints])

    def exit_motor_mode(self, joints: Iterable[int] = range(12)) -> CycleResult:
        return self._exchange([(j, EXIT_MOTOR_MODE) for j in joints])

    def set_zero(self, joints: Iterable[int] = range(12)) -> CycleResult:
        return self._exchange([(j, SET_ZERO) for j in joints])

    def close(self) -> None:
        for bus in self.buses.values():
            bus.shutdown()
        self.buses = {}

    def __enter__(self) -> ServoBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
