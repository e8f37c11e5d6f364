"""ServoBus: the robot's 12 servos on one or more python-can channels, in any protocol.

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

A mixed robot (protocol per channel or per joint) is one ServoBus: each joint's frames
are built by its own protocol, and a received frame is read by the protocols of the
servos on its channel (an MIT reply is an 11-bit frame on the master id, a CyberGear
one a 29-bit frame: they cannot be taken for one another).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import can
import numpy as np

from firmware_tools.io.errors import UserError
from firmware_tools.model.hardware import ActuatorModel, ServoMap
from firmware_tools.servos.base import BusCounters, CycleResult, RateError, Servos
from firmware_tools.servos.errors import (
    describe_error_frame,
    error_number,
    explain,
    explain_open_error,
    no_reply_checklist,
)
from firmware_tools.servos.load import ChannelLoad, bus_load, rate_problem
from firmware_tools.servos.protocol import REPLY, UNKNOWN, Frame, ServoProtocol, ServoReply


class CanTrace:
    """Every frame in both directions, written by python-can's writer for the file's
    suffix (``.log`` candump, ``.asc``, ``.blf``, ``.csv``, ...). Call :meth:`close`."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self._writer = can.Logger(str(self.path))
        except ValueError as exc:
            raise UserError(f"--can-log {self.path}: {exc}") from None
        self.frames = 0

    def record(self, msg: can.Message) -> None:
        self._writer.on_message_received(msg)
        self.frames += 1

    def close(self) -> None:
        if self._writer is not None:
            self._writer.stop()
            self._writer = None


def _configured_channel(kwargs: dict[str, Any]) -> Any:
    """The channel python-can's own configuration names (``$CAN_CHANNEL``, ``$CAN_CONFIG``,
    its config file), or None; an unknown interface is left for ``can.Bus`` to report."""
    try:
        channel = can.util.load_config(config=dict(kwargs)).get("channel")
    except Exception:  # noqa: BLE001 - a bad python-can config: can.Bus reports it itself
        return None
    return None if channel in (None, "") else channel


class ServoBus(Servos):
    """The 12 servos of a robot, whatever the channels they sit on."""

    def __init__(
        self,
        servo_map: ServoMap,
        actuator: ActuatorModel,
        buses: dict[str, can.BusABC],
        trace: CanTrace | None = None,
        protocol: ServoProtocol | None = None,
        clock: Callable[[], float] = time.perf_counter,
        protocols: dict[str, ServoProtocol] | None = None,
    ) -> None:
        self.map = servo_map
        self.actuator = actuator
        if protocols is None:
            if protocol is not None and not servo_map.mixed:
                protocols = {servo_map.protocols[0]: protocol}
            else:  # the ones the map names, never silently MIT
                from firmware_tools.servos.factory import build_protocols

                protocols = build_protocols(servo_map, actuator)
        #: Protocol name -> protocol; per joint, the one it speaks; per channel, the ones
        #: its servos speak (a received frame is read by these).
        self.protocols = protocols
        self.joint_protocol = [protocols[servo_map.protocol_of(j)]
                               for j in range(len(servo_map.joints))]
        self._channel_protocols = {
            ch: list(dict.fromkeys(self.joint_protocol[j] for j in servo_map.joints_on(ch)))
            for ch in servo_map.channels}
        #: The protocol of a one-protocol robot (on a mixed robot: of the first joint).
        self.protocol = self.joint_protocol[0]
        self.buses = buses
        self.trace = trace
        self.counters = BusCounters()
        self.timeout = actuator.reply_timeout
        self.clock = clock  # deadlines of collect() are on this clock (simulated in tests)
        self._index = {(ch, sid): i for i, (ch, sid) in enumerate(servo_map.joints)}
        self._t0 = self.clock()
        self._pending: dict[str, set[int]] = {ch: set() for ch in buses}
        # Per joint: frames sent to it, valid replies heard from it, and of those the ones
        # not awaited (after their window, duplicates): the accounting that tells a late
        # servo (its replies keep coming after the commands stop) from a prompt one.
        self.sent_to = np.zeros(12, dtype=int)
        self.heard_from = np.zeros(12, dtype=int)
        self.stray = np.zeros(12, dtype=int)
        self.send_errors = 0
        self.last_send_error: str | None = None
        #: Per channel: what the last error frames said (bus-off, error-passive, ...).
        self.bus_errors: dict[str, list[str]] = {}
        #: Per channel, the python-can interface it was opened with (None: its config's).
        self.interfaces: dict[str, str | None] = {}

    @classmethod
    def open(
        cls,
        servo_map: ServoMap,
        actuator: ActuatorModel,
        interface: str | None = None,
        channels: dict[str, Any] | None = None,
        trace: CanTrace | None = None,
        protocol: ServoProtocol | None = None,
        protocols: dict[str, ServoProtocol] | None = None,
    ) -> ServoBus:
        """Open one python-can bus per channel of the map.

        ``interface`` overrides every channel's; ``channels`` maps a channel name
        to the adapter's channel (e.g. ``{"can0": "vcan3"}``). Anything not given
        comes from the robot description, then from python-can's config file and
        environment (``CAN_INTERFACE``, ``CAN_CHANNEL``, ...).

        The adapter channel of a robot channel, first found: ``channels`` (``--channel``),
        the robot description's ``channel:``, python-can's configuration (``$CAN_CHANNEL``,
        then ``$CAN_CONFIG`` / its config file) for a single-channel robot only (one
        variable cannot name two adapters), else the robot channel's own name.
        """
        buses: dict[str, can.BusABC] = {}
        interfaces: dict[str, str | None] = {}
        single = len(servo_map.channels) == 1
        try:
            for name, ch in servo_map.channels.items():
                kwargs = dict(ch.options)
                kwargs.setdefault("bitrate", ch.bitrate)
                if interface is not None:
                    kwargs["interface"] = interface
                channel = (channels or {}).get(name, kwargs.pop("channel", None))
                if channel is None:
                    channel = _configured_channel(kwargs) if single else None
                kwargs["channel"] = name if channel is None else channel
                interfaces[name] = kwargs.get("interface")
                buses[name] = can.Bus(**kwargs)
        except (can.CanError, OSError, ValueError, ImportError, NotImplementedError) as exc:
            for b in buses.values():
                b.shutdown()
            raise UserError(explain_open_error(exc, name, kwargs)) from None
        out = cls(servo_map, actuator, buses, trace, protocol, protocols=protocols)
        out.interfaces = interfaces
        return out

    # ------------------------------------------------------------------ errors
    def explained(self, exc: BaseException, channel: str) -> can.CanOperationError:
        """``exc`` (a send or receive failure on ``channel``) as a ``CanOperationError``
        whose text is one line with what it means and the fix (:mod:`.errors`)."""
        ch = self.map.channels.get(channel)
        bus = self.buses.get(channel)
        adapter = getattr(bus, "channel", None) if bus is not None else None
        text = explain(exc, channel, adapter if isinstance(adapter, str) else None,
                       self.interfaces.get(channel), ch.bitrate if ch is not None else 1_000_000)
        out = can.CanOperationError(text, error_number(exc) or -1)
        out.explained = True  # type: ignore[attr-defined]
        out.robot_channel = channel  # type: ignore[attr-defined]
        return out

    def _recv(self, ch: str, bus: can.BusABC, timeout: float) -> can.Message | None:
        try:
            return bus.recv(timeout)
        except (can.CanError, OSError) as exc:
            raise self.explained(exc, ch) from exc

    # ------------------------------------------------------------------ frames
    def _send(self, ch: str, frame: Frame) -> None:
        msg = can.Message(arbitration_id=frame.arbitration_id, data=frame.data,
                          is_extended_id=frame.extended, channel=ch, is_rx=False,
                          timestamp=time.time())
        self.buses[ch].send(msg)
        self.counters.sent += 1
        if self.trace is not None:
            self.trace.record(msg)

    def _drain(self) -> None:
        """Drop (and count) frames left over from an earlier cycle."""
        for ch, bus in self.buses.items():
            while (msg := self._recv(ch, bus, 0.0)) is not None:
                self._classify(ch, msg, None)

    def _classify(self, ch: str, msg: can.Message, pending: set[int] | None
                  ) -> tuple[int, object] | None:
        """(joint index, reply) of a valid reply we are waiting for, else None (counted)."""
        if self.trace is not None:
            msg.channel = ch
            self.trace.record(msg)
        self.counters.received += 1
        if msg.is_error_frame:
            self.counters.unknown += 1
            self.bus_errors.setdefault(ch, []).append(describe_error_frame(msg))
            del self.bus_errors[ch][:-8]  # the last few are enough to say what happens
            return None
        if msg.is_remote_frame:
            self.counters.unknown += 1
            return None
        joint, rep, malformed = None, None, False
        for proto in self._channel_protocols.get(ch, ()):
            kind, got = proto.parse(msg.arbitration_id, bytes(msg.data), msg.is_extended_id)
            if kind == REPLY and got is not None:
                j = self._index.get((ch, got.servo_id))
                if j is not None and self.joint_protocol[j] is proto:
                    joint, rep = j, got
                    break
            elif kind != UNKNOWN:
                malformed = True
        if joint is None:
            if malformed:
                self.counters.malformed += 1
            else:
                self.counters.unknown += 1
            return None
        self.heard_from[joint] += 1
        if pending is None or joint not in pending:
            self.counters.stale += 1
            self.stray[joint] += 1
            return None
        return joint, rep

    def _send_frames(self, frames: Sequence[tuple[int, Frame]]) -> list[tuple[int, Exception]]:
        """Send ``frames`` (joint index, frame); a reply from each joint sent to is due.

        A frame the adapter refuses (``CanOperationError``, ``OSError`` such as ENOBUFS:
        its transmit queue is full) does not stop the others: it is retried once after
        the rest, and the joints still refused are returned with their error (no reply
        is awaited from them)."""
        self._drain()
        self._t0 = self.clock()
        self._pending = {ch: set() for ch in self.buses}
        failed: list[tuple[int, Frame, Exception]] = []
        for joint, frame in frames:
            self._try_send(joint, frame, failed)
        retry, failed = failed, []
        for joint, frame, _ in retry:
            self._try_send(joint, frame, failed)
        return [(joint, exc) for joint, _, exc in failed]

    def _try_send(self, joint: int, frame: Frame,
                  failed: list[tuple[int, Frame, Exception]]) -> bool:
        ch, _ = self.map.joints[joint]
        try:
            self._send(ch, frame)
        except (can.CanOperationError, OSError) as exc:
            self.send_errors += 1
            self.last_send_error = f"{type(exc).__name__}: {exc}"
            failed.append((joint, frame, exc))
            return False
        self.sent_to[joint] += 1
        self._pending[ch].add(joint)
        return True

    def listen(self, duration: float) -> np.ndarray:
        """Listen ``duration`` s for frames nobody awaits (after the last exchange) and
        return :attr:`stray`, the per-joint count of replies that came outside their
        window: with no commands going out, any reply now is a late one."""
        self._pending = {ch: set() for ch in self.buses}
        end = self.clock() + duration
        while (left := end - self.clock()) > 0:
            got = False
            for ch, bus in self.buses.items():
                msg = self._recv(ch, bus, min(left, 0.005) if len(self.buses) == 1 else 0.0)
                if msg is not None:
                    got = True
                    self._classify(ch, msg, None)
            if not got and len(self.buses) > 1:
                time.sleep(min(left, 0.001))
        return self.stray.copy()

    def collect(self, deadline: float | None = None) -> CycleResult:
        """The replies to the last :meth:`send`, waiting for them until ``deadline``
        (on :attr:`clock`; default: the actuator's reply timeout after the send). A
        deadline already past takes only what has arrived."""
        if deadline is None:
            deadline = self._t0 + self.timeout
        pos = np.full(12, np.nan)
        vel = np.full(12, np.nan)
        tor = np.full(12, np.nan)
        temp = np.full(12, np.nan)
        faults = np.zeros(12, dtype=np.int64)
        for ch, pending in self._pending.items():
            bus = self.buses[ch]
            while pending:
                remaining = deadline - self.clock()
                msg = self._recv(ch, bus, max(0.0, remaining))
                if msg is None:
                    break
                got = self._classify(ch, msg, pending)
                if got is None:
                    continue
                joint, rep = got
                pos[joint], vel[joint], tor[joint] = rep.position, rep.velocity, rep.torque
                temp[joint], faults[joint] = rep.temperature, rep.faults
                pending.discard(joint)
        missing = sorted(j for p in self._pending.values() for j in p)
        self._pending = {ch: set() for ch in self.buses}  # what comes later is stale
        return CycleResult(pos, vel, tor, missing, self.clock() - self._t0, temp, faults)

    def _exchange(self, frames: Sequence[tuple[int, Frame]]) -> CycleResult:
        """Send ``frames`` and collect one reply per joint addressed, within the timeout;
        a joint whose frame could not be sent is missing."""
        failed = self._send_frames(frames)
        res = self.collect()
        if failed:
            res.missing = sorted(set(res.missing) | {j for j, _ in failed})
        return res

    # -------------------------------------------------------------- operations
    def send(self, position: Iterable[float], velocity: Iterable[float] | float = 0.0,
             kp: Iterable[float] | float = 0.0, kd: Iterable[float] | float = 0.0,
             torque: Iterable[float] | float = 0.0) -> None:
        """One command to each of the 12 servos (raw servo units); :meth:`collect` the
        replies. Raises :class:`~firmware_tools.servos.base.SetpointError` (sending nothing)
        if one does not encode."""
        cols = [np.broadcast_to(np.asarray(v, dtype=float), (12,))
                for v in (position, velocity, kp, kd, torque)]
        protos = self.joint_protocol
        frames = [(j, protos[j].command(sid, float(cols[0][j]), float(cols[1][j]),
                                        float(cols[2][j]), float(cols[3][j]), float(cols[4][j])))
                  for j, (_, sid) in enumerate(self.map.joints)]
        failed = self._send_frames(frames)
        if failed:
            # The setpoint stream is broken: the caller must stop (the runtime's safe
            # stop retries the exits until its deadline). The others were sent.
            joint, exc = failed[0]
            raise self.explained(exc, self.map.joints[joint][0]) from exc

    def read_positions(self) -> CycleResult:
        """Torque off (kp = kd = torque = 0): the servos go limp and report where they are."""
        return self.cycle(0.0)

    def _special(self, kind: str, joints: Iterable[int]) -> CycleResult:
        """A mode frame (``kind``: enter, exit, zero) to each of ``joints`` in its own
        protocol, and their replies; one the adapter refused (send error) is reported
        missing, never raised: the caller retries the missing."""
        return self._exchange([(j, getattr(self.joint_protocol[j], kind)(self.map.joints[j][1]))
                               for j in joints])

    def enter_motor_mode(self, joints: Iterable[int] = range(12)) -> CycleResult:
        return self._special("enter", joints)

    def exit_motor_mode(self, joints: Iterable[int] = range(12)) -> CycleResult:
        """Motor mode off: each family's own stop frame (MIT's exit, CyberGear's type 4)."""
        return self._special("exit", joints)

    def set_zero(self, joints: Iterable[int] = range(12)) -> CycleResult:
        return self._special("zero", joints)

    def _await(self, ch: str, match: Callable[[can.Message], object | None],
               timeout: float) -> object | None:
        """The first non-None ``match(frame)`` of a frame received on ``ch`` within
        ``timeout`` seconds, or None; every frame is counted and traced."""
        bus = self.buses[ch]
        end = self.clock() + timeout
        while (left := end - self.clock()) > 0:
            msg = self._recv(ch, bus, left)
            if msg is None:
                break
            self.counters.received += 1
            if self.trace is not None:
                msg.channel = ch
                self.trace.record(msg)
            got = match(msg)
            if got is not None:
                return got
            self.counters.unknown += 1
        return None

    def probe(self, joint: int, servo_id: int, tries: int = 3) -> ServoReply | None:
        """Whether a servo answers at ``servo_id`` on ``joint``'s channel in ``joint``'s
        protocol: its reply to a torque-off (exit) frame sent there, or None."""
        ch = self.map.joints[joint][0]
        proto = self.joint_protocol[joint]

        def at(msg: can.Message) -> ServoReply | None:
            kind, rep = proto.parse(msg.arbitration_id, bytes(msg.data), msg.is_extended_id)
            return rep if kind == REPLY and rep is not None and rep.servo_id == servo_id else None

        for _ in range(tries):
            self._send(ch, proto.exit(servo_id))
            reply = self._await(ch, at, self.timeout)
            if reply is not None:
                return reply  # type: ignore[return-value]
        return None

    def set_servo_id(self, joint: int, new_id: int, tries: int = 3
                     ) -> tuple[bool, ServoReply | None]:
        """Give the servo of ``joint`` the CAN id ``new_id`` with its protocol's set-id frame
        and read it back there (its torque-off frame to ``new_id``): (whether it announced
        the new id, its reply at the new id or None); replies from ``new_id`` are then read
        as the joint's (the frames it sends still go to the map's id). Raises
        :class:`ValueError` for a protocol with no such frame or an id it cannot give."""
        ch, sid = self.map.joints[joint]
        proto = self.joint_protocol[joint]
        frame = proto.set_id(sid, new_id)  # raises first: nothing sent

        def announced(msg: can.Message) -> bool | None:
            got = proto.id_answer(msg.arbitration_id, bytes(msg.data), msg.is_extended_id)
            return True if got == new_id else None

        self._drain()
        ok, reply = False, None
        for _ in range(tries):
            self._send(ch, frame)
            ok = ok or self._await(ch, announced, self.timeout) is not None
            reply = self.probe(joint, new_id, tries)
            if reply is not None:
                break
        if ok or reply is not None:
            self._index.pop((ch, sid), None)
            self._index[(ch, new_id)] = joint
        return ok, reply

    def describe_faults(self, faults: int, joint: int | None = None) -> list[str]:
        """Names of the fault bits ``faults``: in ``joint``'s protocol; without a joint, in
        the first of the bus's protocols that names any (MIT servos report none)."""
        if joint is not None:
            return self.joint_protocol[joint].describe_faults(int(faults))
        for proto in self.protocols.values():
            if names := proto.describe_faults(int(faults)):
                return names
        return []

    def describe_missing(self, missing: Iterable[int]) -> str:
        """The joints named (leg, joint, id, channel); for servos never heard from since the
        bus opened, what to check (power, wiring, termination, bitrate, ids)."""
        missing = list(missing)
        text = super().describe_missing(missing)
        never = [j for j in missing if self.heard_from[j] == 0]
        if never:
            text += f" — {no_reply_checklist(self.map, never, self.heard_from, self.bus_errors)}"
        return text

    def load(self) -> list[ChannelLoad]:
        """Each channel's bits per cycle and highest cycle rate, from the frames of the
        protocols its own servos speak."""
        return bus_load(self.map, [p.bits_per_servo() for p in self.joint_protocol])

    def check_rate(self, rate: float) -> None:
        problem = rate_problem(self.load(), rate)
        if problem:
            raise RateError(problem)

    def close(self) -> None:
        for bus in self.buses.values():
            bus.shutdown()
        self.buses = {}

    def __enter__(self) -> ServoBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
