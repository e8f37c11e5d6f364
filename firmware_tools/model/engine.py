"""The gait engine: SPEC §5's synchronisation state machine, written once.

It knows only waypoint indices and support flags, never joint values: the
simulator feeds it ideal motors, the runtime feeds it servo feedback, and the
batched evaluator compiles these same functions with numba. So what was
optimised is what the robot does.

State per leg: target index ``k``, ``grounded``, ``advances``; and the group on turn
(the sequence rule). The phase structure (which legs lift off together, in which
order, from which start) is data: model/phases.py, passed to the compiled functions
as one small int64 array. The functions below work in place on small numpy arrays and
use only what numba compiles; :class:`GaitEngine` wraps them with events for the
simulator and runtime.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from firmware_tools import LEGS
from firmware_tools.model.jit import jitable
from firmware_tools.model.phases import (
    PH_GROUP,
    PH_GROUPS,
    SYNC_CODES,
    SYNC_PAIR,
    SYNC_REPORT,
    SYNC_SEQUENCE,
    Phases,
    default_phases,
    phase_start,
)

# What a leg did in steps 1-2 of a tick.
STAYED, ADVANCED, LIFTED_OFF = 0, 1, 2

#: Lift-off rules (SPEC §5; their names and codes live with the phase structure,
#: model/phases.py, and are re-exported here): ``pair``, a group's legs leave the ground
#: together; ``sequence``, the same and the groups in their stated order; ``report``, the
#: report's per-leg rule (each leg on its own, the other groups grounded), kept to
#: reproduce the report's figures.
__all__ = ["ADVANCED", "LIFTED_OFF", "STAYED", "SYNC_CODES", "SYNC_PAIR", "SYNC_REPORT",
           "SYNC_SEQUENCE", "EngineEvent", "GaitEngine", "engine_advance", "engine_complete",
           "engine_start", "engine_touch_down"]


@jitable
def engine_start(ph: np.ndarray, k: np.ndarray, grounded: np.ndarray, advances: np.ndarray,
                 turn: np.ndarray) -> None:
    """Start state (model/phases.py): each group at its start waypoint, all grounded."""
    phase_start(ph, k, grounded, advances, turn)


@jitable
def engine_advance(rp: np.ndarray, ph: np.ndarray, k: np.ndarray, grounded: np.ndarray,
                   advances: np.ndarray, reached: np.ndarray, went: np.ndarray, sync: int,
                   turn: np.ndarray, hold: bool) -> None:
    """Steps 1-2 of SPEC §5, in place; ``went[leg]`` tells STAYED, ADVANCED or LIFTED_OFF.

    A leg that reached its target moves on to the next waypoint; a lift-off
    (``rp[i]`` and not ``rp[j]``) waits until every leg outside its group is grounded;
    under the pair and sequence rules, until every other leg of its group has also
    reached that same lift-off waypoint, so they leave the ground together. Under the
    sequence rule (the crawls'), the legs also move in beats: a leg moves on only when all
    four have reached their targets; and a lift-off waits for its group's turn
    (``turn[0]``, passed to the next group in the stated order at each lift-off). All of
    it on the snapshot taken before any leg moves. ``hold``: a controlled stop (the caller
    holds the grounded legs by not counting them as reached), which lifts the beat so that
    a swinging leg can land.
    """
    n = rp.shape[0]
    k0 = (k[0], k[1], k[2], k[3])  # the snapshot (no allocation): targets, ...
    g0 = (grounded[0], grounded[1], grounded[2], grounded[3])  # ... and support
    if sync == SYNC_SEQUENCE and not hold:
        for leg in range(4):
            if not reached[leg]:  # the beat is not over: nobody moves on
                for other in range(4):
                    went[other] = STAYED
                return
    lifted = -1
    for leg in range(4):
        went[leg] = STAYED
        if not reached[leg]:
            continue
        i = k0[leg]
        j = (i + 1) % n
        if rp[i] and not rp[j]:
            g = ph[PH_GROUP + leg]
            others_ok = True
            for other in range(4):
                if ph[PH_GROUP + other] != g and not g0[other]:
                    others_ok = False
            if not others_ok:
                continue
            if sync == SYNC_SEQUENCE and g != turn[0]:
                continue
            if sync != SYNC_REPORT:
                together = True
                for mate in range(4):
                    if mate != leg and ph[PH_GROUP + mate] == g and \
                            not (reached[mate] and k0[mate] == i and g0[mate]):
                        together = False
                if not together:
                    continue
            grounded[leg] = False
            went[leg] = LIFTED_OFF
            lifted = g
        else:
            went[leg] = ADVANCED
        k[leg] = j
        advances[leg] += 1
    if lifted >= 0:
        turn[0] = (lifted + 1) % ph[PH_GROUPS]


@jitable
def engine_touch_down(rp: np.ndarray, k: np.ndarray, grounded: np.ndarray, reached: np.ndarray,
                      touched: np.ndarray) -> None:
    """Step 4 of SPEC §5, in place: a swinging leg that reached a touch-down waypoint lands."""
    n = rp.shape[0]
    for leg in range(4):
        touched[leg] = False
        if not grounded[leg] and reached[leg]:
            i = k[leg]
            if rp[i] and not rp[(i - 1) % n]:
                grounded[leg] = True
                touched[leg] = True


@jitable
def engine_complete(advances: np.ndarray, n: int) -> bool:
    """Step 6: every leg has run its whole trajectory once."""
    for leg in range(4):
        if advances[leg] < n:
            return False
    return True


@dataclass(frozen=True)
class EngineEvent:
    """Something the engine did: a leg advanced, lifted off or touched down, or the cycle ended."""

    kind: str  # "advance" | "lift-off" | "touch-down" | "cycle"
    leg: int  # -1 for "cycle"
    waypoint: int  # the leg's new target index (-1 for "cycle")

    def describe(self) -> str:
        if self.kind == "cycle":
            return "cycle complete"
        return f"{LEGS[self.leg]} {self.kind} -> waypoint {self.waypoint}"


class GaitEngine:
    """SPEC §5 for one robot: :meth:`advance` before the motors step, :meth:`touch_down` after."""

    def __init__(self, rp: tuple[bool, ...] | np.ndarray, sync: str,
                 phases: Phases | None = None) -> None:
        """``phases``: the gait's phase structure (model/phases.py); None, the report's
        two diagonal groups."""
        if sync not in SYNC_CODES:
            raise ValueError(f"unknown lift-off rule {sync!r} (expected one of "
                             f"{', '.join(SYNC_CODES)})")
        self.sync = sync
        self._sync = SYNC_CODES[sync]
        self.rp = np.array(rp, dtype=np.bool_)
        self.K = int(self.rp.shape[0])
        rp_t = tuple(bool(v) for v in self.rp)
        self.phases = phases if phases is not None else default_phases(rp_t)
        self.ph = self.phases.packed(rp_t)
        self.k = np.zeros(4, dtype=np.int64)
        self.grounded = np.zeros(4, dtype=np.bool_)
        self.advances = np.zeros(4, dtype=np.int64)
        self.turn = np.zeros(1, dtype=np.int64)
        self._went = np.zeros(4, dtype=np.int64)
        self._touched = np.zeros(4, dtype=np.bool_)
        self._cycles_reported = 0
        engine_start(self.ph, self.k, self.grounded, self.advances, self.turn)

    @classmethod
    def for_gait(cls, gait: Any) -> GaitEngine:
        """The engine of a :class:`~firmware_tools.model.gait.GaitTable`: its support flags,
        lift-off rule and phase structure."""
        return cls(gait.rp, gait.sync, gait.phases)

    def advance(self, reached: np.ndarray, hold: bool = False) -> list[EngineEvent]:
        """Steps 1-2: legs that reached their target move on (lift-offs gated; ``hold``:
        a controlled stop, see :func:`engine_advance`)."""
        engine_advance(self.rp, self.ph, self.k, self.grounded, self.advances,
                       np.asarray(reached, dtype=np.bool_), self._went, self._sync, self.turn,
                       hold)
        events = []
        for leg in range(4):
            if self._went[leg] == LIFTED_OFF:
                events.append(EngineEvent("lift-off", leg, int(self.k[leg])))
            elif self._went[leg] == ADVANCED:
                events.append(EngineEvent("advance", leg, int(self.k[leg])))
        return events

    def moved(self) -> np.ndarray:
        """Legs whose target changed in the last :meth:`advance` (bool, (4,))."""
        return self._went != STAYED

    def touch_down(self, reached: np.ndarray) -> list[EngineEvent]:
        """Step 4, and a "cycle" event each time every leg has run its trajectory once more."""
        engine_touch_down(self.rp, self.k, self.grounded,
                          np.asarray(reached, dtype=np.bool_), self._touched)
        events = [EngineEvent("touch-down", leg, int(self.k[leg]))
                  for leg in range(4) if self._touched[leg]]
        if self.cycles > self._cycles_reported:
            self._cycles_reported = self.cycles
            events.append(EngineEvent("cycle", -1, -1))
        return events

    @property
    def complete(self) -> bool:
        """Step 6: the first cycle is complete (every leg advanced at least K times)."""
        return engine_complete(self.advances, self.K)

    @property
    def cycles(self) -> int:
        """Whole cycles completed by every leg."""
        return int(self.advances.min()) // self.K

    def all_grounded(self) -> bool:
        return bool(self.grounded.all())

    def start_indices(self) -> np.ndarray:
        """Each leg's starting waypoint index, (4,)."""
        return self.phases.start_k

    @property
    def group_of(self) -> np.ndarray:
        """Leg -> group index, (4,)."""
        return self.phases.group_of

    def in_air(self) -> list[int]:
        """The groups with a leg in the air now (for recordings)."""
        return sorted({int(g) for g, down in zip(self.group_of, self.grounded, strict=True)
                       if not down})
