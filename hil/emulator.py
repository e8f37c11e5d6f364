"""An emulated robot: 12 servos on python-can buses (virtual by default), of a pluggable
family: MIT mini-cheetah frames (:class:`MitFamily`) or CyberGear / RobStride 29-bit frames
(:class:`CyberGearFamily`), chosen by the robot description's ``servos.protocol``. On a
mixed robot (protocol per channel or per joint) each servo is of its joint's family, with
that family's actuator ranges, and answers only frames of its own family.

Each servo is a joint with inertia, viscous and Coulomb friction, a torque and
a speed limit, driven by the MIT control law
``τ = kp(p_des − p) + kd(v_des − v) + τ_ff`` (in motor mode) and integrated at a
fixed step. It replies once to every frame it receives; with no command for
``watchdog`` seconds it goes limp. The robot's true mounting is hidden in it:
the raw servo angle is ``raw = sign·q + offset`` for the model angle q. Faults
can be injected per servo: ``dead`` (never replies), ``late`` (replies after a
delay), ``stuck`` (does not move) and ``garbage`` (replies with bad frames).

Every servo also has a winding temperature, a first-order thermal model driven by the
copper loss of its torque (:class:`ThermalModel`). A family that reports faults
(CyberGear) trips at the over-temperature threshold: the servo drops to reset mode (torque
off), reports the over-temperature bit in every feedback frame and sends one type 21 fault
report; it can be enabled again only once it has cooled below the warning level and been
told to clear its faults (stop with ``data[0] = 1``). :meth:`EmulatedRobot.set_fault_bits`
injects any other feedback fault bits.

It runs in-process: one thread per channel, each on its own bus instance.
"""

from __future__ import annotations

import heapq
import math
import sys
import threading
import time
import uuid
from abc import ABC, abstractmethod
from dataclasses import dataclass, field, replace
from typing import ClassVar

import can
import numpy as np

from firmware_tools.calibration.file import Calibration
from firmware_tools.model.hardware import ActuatorModel, ServoMap
from firmware_tools.servos import cybergear as cg
from firmware_tools.servos.mit import REPLY_LENGTH, MitCodec, special_kind


@dataclass
class JointDynamics:
    """One servo's output: SI units, at the joint."""

    inertia: float = 0.003  # kg·m²
    viscous: float = 0.01  # N·m·s/rad
    coulomb: float = 0.02  # N·m
    torque_limit: float = 4.0  # N·m (the motor's, not the protocol's range)
    speed_limit: float = 30.0  # rad/s
    step: float = 0.0005  # s, fixed integration step


@dataclass
class ThermalModel:
    """Winding temperature: ``C dT/dt = P - (T - T_ambient) / R_th`` with the copper loss
    ``P = R_winding (τ / k_t)²``. Defaults from the CyberGear manual: k_t 0.87 N·m/A,
    0.45 Ω line resistance (x 1.5 for the three phases' loss), over-temperature fault at
    80 °C and warning at 75 °C; R_th and C are fitted so that its 12 N·m peak reaches the
    120 °C winding limit in about the manual's 28 s, and its 4 N·m rated load stays below
    the warning (steady 75 °C at 25 °C ambient)."""

    ambient: float = 25.0  # °C
    k_t: float = 0.87  # N·m/A
    r_winding: float = 0.675  # Ω
    r_th: float = 3.5  # K/W, winding to ambient
    capacity: float = 35.0  # J/K
    trip: float = 80.0  # °C, over-temperature fault
    warning: float = 75.0  # °C, below which a tripped servo may clear its fault

    def power(self, tau_sq: float) -> float:
        """Copper loss (W) at a mean squared torque ``tau_sq`` (N·m²)."""
        return self.r_winding * tau_sq / (self.k_t * self.k_t)

    def step(self, temperature: float, tau_sq: float, dt: float) -> float:
        """The temperature after ``dt`` s at a constant mean squared torque (exact)."""
        steady = self.ambient + self.r_th * self.power(tau_sq)
        return steady + (temperature - steady) * math.exp(-dt / (self.r_th * self.capacity))


@dataclass
class EmulatedServo:
    servo_id: int
    phys: float = 0.0  # output angle in the servo's own frame before set-zero
    vel: float = 0.0
    zero: float = 0.0  # set-zero shift: raw = phys - zero
    motor_mode: bool = False
    cmd: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)
    last_cmd: float = -math.inf
    last_t: float | None = None
    torque: float = 0.0
    fault: str | None = None  # None, "dead", "late", "stuck", "garbage"
    delay: float = 0.0
    received: int = 0
    watchdog_trips: int = 0
    frames: dict[str, int] = field(default_factory=dict)
    temperature: float = 25.0  # °C, winding
    tripped: bool = False  # over-temperature latched (until cooled and cleared)
    fault_bits: int = 0  # injected feedback fault bits (family-specific)
    params: dict[str, float] = field(default_factory=dict)  # parameters written (CyberGear)

    @property
    def raw(self) -> float:
        return self.phys - self.zero


@dataclass
class Request:
    """What a frame asks of a servo, whatever the family."""

    kind: str  # command, enter, exit, zero, set_id, param_read, param_write, bad
    cmd: tuple[float, float, float, float, float] | None = None
    clear: bool = False  # exit: also clear latched faults
    param: str = ""
    value: float = 0.0


class ServoFamily(ABC):
    """The frames of one servo family, as the servos see them."""

    name: ClassVar[str] = ""
    #: The family's servos report faults and protect themselves (over-temperature trip).
    reports_faults: ClassVar[bool] = False

    def __init__(self, actuator: ActuatorModel, master_id: int) -> None:
        self.actuator = actuator
        self.master_id = master_id

    @abstractmethod
    def target(self, msg: can.Message) -> int | None:
        """The servo id a frame is addressed to, or None (not a servo's request)."""

    @abstractmethod
    def decode(self, msg: can.Message) -> Request: ...

    @abstractmethod
    def reply(self, s: EmulatedServo, req: Request, mode_run: bool) -> can.Message | None:
        """The servo's answer to ``req`` (its state after acting on it)."""

    @abstractmethod
    def garbage(self, s: EmulatedServo, rng: np.random.Generator) -> can.Message:
        """A reply that the host cannot read (wrong length), on the host's reply id."""

    def fault_report(self, s: EmulatedServo, warning: bool) -> can.Message | None:
        """A frame announcing a fault that just tripped (none by default); ``warning``: the
        temperature is at or above the warning level."""
        return None


class MitFamily(ServoFamily):
    """MIT mini-cheetah servos: 11-bit ids, special frames for the modes, 6-byte replies."""

    name = "mit"

    def __init__(self, actuator: ActuatorModel, master_id: int) -> None:
        super().__init__(actuator, master_id)
        self.codec = MitCodec(actuator.ranges)

    def target(self, msg: can.Message) -> int | None:
        return None if msg.is_extended_id else msg.arbitration_id

    def decode(self, msg: can.Message) -> Request:
        data = bytes(msg.data)
        kind = special_kind(data)
        if kind is not None:
            return Request(kind)
        if len(data) == 8:
            return Request("command", tuple(self.codec.decode_command(data)))
        return Request("bad")

    def reply(self, s: EmulatedServo, req: Request, mode_run: bool) -> can.Message:
        payload = self.codec.encode_reply(s.servo_id, s.raw, s.vel, s.torque)
        return can.Message(arbitration_id=self.master_id, data=payload, is_extended_id=False)

    def garbage(self, s: EmulatedServo, rng: np.random.Generator) -> can.Message:
        n = int(rng.integers(0, 9))
        if n == REPLY_LENGTH:
            n = 7
        payload = bytes(rng.integers(0, 256, size=n, dtype=np.uint8))
        return can.Message(arbitration_id=self.master_id, data=payload, is_extended_id=False)


class CyberGearFamily(ServoFamily):
    """CyberGear / RobStride servos: 29-bit ids, operation control, type 2 feedback with
    temperature, mode and fault bits; parameters, set CAN id and fault reports."""

    name = "cybergear"
    reports_faults = True
    _REQUESTS: ClassVar[dict[int, str]] = {
        cg.CONTROL: "command", cg.ENABLE: "enter", cg.STOP: "exit", cg.SET_ZERO: "zero",
        cg.SET_CAN_ID: "set_id", cg.PARAM_READ: "param_read", cg.PARAM_WRITE: "param_write",
    }

    def __init__(self, actuator: ActuatorModel, master_id: int) -> None:
        super().__init__(actuator, master_id)
        self.codec = cg.CyberGearCodec(actuator.ranges)

    def target(self, msg: can.Message) -> int | None:
        if not msg.is_extended_id:
            return None
        kind, _, target = cg.split_id(msg.arbitration_id)
        return target if kind in self._REQUESTS else None

    def decode(self, msg: can.Message) -> Request:
        kind, data2, _ = cg.split_id(msg.arbitration_id)
        data = bytes(msg.data)
        if len(data) != cg.FRAME_LENGTH:
            return Request("bad")
        what = self._REQUESTS[kind]
        try:
            if what == "command":
                return Request(what, tuple(self.codec.decode_command(msg.arbitration_id,
                                                                     data)[1]))
            if what == "exit":
                return Request(what, clear=data[0] == 1)
            if what == "zero" and data[0] != 1:
                return Request("bad")
            if what == "set_id":  # manual §4.1.7: new id in bits 23-16, data[0] = 1
                return Request(what, value=data2 >> 8) if data[0] == 1 else Request("bad")
            if what in ("param_read", "param_write"):
                p, value = cg.decode_param(data)
                return Request(what, param=p.name, value=value)
        except ValueError:
            return Request("bad")
        return Request(what)

    def reply(self, s: EmulatedServo, req: Request, mode_run: bool) -> can.Message:
        if req.kind == "set_id":
            f = cg.device_id_reply(s.servo_id, s.servo_id.to_bytes(8, "little"))
        elif req.kind == "param_read":
            f = cg.param_reply(s.servo_id, self.master_id, req.param,
                               self.param_value(s, req.param))
        else:
            faults = s.fault_bits | (cg.OVER_TEMPERATURE if s.tripped else 0)
            f = self.codec.encode_feedback(s.servo_id, self.master_id, s.raw, s.vel, s.torque,
                                           s.temperature, faults,
                                           cg.MODE_RUN if mode_run else cg.MODE_RESET)
        return can.Message(arbitration_id=f.arbitration_id, data=f.data, is_extended_id=True)

    def param_value(self, s: EmulatedServo, name: str) -> float:
        live = {"mechPos": s.raw, "mechVel": s.vel, "VBUS": 24.0, "run_mode": 0.0,
                "limit_torque": self.actuator.ranges.torque[1],
                "iqf": s.torque / ThermalModel.k_t}
        return s.params.get(name, live.get(name, 0.0))

    def garbage(self, s: EmulatedServo, rng: np.random.Generator) -> can.Message:
        n = int(rng.integers(0, 8))  # never the 8 bytes of a feedback frame
        payload = bytes(rng.integers(0, 256, size=n, dtype=np.uint8))
        return can.Message(arbitration_id=cg.make_id(cg.FEEDBACK, s.servo_id, self.master_id),
                           data=payload, is_extended_id=True)

    def fault_report(self, s: EmulatedServo, warning: bool) -> can.Message:
        # fault word bit 0: motor over-temperature; warning word bit 0: its warning
        f = cg.fault_report(s.servo_id, self.master_id, 1 if s.tripped else 0,
                            1 if warning else 0)
        return can.Message(arbitration_id=f.arbitration_id, data=f.data, is_extended_id=True)


#: Protocol name (``servos.protocol``) -> emulated family.
FAMILIES: dict[str, type[ServoFamily]] = {"mit": MitFamily, "cybergear": CyberGearFamily}


class EmulatedRobot:
    """The emulated servos of one robot, answering on python-can buses."""

    def __init__(
        self,
        servo_map: ServoMap,
        actuator: ActuatorModel,
        mounting: Calibration,
        dynamics: JointDynamics | None = None,
        interface: str = "virtual",
        channels: dict[str, str] | None = None,
        watchdog: float = 0.25,
        seed: int = 0,
        initial_pose: tuple[float, float, float] = (0.0, 0.6, 1.6),
        family: ServoFamily | None = None,
        thermal: ThermalModel | None = None,
    ) -> None:
        self.map = servo_map
        if family is not None:  # every servo of this one family
            self.families = {family.name: family}
            self.joint_family = [family] * len(servo_map.joints)
        else:
            self.families = {}
            for name in servo_map.protocols:
                if name not in FAMILIES:
                    raise ValueError(f"no emulated servo family for protocol {name!r} "
                                     f"(known: {', '.join(FAMILIES)})")
                ranges = (actuator.ranges_for(name) if hasattr(actuator, "ranges_for")
                          else actuator.ranges)
                self.families[name] = FAMILIES[name](replace(actuator, ranges=ranges),
                                                     servo_map.master_id)
            self.joint_family = [self.families[servo_map.protocol_of(j)]
                                 for j in range(len(servo_map.joints))]
        #: The family of a one-family robot (on a mixed robot: the first joint's).
        self.family = self.joint_family[0]
        self._channel_families = {
            ch: list(dict.fromkeys(self.joint_family[j] for j in range(len(servo_map.joints))
                                   if servo_map.joints[j][0] == ch))
            for ch in servo_map.channels}
        self.mounting = mounting
        self.dyn = dynamics or JointDynamics()
        self.thermal = thermal or ThermalModel()
        self.watchdog = watchdog
        self.interface = interface
        self.rng = np.random.default_rng(seed)
        # Unique virtual channel names, so that emulators in one process never meet.
        token = uuid.uuid4().hex[:8]
        self.channels = channels or {ch: f"ft-{ch}-{token}" for ch in servo_map.channels}
        self.servos = [EmulatedServo(sid, temperature=self.thermal.ambient)
                       for _, sid in servo_map.joints]
        self._by_key = {key: i for i, key in enumerate(servo_map.joints)}
        self._lock = threading.RLock()
        self._threads: list[threading.Thread] = []
        self._buses: dict[str, can.BusABC] = {}
        self._running = False
        self.rest_pose = np.tile(np.asarray(initial_pose, dtype=float), (4, 1))
        self.rest()

    # ------------------------------------------------------------ the world
    def rest(self) -> None:
        """The robot set down at rest on its four feet: every joint at the rest pose (legs
        folded, the four feet on one plane below the hips: the pose the runtime's pre-flight
        feet test expects before a run), limp."""
        self.set_model_angles(self.rest_pose)

    def set_model_angles(self, q: np.ndarray, legs: list[int] | None = None) -> None:
        """Place joints by hand (limp legs): model angles (4, 3); only ``legs`` if given."""
        raw = self.mounting.to_raw(np.asarray(q, dtype=float)).reshape(12)
        with self._lock:
            for i, (s, r) in enumerate(zip(self.servos, raw, strict=True)):
                if legs is None or i // 3 in legs:
                    s.phys = float(r) + s.zero
                    s.vel = 0.0

    def model_angles(self) -> np.ndarray:
        """Where the joints truly are, in model angles (4, 3)."""
        with self._lock:
            raw = np.array([s.raw for s in self.servos]).reshape(4, 3)
        return self.mounting.to_model(raw)

    def inject(self, joint: int, fault: str | None, delay: float = 0.0) -> None:
        """Give servo ``joint`` (0-11) a fault: dead, late (``delay`` s), stuck, garbage."""
        if fault not in (None, "dead", "late", "stuck", "garbage"):
            raise ValueError(f"unknown fault {fault!r}")
        with self._lock:
            self.servos[joint].fault = fault
            self.servos[joint].delay = delay

    def set_temperature(self, joint: int, temperature: float) -> None:
        """Set servo ``joint``'s winding temperature (°C), e.g. to test the trip; a servo of
        a protecting family trips at its next update if it is at or above the threshold."""
        with self._lock:
            self.servos[joint].temperature = float(temperature)

    def set_fault_bits(self, joint: int, bits: int) -> None:
        """Feedback fault bits servo ``joint`` reports from now on (0: none); a servo with
        any fault bit drops to reset mode and refuses to run (family-specific bits)."""
        with self._lock:
            s = self.servos[joint]
            s.fault_bits = int(bits)
            if bits:
                s.motor_mode = False

    def temperatures(self) -> list[float]:
        with self._lock:
            return [s.temperature for s in self.servos]

    def in_motor_mode(self) -> list[bool]:
        with self._lock:
            return [s.motor_mode for s in self.servos]

    # -------------------------------------------------------------- running
    def bus_channels(self) -> dict[str, str]:
        """Channel name -> the virtual channel the tool must open."""
        return dict(self.channels)

    def start(self) -> EmulatedRobot:
        # The servos answer from threads of this process: a shorter GIL switch interval
        # lets them answer within the bus timeout while the tool's thread runs Python.
        self._switch = sys.getswitchinterval()
        sys.setswitchinterval(min(self._switch, 0.0005))
        self._running = True
        self._clock_offset = time.perf_counter() - time.time()  # bus timestamps -> our clock
        for name in self.map.channels:
            bus = can.Bus(interface=self.interface, channel=self.channels[name])
            self._buses[name] = bus
            t = threading.Thread(target=self._serve, args=(name, bus), daemon=True,
                                 name=f"emulator-{name}")
            t.start()
            self._threads.append(t)
        return self

    def stop(self) -> None:
        self._running = False
        for t in self._threads:
            t.join(timeout=2.0)
        for bus in self._buses.values():
            bus.shutdown()
        if self._threads:
            sys.setswitchinterval(self._switch)
        self._threads, self._buses = [], {}

    def __enter__(self) -> EmulatedRobot:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _serve(self, channel: str, bus: can.BusABC) -> None:
        due: list[tuple[float, int, can.Message]] = []  # late replies
        seq = 0
        while self._running:
            # Short waits: on a virtual machine an idle vCPU can take tens of ms to
            # wake for a frame; waking every millisecond keeps the answers prompt.
            timeout = 0.001
            if due:
                timeout = max(0.0, min(timeout, due[0][0] - time.perf_counter()))
            msg = bus.recv(timeout)
            now = time.perf_counter()
            while due and due[0][0] <= now:
                bus.send(heapq.heappop(due)[2])
            if msg is None:
                continue
            # Take every frame already waiting, then answer them all: fewer hand-overs
            # between this thread and the tool's (they share one interpreter).
            batch = [msg]
            while (more := bus.recv(0.0)) is not None:
                batch.append(more)
            replies = []
            families = self._channel_families[channel]
            for m in batch:
                joint = None
                for fam in families:
                    sid = fam.target(m)
                    j = None if sid is None else self._by_key.get((channel, sid))
                    if j is not None and self.joint_family[j] is fam:
                        joint = j
                        break
                if joint is None:
                    continue  # not one of ours (or another servo's reply, or another family's)
                # The frame acts when it was sent (its bus timestamp), not when this
                # thread got round to it: a stalled emulator thread must not look
                # like a gap in the commands (and trip the watchdog).
                sent = min(now, m.timestamp + self._clock_offset)
                out = self._handle(channel, joint, m, sent)
                s = self.servos[joint]
                for reply in out:
                    if s.fault == "late" and s.delay > 0:
                        seq += 1
                        heapq.heappush(due, (now + s.delay, seq, reply))
                    else:
                        replies.append(reply)
            for reply in replies:
                bus.send(reply)

    # ------------------------------------------------------------ one servo
    def _handle(self, channel: str, joint: int, msg: can.Message, now: float
                ) -> list[can.Message]:
        """Act on one frame; the frames the servo sends back (none, its reply, and a fault
        report if a fault tripped)."""
        with self._lock:
            s = self.servos[joint]
            s.received += 1
            was_tripped = s.tripped
            family = self.joint_family[joint]
            self._integrate(s, now, family)
            req = family.decode(msg)
            s.frames[req.kind] = s.frames.get(req.kind, 0) + 1
            protecting = family.reports_faults
            if req.kind == "enter":
                if not (protecting and (s.tripped or s.fault_bits)):
                    s.motor_mode = True  # (a faulted servo refuses to run)
                s.last_cmd = now
            elif req.kind == "exit":
                s.motor_mode = False
                s.cmd = (0.0, 0.0, 0.0, 0.0, 0.0)
                if req.clear and s.tripped and s.temperature < self.thermal.warning:
                    s.tripped = False
            elif req.kind == "zero":
                s.zero = s.phys
            elif req.kind == "command":
                if s.params.get("run_mode", 0.0) == 0.0:  # operation-control mode only
                    s.cmd = req.cmd
                s.last_cmd = now
            elif req.kind == "param_write":
                s.params[req.param] = req.value
            elif req.kind == "set_id":
                new = int(req.value)
                if (channel, new) not in self._by_key:
                    del self._by_key[(channel, s.servo_id)]
                    s.servo_id = new
                    self._by_key[(channel, new)] = joint
            out: list[can.Message] = []
            if s.tripped and not was_tripped:
                report = family.fault_report(s, s.temperature >= self.thermal.warning)
                if report is not None:
                    out.append(report)
            if s.fault == "dead":
                return []
            if s.fault == "garbage":
                return [family.garbage(s, self.rng)]
            reply = family.reply(s, req, s.motor_mode)
            if reply is not None:
                out.insert(0, reply)
        return out

    def _integrate(self, s: EmulatedServo, now: float, family: ServoFamily) -> None:
        """Advance the joint from its last update to ``now`` (fixed steps) under its command.

        In motor mode with no command for ``watchdog`` seconds, the servo leaves motor
        mode (torque off) and stays out until told to enter it again."""
        if s.last_t is None:
            s.last_t = now
            return
        d = self.dyn
        h = d.step
        n = int((now - s.last_t) / h)
        if n <= 0:
            return  # (also a frame stamped before the last update)
        t0 = s.last_t
        s.last_t = t0 + n * h
        dt = n * h
        n = min(n, 4000)  # a long idle gap: 2 s of motion is plenty to settle
        if s.fault == "stuck":
            s.vel = 0.0
            self._heat(s, 0.0, dt, family)
            return
        self._heat(s, self._steps(s, t0, n) / n, dt, family)

    def _heat(self, s: EmulatedServo, tau_sq: float, dt: float, family: ServoFamily) -> None:
        """Winding temperature over ``dt`` s at mean squared torque ``tau_sq``; a servo of a
        protecting family trips at the threshold (reset mode: torque off)."""
        s.temperature = self.thermal.step(s.temperature, tau_sq, max(dt, 0.0))
        if family.reports_faults and s.temperature >= self.thermal.trip and not s.tripped:
            s.tripped = True
            s.motor_mode = False
            s.cmd = (0.0, 0.0, 0.0, 0.0, 0.0)

    def _steps(self, s: EmulatedServo, t0: float, n: int) -> float:
        """``n`` fixed steps of the joint from ``t0``; the sum of the squared torques."""
        d = self.dyn
        h = d.step
        tau_sq = 0.0
        p_des, v_des, kp, kd, t_ff = s.cmd
        limit = min(d.torque_limit, s.params.get("limit_torque", math.inf))  # CyberGear param
        for i in range(n):
            if not s.motor_mode and s.vel == 0.0:
                s.torque = 0.0
                break  # limp and at rest: nothing changes until something moves it
            if s.motor_mode and t0 + (i + 1) * h - s.last_cmd >= self.watchdog:
                s.motor_mode = False
                s.watchdog_trips += 1
            tau = 0.0
            if s.motor_mode:
                tau = kp * (p_des - (s.phys - s.zero)) + kd * (v_des - s.vel) + t_ff
                tau = min(max(tau, -limit), limit)
            s.torque = tau
            tau_sq += tau * tau
            if s.vel == 0.0 and abs(tau) <= d.coulomb:
                continue  # static friction holds it
            net = tau - d.viscous * s.vel - math.copysign(d.coulomb, s.vel if s.vel else tau)
            v_new = s.vel + h * net / d.inertia
            if s.vel != 0.0 and v_new * s.vel < 0.0 and abs(tau) <= d.coulomb:
                v_new = 0.0  # friction stops it; it does not reverse it
            s.vel = min(max(v_new, -d.speed_limit), d.speed_limit)
            s.phys += h * s.vel
        return tau_sq
