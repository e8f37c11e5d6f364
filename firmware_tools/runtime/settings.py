"""The runtime's settings: loop rate, how long to run, and the supervisor's bounds."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class RuntimeSettings:
    rate: float = 200.0  # Hz
    cycles: int | None = None  # stop after this many gait cycles ...
    duration: float | None = None  # ... or this many seconds of gait
    reach_tol: float = 0.05  # rad: feedback this close to a waypoint counts as reached
    start_speed: float = 1.0  # rad/s, the move to the start pose
    settle_time: float = 0.2  # s held at the start pose, and four feet down at the end
    missed_ticks: int = 20  # a servo missing this many replies in a row is a fault
    track_tol: float = 0.25  # rad: tracking error above this ...
    track_time: float = 0.1  # s: ... for this long is a fault
    overrun_streak: int = 20  # this many overruns in a row is a fault
    reach_timeout: float = 1.0  # s a leg may wait for its servos to reach a waypoint
    damping_time: float = 0.3  # s of damping in the safe stop
    stop_timeout: float = 3.0  # s allowed to get four feet down in a controlled stop
    livelock_factor: float = 3.0  # a group grounded this many nominal stances is a fault
    exit_deadline: float = 1.0  # s the safe stop keeps retrying exit motor mode (send errors)
    exit_retry: float = 0.01  # s between those retries
    quiet_time: float = 0.05  # s listened to after the exits: a reply then was a late one
    late_gap: int = 3  # replies missed in a row, then resumed: they may be this many late

    def ticks(self, seconds: float) -> int:
        """A duration as a whole number of ticks at this rate (at least 1)."""
        return max(1, round(seconds * self.rate))
