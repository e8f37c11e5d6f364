"""The safety supervisor: tick-counted checks on what the servos report.

Every bound counts ticks, never wall-clock time, so a process stalled by its host
does not look like a stalled joint, and the supervisor can be driven tick by tick
in a unit test. A failed check raises :class:`SafetyFault`; the loop turns any
fault into the safe stop.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from firmware_tools import JOINTS, LEGS
from firmware_tools.model.phases import REPORT_GROUPS, Phases
from firmware_tools.runtime.settings import RuntimeSettings
from firmware_tools.runtime.summary import ServoWarning


class SafetyFault(Exception):
    """Something that must end the run in the safe stop; the message is the reason."""


class PreflightError(Exception):
    """The robot is not ready to run (a servo does not answer); nothing was moved."""


class Supervisor:
    """Missed replies, tracking error, reach timeout and overrun streaks, counted in ticks."""

    def __init__(self, settings: RuntimeSettings, describe: Callable[[int], str]) -> None:
        self.s = settings
        self.describe = describe  # joint index -> "FL q1 (id 1 on can0)"
        self.missed = np.zeros(12, dtype=int)
        self.track_bad = 0
        self.waiting = np.zeros(4, dtype=int)
        self.overrun_run = 0
        self.max_tracking_error = 0.0
        self.warnings: list[str] = []
        self._suspect = np.zeros(12, dtype=bool)
        self._track_ticks = settings.ticks(settings.track_time)
        self._reach_ticks = settings.ticks(settings.reach_timeout)

    def replies(self, got: np.ndarray) -> None:
        """``got`` (12,): which servos replied this tick. A servo missing
        ``missed_ticks`` replies in a row is a fault."""
        resumed = got & (self.missed >= self.s.late_gap) & ~self._suspect
        for j in np.flatnonzero(resumed):
            # MIT replies carry no sequence number: a servo that falls silent for n ticks
            # and then answers every tick may be answering n ticks late (its replies are
            # old feedback) or may have lost n replies. Which, only the end of the run can
            # tell (the runtime listens for late replies after the exits); say so now.
            self._suspect[j] = True
            n = int(self.missed[j])
            self.warnings.append(ServoWarning(
                f"{self.describe(int(j))} answered again after {n} missing replies: its "
                f"replies may be up to {n} periods late",
                what="answered again after missing replies",
                detail=f"{LEGS[j // 3]} {JOINTS[j % 3]} after {n}",
                tail="their replies may be up to {rank:g} periods late", rank=n,
                joint=int(j)))
        self.missed = np.where(got, 0, self.missed + 1)
        worst = int(np.argmax(self.missed))
        if self.missed[worst] >= self.s.missed_ticks:
            raise SafetyFault(f"servo {self.describe(worst)} missed "
                              f"{self.missed[worst]} replies in a row")

    def tracking(self, feedback: np.ndarray, ref: np.ndarray, fresh: np.ndarray) -> None:
        """Tracking error above ``track_tol`` for ``track_time`` is a fault. Only joints
        that replied this tick (``fresh``, (4, 3)) count: a missing reply is the
        missed-reply check's business."""
        err = np.where(fresh, np.abs(feedback - ref), 0.0)
        worst = float(err.max())
        self.max_tracking_error = max(self.max_tracking_error, worst)
        self.track_bad = self.track_bad + 1 if worst > self.s.track_tol else 0
        if self.track_bad >= self._track_ticks:
            leg, j = (int(v) for v in np.unravel_index(np.argmax(err), (4, 3)))
            raise SafetyFault(f"tracking error of {LEGS[leg]} {JOINTS[j]} above "
                              f"{self.s.track_tol} rad for {self.s.track_time} s")

    def reach(self, ref_on_target: np.ndarray, at_target: np.ndarray, feedback: np.ndarray,
              target: np.ndarray) -> None:
        """A leg whose reference sits on its waypoint but whose servos do not get there
        within ``reach_timeout`` is a fault: a stuck or blocked joint."""
        waiting = ref_on_target & ~at_target
        self.waiting = np.where(waiting, self.waiting + 1, 0)
        late = self.waiting >= self._reach_ticks
        if late.any():
            leg = int(np.argmax(late))
            j = int(np.argmax(np.abs(feedback[leg] - target[leg])))
            raise SafetyFault(
                f"tracking error: {LEGS[leg]} did not reach its waypoint within "
                f"{self.s.reach_timeout:g} s ({JOINTS[j]} off by "
                f"{abs(feedback[leg, j] - target[leg, j]):.3f} rad)")

    def overrun(self, late: bool) -> None:
        """An unbroken streak of ``overrun_streak`` overruns is a fault."""
        self.overrun_run = self.overrun_run + 1 if late else 0
        if self.overrun_run >= self.s.overrun_streak:
            raise SafetyFault(f"{self.overrun_run} overruns in a row at {self.s.rate:g} Hz")


def nominal_stance_ticks(stance_steps: int, dt: float, rate: float) -> int:
    """A group's longest stance in the model (``stance_steps`` steps of ``dt``) in ticks."""
    return max(1, round(stance_steps * dt * rate))


def livelock_message(phases: Phases, g: int, held_ticks: int, rate: float,
                     watch: LivelockWatch) -> str:
    """The livelock fault's words (the runtime's and the fast physics' alike)."""
    return (f"livelock: group {phases.label(g)} ({phases.names(g)}) held grounded for "
            f"{held_ticks / rate:.2f} s, more than {watch.factor:g} times the "
            f"gait's nominal stance ({watch.limit / watch.factor / rate:.3f} s): the other "
            f"{'group is' if phases.n_groups == 2 else 'groups are'} not letting it lift off")


class LivelockWatch:
    """Ends a run whose group (of the gait's phase structure) stays grounded and ready to
    lift off (its legs on their waypoints) for more than ``factor`` times the gait's
    nominal stance: under the report's rule (SPEC §5) a group can be held down for ever
    while the other group's legs trot alone. Legs waiting for their own servos are the
    reach timeout's business: while any leg waits, the watch pauses (a stuck joint in the
    other group holds this one down too, and must be reported as what it is). Counted in
    ticks."""

    def __init__(self, stance_ticks: int, factor: float = 3.0,
                 phases: Phases | None = None) -> None:
        """``phases``: the gait's groups (None: the report's two diagonal groups)."""
        self.limit = max(1, round(factor * stance_ticks))
        self.factor = factor
        self.phases = phases if phases is not None else Phases(REPORT_GROUPS, (0, 0))
        self.held_for = np.zeros(self.phases.n_groups, dtype=int)

    def tick(self, grounded: np.ndarray, ready: np.ndarray, rate: float,
             waiting: np.ndarray | None = None) -> None:
        """``grounded`` (4,) after this tick's touch-downs, ``ready`` (4,) legs on their
        waypoints (reference and servos), ``waiting`` (4,) legs whose reference is on its
        waypoint but whose servos are not yet."""
        if waiting is not None and bool(np.any(waiting)):
            return
        group = self.phases.group_of
        for g in range(self.phases.n_groups):
            legs = group == g
            held = bool(np.all(grounded[legs]) and np.all(ready[legs]))
            self.held_for[g] = self.held_for[g] + 1 if held else 0
            if self.held_for[g] > self.limit:
                raise SafetyFault(livelock_message(self.phases, g, int(self.held_for[g]),
                                                   rate, self))


class ServoHealth:
    """What the servos say of themselves, where their protocol carries it: any reported
    fault ends the run in the safe stop; a winding temperature above ``warn_temperature``
    is a warning (once per servo). Tracks the hottest servo for the live line."""

    def __init__(self, describe: Callable[[int], str],
                 describe_faults: Callable[..., list[str]], warn_temperature: float) -> None:
        """``describe_faults(bits, joint=j)``: the names of joint ``j``'s fault bits (on a
        mixed robot the same bits mean different things in each protocol)."""
        self.describe = describe
        self.describe_faults = describe_faults
        self.warn_temperature = warn_temperature
        self.warned: set[int] = set()
        self.hottest: tuple[int, float] | None = None  # (joint, °C)

    def check(self, temperature: np.ndarray | None, faults: np.ndarray | None,
              warn: Callable[[str], None]) -> None:
        if faults is not None and np.any(faults):
            j = int(np.flatnonzero(faults)[0])
            names = (self.describe_faults(int(faults[j]), joint=j)
                     or [f"fault bits 0x{int(faults[j]):x}"])
            raise SafetyFault(f"servo {self.describe(j)} reports {', '.join(names)}")
        if temperature is None or not np.any(np.isfinite(temperature)):
            return
        j = int(np.nanargmax(temperature))
        self.hottest = (j, float(temperature[j]))
        for k in np.flatnonzero(temperature > self.warn_temperature):
            if int(k) not in self.warned:
                self.warned.add(int(k))
                t = float(temperature[k])
                warn(ServoWarning(
                    f"servo {self.describe(int(k))} at {t:.0f} °C, above "
                    f"{self.warn_temperature:g} °C",
                    what=f"servos above {self.warn_temperature:g} °C",
                    detail=f"{LEGS[k // 3]} {JOINTS[k % 3]} {t:.0f} °C",
                    tail="the hottest at {rank:.0f} °C", rank=t, joint=int(k)))
