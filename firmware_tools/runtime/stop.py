"""The safe stop, once: what the runtime and ``servos jog`` both end in.

Damping (kp = 0, a small kd on the servos in motor mode) for ``damping_time``, so a
leg under load sinks slowly instead of dropping; then exit motor mode on all 12
servos, the ones that did not acknowledge told again until ``exit_deadline`` (a send
error is one more retry, never a traceback). Optionally the transport then listens
``quiet_time`` with nothing sent, to catch a servo whose replies were late all along.

Kept in one place so the two callers cannot drift apart: a fix to the stop (its
retries, its bounds) is a fix to both. The callers decide what to record and how to
word the summary; this module only drives the servos and says what happened.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from firmware_tools.runtime.settings import RuntimeSettings
from firmware_tools.servos.base import CycleResult, Servos

#: Called with each reply set of the stop (None where the bus raised) and the phase,
#: ``"damping"`` or ``"exit"``: where a caller records the stop's motion.
OnReply = Callable[[CycleResult | None, str], None]


@dataclass
class StopResult:
    """What a safe stop leaves for the summary."""

    unacknowledged: list[int] = field(default_factory=list)  # still silent at exit_deadline
    late: list[int] = field(default_factory=list)  # kept replying with nothing sent
    error: str | None = None  # the last send error seen (the transport's own if it keeps one)
    tries: np.ndarray = field(default_factory=lambda: np.zeros(12, dtype=int))


def _quietly(fn: Callable[..., None] | None, *args: object) -> None:
    """A caller's hook (recording, events): it must never cut the stop short."""
    if fn is None:
        return
    try:
        fn(*args)
    except Exception:  # noqa: BLE001, S110 - the servos' stop comes before any log
        pass


def damp(servos: Servos, hold: np.ndarray, kd: np.ndarray | float, ticks: int, period: float,
         clock: Callable[[], float] = time.perf_counter, realtime: bool = True,
         window: float | None = None, on_reply: OnReply | None = None) -> None:
    """``ticks`` commands of kp = 0 and ``kd`` at ``hold`` (raw servo units, 12), one per
    ``period``. Never raises for the bus: whatever it says, damping goes on. ``window``:
    how long each tick waits for replies (None: the transport's own reply timeout; on
    simulated time, ``realtime`` False, always that)."""
    deadline = clock()
    for _ in range(ticks):
        res: CycleResult | None
        try:
            if window is None:
                res = servos.cycle(hold, 0.0, 0.0, kd, 0.0)
            else:
                servos.send(hold, 0.0, 0.0, kd, 0.0)
                res = servos.collect(time.perf_counter() + window if realtime else None)
        except Exception:  # noqa: BLE001 - keep damping whatever the bus says
            res = None
        _quietly(on_reply, res, "damping")
        deadline += period
        while realtime and (left := deadline - clock()) > 0:
            time.sleep(min(left, 0.002))


def exit_motor_mode(servos: Servos, settings: RuntimeSettings,
                    clock: Callable[[], float] = time.perf_counter, realtime: bool = True,
                    listen: bool = True, on_reply: OnReply | None = None) -> StopResult:
    """Exit motor mode on all 12, retrying the silent ones until ``exit_deadline`` (at
    least three tries, bounded even on a clock that does not move); then, with
    ``listen``, listen ``quiet_time`` for late replies on a transport that counts them."""
    s = settings
    out = StopResult()
    pending = list(range(12))
    strays = servos.stray
    strays0 = None if strays is None else np.array(strays, dtype=int)
    end = clock() + s.exit_deadline
    for attempt in range(100_000):
        out.tries[pending] += 1
        try:
            res = servos.exit_motor_mode(pending)
            pending = [j for j in pending if j in res.missing]
            _quietly(on_reply, res, "exit")
        except Exception as exc:  # noqa: BLE001 - retried until the deadline
            out.error = f"{type(exc).__name__}: {exc}"
        if not pending or (clock() >= end and attempt >= 2):
            break
        if realtime:
            time.sleep(s.exit_retry)
    out.unacknowledged = pending
    if listen and strays0 is not None:
        try:
            heard = servos.listen(s.quiet_time)
            if heard is not None:
                extra = np.asarray(heard, dtype=int) - strays0
                # A retried exit's first ack may come late; beyond that, replies heard
                # with nothing sent were answers to commands long gone: a late servo. A
                # servo 20 ms late at 200 Hz has 4 replies in flight; a host that stalled
                # the emulated servos' threads can leave 2 late, so 3 is the bar.
                extra = extra - np.maximum(out.tries - 1, 0)
                out.late = [int(j) for j in np.flatnonzero(extra >= 3)]
        except Exception as exc:  # noqa: BLE001 - the exits went out; report it
            out.error = out.error or f"{type(exc).__name__}: {exc}"
    out.error = servos.last_send_error or out.error
    return out


def safe_stop(servos: Servos, settings: RuntimeSettings, hold: np.ndarray | None,
              kd: np.ndarray | float, clock: Callable[[], float] = time.perf_counter,
              realtime: bool = True, window: float | None = None, listen: bool = True,
              on_reply: OnReply | None = None,
              say: Callable[[str], None] | None = None,
              on_result: Callable[[StopResult], None] | None = None) -> StopResult:
    """The safe stop: :func:`damp` at ``hold`` for ``damping_time`` (skipped when
    ``hold`` is None: nothing is in motor mode), then :func:`exit_motor_mode`, which
    runs whatever happened in the damping (a Ctrl-C in it included). ``say`` hears what
    is about to happen (the runtime's events); ``on_result`` gets the result even when
    an interrupt in the damping then goes on up (so the summary still names the servos
    not told)."""
    try:
        if hold is not None:
            n = settings.ticks(settings.damping_time)
            _quietly(say, f"damping: kp 0, kd {float(np.max(kd)):g} for {n} ticks, then exit "
                     "motor mode")
            damp(servos, hold, kd, n, 1.0 / settings.rate, clock, realtime, window, on_reply)
    finally:
        _quietly(say, f"exit motor mode on all 12 servos (retried for up to "
                 f"{settings.exit_deadline:g} s)")
        result = exit_motor_mode(servos, settings, clock, realtime, listen, on_reply)
        if on_result is not None:
            on_result(result)
    return result
