"""A servo protocol on CAN: pure frame building and parsing, no I/O (the moteus style).

The CAN transport (:mod:`~firmware_tools.servos.canbus`) speaks any protocol through
this interface; a new servo family is one module with a :class:`ServoProtocol`
subclass and one row in :data:`firmware_tools.servos.factory.PROTOCOLS`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

from firmware_tools.model.hardware import ActuatorRanges
from firmware_tools.servos.base import SetpointError


class CodecRangeError(SetpointError):
    """A value outside the range the actuator model can encode (every protocol's codec)."""


class Command(NamedTuple):
    """A position / velocity / gains / feed-forward command as a servo reads it."""

    position: float
    velocity: float
    kp: float
    kd: float
    torque: float


@dataclass(frozen=True)
class Frame:
    """One CAN data frame to send."""

    arbitration_id: int
    data: bytes
    extended: bool = False


@dataclass(frozen=True)
class ServoReply:
    """What a servo reported (raw servo units); temperature and faults where carried."""

    servo_id: int
    position: float
    velocity: float
    torque: float
    temperature: float = math.nan  # °C
    faults: int = 0  # protocol-specific fault bits (0: none)


# What a received frame is, for the transport's counters.
REPLY, UNKNOWN, MALFORMED = "reply", "unknown", "malformed"


class ServoProtocol(ABC):
    """Frames of one servo family for one actuator model (its encodable ranges)."""

    name: ClassVar[str] = ""
    extended_ids: ClassVar[bool] = False

    def __init__(self, ranges: ActuatorRanges, master_id: int) -> None:
        self.ranges = ranges
        self.master_id = master_id

    @abstractmethod
    def command(self, servo_id: int, position: float, velocity: float, kp: float, kd: float,
                torque: float) -> Frame:
        """A position / velocity / gains / feed-forward command; raises
        :class:`~firmware_tools.servos.base.SetpointError` for a value it cannot encode."""

    @abstractmethod
    def enter(self, servo_id: int) -> Frame:
        """Enable the servo (motor mode on)."""

    @abstractmethod
    def exit(self, servo_id: int) -> Frame:
        """Disable the servo (motor mode off: torque off)."""

    @abstractmethod
    def zero(self, servo_id: int) -> Frame:
        """Make the present position the servo's zero."""

    @abstractmethod
    def parse(self, arbitration_id: int, data: bytes, extended: bool
              ) -> tuple[str, ServoReply | None]:
        """``(REPLY, reply)``, ``(UNKNOWN, None)`` for a frame not of this protocol or not for
        us, or ``(MALFORMED, None)`` for one of ours that cannot be read."""

    @abstractmethod
    def bits_per_servo(self) -> int:
        """Worst-case bits on the wire of one command and its reply (bus load)."""

    def describe_faults(self, faults: int) -> list[str]:
        """Names of the fault bits set in ``faults`` (none by default)."""
        return []

    #: The servo ids :meth:`set_id` can give; empty when it cannot.
    settable_ids: ClassVar[range] = range(0)

    def set_id_refusal(self) -> str | None:
        """Why this protocol cannot set a servo's CAN id over the bus (what to do instead),
        or None when :meth:`set_id` can."""
        return f"the {self.name} protocol has no frame that sets a servo's CAN id"

    def set_id(self, servo_id: int, new_id: int) -> Frame:
        """The frame that gives servo ``servo_id`` the CAN id ``new_id``; raises
        :class:`ValueError` (with :meth:`set_id_refusal`'s words) when the protocol has none."""
        raise ValueError(self.set_id_refusal())

    def id_answer(self, arbitration_id: int, data: bytes, extended: bool) -> int | None:
        """The id a servo announces in its answer to :meth:`set_id`, or None for any other
        frame."""
        return None
