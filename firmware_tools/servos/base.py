"""What the runtime and the tools drive: 12 servos that take one command each and reply.

Transport-neutral: nothing here knows CAN, a protocol or MuJoCo. A transport (the
CAN one in :mod:`~firmware_tools.servos.canbus`, MuJoCo in
:mod:`~firmware_tools.physics.bus`, the ideal one in ``hil/``) gives :meth:`Servos.send`,
:meth:`Servos.collect` and the mode frames, and reports the rates it can carry.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from firmware_tools.io.errors import UserError
from firmware_tools.model.hardware import ServoMap


class SetpointError(ValueError):
    """A setpoint the transport cannot carry (outside what its frames encode); names the value."""


class RateError(UserError):
    """A loop rate the transport cannot carry; says why and what to do."""


@dataclass
class CycleResult:
    """Raw servo readings of one cycle, per joint (order FL q1 ... RR q3); NaN where missing."""

    position: np.ndarray
    velocity: np.ndarray
    torque: np.ndarray
    missing: list[int] = field(default_factory=list)  # joint indices with no reply
    elapsed: float = 0.0
    temperature: np.ndarray | None = None  # °C per joint (NaN: not carried by the protocol)
    faults: np.ndarray | None = None  # fault bits per joint (0: none; protocol-specific)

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


class Servos(ABC):
    """12 servos: :meth:`send` one command to each, :meth:`collect` the replies (a cycle is
    always send then collect); mode changes; and the rates the transport can carry."""

    map: ServoMap
    #: Per-joint count of replies that came outside their cycle (late or duplicate), on a
    #: transport that can tell; None where it cannot (the safe stop then skips the
    #: late-reply check).
    stray: np.ndarray | None = None
    #: The last error a frame send raised, on a transport that keeps it (for the summary
    #: of an exit that was not acknowledged).
    last_send_error: str | None = None

    @abstractmethod
    def send(self, position: Iterable[float], velocity: Iterable[float] | float = 0.0,
             kp: Iterable[float] | float = 0.0, kd: Iterable[float] | float = 0.0,
             torque: Iterable[float] | float = 0.0) -> None:
        """One command to each of the 12 servos (raw servo units); raises
        :class:`SetpointError` (sending nothing) when one cannot be encoded."""

    @abstractmethod
    def collect(self, deadline: float | None = None) -> CycleResult:
        """The replies to the last :meth:`send`."""

    @abstractmethod
    def read_positions(self) -> CycleResult: ...

    @abstractmethod
    def enter_motor_mode(self, joints: Iterable[int] = range(12)) -> CycleResult: ...

    @abstractmethod
    def exit_motor_mode(self, joints: Iterable[int] = range(12)) -> CycleResult: ...

    def check_rate(self, rate: float) -> None:  # noqa: B027 - by default any rate goes
        """Raise :class:`RateError` when this transport cannot carry ``rate`` cycles/s."""

    def cycle(self, position: Iterable[float], velocity: Iterable[float] | float = 0.0,
              kp: Iterable[float] | float = 0.0, kd: Iterable[float] | float = 0.0,
              torque: Iterable[float] | float = 0.0) -> CycleResult:
        """One command to each of the 12 servos (raw servo units), and their replies."""
        self.send(position, velocity, kp, kd, torque)
        return self.collect()

    def describe_faults(self, faults: int, joint: int | None = None) -> list[str]:
        """Names of the fault bits a servo reported (none by default); ``joint``: whose, on
        a transport whose joints speak different protocols (their bits differ)."""
        return []

    def listen(self, duration: float) -> np.ndarray | None:
        """Take in replies for ``duration`` s with nothing sent and return :attr:`stray`
        (after the exits, a servo still answering was answering late all along). By
        default the transport cannot tell: None, at once."""
        return None

    def describe_missing(self, missing: Iterable[int]) -> str:
        return ", ".join(self.map.describe(j) for j in missing)

    def close(self) -> None:  # noqa: B027 - by default nothing to release
        """Release the transport."""


def read_answering(servos: Servos, retries: int = 3) -> CycleResult:
    """A torque-off read of every servo, asked again (up to ``retries`` times, spaced 5,
    15, 45 ms) while some did not answer: a frame lost to a busy host is not a dead servo.
    The result still lists the servos that never answered."""
    import time

    res = servos.read_positions()
    for attempt in range(retries):
        if not res.missing:
            break
        time.sleep(0.005 * 3**attempt)
        res = servos.read_positions()
    return res
