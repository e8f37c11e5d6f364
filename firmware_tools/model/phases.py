"""The phase structure of a gait (SPEC §4-§5): which legs lift off together, in which
order, and where each starts. The one place it lives.

A gait names an ordered list of leg *groups* and, per group, the waypoint its legs start
at. The report's trot is two diagonal groups, ``[[FL, RR], [FR, RL]]``, group A starting
at the first support waypoint ``s0`` and group B (dephased) at the last, ``s1``: that is
the default, so a file that says nothing of phases reads and runs as it always did. A
crawl is four groups of one leg (``[[RL], [FL], [RR], [FR]]``, the lateral sequence),
each starting a quarter of a cycle after the next.

The lift-off rules (SPEC §5; the engine in :mod:`firmware_tools.model.engine` applies
them) are data too: ``report`` (each leg on its own, every leg outside its group grounded),
``pair`` (a group's legs leave together, every leg outside it grounded) and ``sequence``
(``pair``, and the groups in their stated order: the rule of the crawls, where a leg out
of turn would swing over the wrong support triangle).

The compiled kernels get the structure as one small int64 array (:meth:`Phases.packed`,
layout ``PH_*``), so a new structure changes no kernel signature.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from firmware_tools import LEGS
from firmware_tools.model.jit import jitable

#: Lift-off rules, by name and by the code the compiled engine takes. A gait file without
#: ``sync`` was made under the report's rule, the only one there was.
SYNC_REPORT, SYNC_PAIR, SYNC_SEQUENCE = 0, 1, 2
SYNC_CODES: dict[str, int] = {"report": SYNC_REPORT, "pair": SYNC_PAIR,
                              "sequence": SYNC_SEQUENCE}
SYNC_RULES = ("pair", "report", "sequence")
LEGACY_SYNC = "report"

#: The report's diagonal groups (SPEC §1): A = {FL, RR}, B = {FR, RL}.
REPORT_GROUPS: tuple[tuple[int, ...], ...] = ((0, 3), (1, 2))
#: Group labels in messages (the report's A and B first).
LABELS = "ABCD"

# The packed form the kernels read: [groups, first turn, group of each leg x4, start
# waypoint of each leg x4].
PH_GROUPS, PH_TURN, PH_GROUP, PH_START = 0, 1, 2, 6
PH_SIZE = 10


def stance_run(rp: Sequence[bool]) -> tuple[int, int]:
    """``(s0, s1)``: first and last index of the single cyclic run of True in ``rp``.

    Raises ValueError (with the reason) unless there is exactly one cyclic run of
    True, of at least two entries, and at least one False (a swing phase).
    """
    k = len(rp)
    flags = [bool(v) for v in rp]
    starts = [i for i in range(k) if flags[i] and not flags[i - 1]]
    if all(flags):
        raise ValueError("needs at least one false (a swing phase)")
    if not starts:
        raise ValueError("needs a run of true (a support phase)")
    if len(starts) > 1:
        raise ValueError(f"must hold exactly one cyclic run of true, found {len(starts)}")
    s0 = starts[0]
    n = 0
    while flags[(s0 + n) % k]:
        n += 1
    if n < 2:
        raise ValueError("its run of true must hold at least two entries (one stance move)")
    return s0, (s0 + n - 1) % k


@dataclass(frozen=True)
class Phases:
    """Leg groups in lift-off order (leg indices) and each group's start waypoint."""

    groups: tuple[tuple[int, ...], ...]
    start: tuple[int, ...]

    @property
    def n_groups(self) -> int:
        return len(self.groups)

    @property
    def group_of(self) -> np.ndarray:
        """Leg -> its group's index, (4,) int64."""
        out = np.zeros(4, dtype=np.int64)
        for g, legs in enumerate(self.groups):
            out[list(legs)] = g
        return out

    @property
    def start_k(self) -> np.ndarray:
        """Each leg's start waypoint, (4,) int64 (the start state: SPEC §5)."""
        out = np.zeros(4, dtype=np.int64)
        for g, legs in enumerate(self.groups):
            out[list(legs)] = self.start[g]
        return out

    def first_turn(self, rp: Sequence[bool]) -> int:
        """The group that lifts off first: the fewest moves from its start to its
        lift-off waypoint ``s1`` (ties: the first listed)."""
        k = len(rp)
        s1 = stance_run(rp)[1]
        return min(range(self.n_groups), key=lambda g: ((s1 - self.start[g]) % k, g))

    def packed(self, rp: Sequence[bool]) -> np.ndarray:
        """The structure as the kernels read it (layout ``PH_*``)."""
        out = np.zeros(PH_SIZE, dtype=np.int64)
        out[PH_GROUPS] = self.n_groups
        out[PH_TURN] = self.first_turn(rp)
        out[PH_GROUP:PH_GROUP + 4] = self.group_of
        out[PH_START:PH_START + 4] = self.start_k
        return out

    def label(self, g: int) -> str:
        """``"A"``, ``"B"``, ...: how messages name group ``g``."""
        return LABELS[g]

    def names(self, g: int) -> str:
        """The legs of group ``g``: ``"FL, RR"``."""
        return ", ".join(LEGS[i] for i in sorted(self.groups[g]))

    def describe(self) -> str:
        """One line: ``[FL, RR] -> [FR, RL]``."""
        return " -> ".join("[" + ", ".join(LEGS[i] for i in legs) + "]"
                           for legs in self.groups)

    def is_default(self, rp: Sequence[bool]) -> bool:
        """The report's structure for this ``rp``: what a file without ``phases`` means."""
        return self == default_phases(rp)

    def to_dict(self) -> dict[str, Any]:
        return {"groups": [[LEGS[i] for i in legs] for legs in self.groups],
                "start": [int(s) for s in self.start]}


def default_phases(rp: Sequence[bool]) -> Phases:
    """The report's two diagonal groups: A at ``s0``, B (dephased) at ``s1`` (SPEC §5)."""
    s0, s1 = stance_run(rp)
    return Phases(REPORT_GROUPS, (s0, s1))


def crawl_phases(rp: Sequence[bool], order: Sequence[str] = ("RL", "FL", "RR", "FR"),
                 lead: int = 1) -> Phases:
    """Four one-leg groups in ``order`` (the lateral sequence by default), spread evenly
    over the cycle: the first listed starts ``lead`` moves before its lift-off waypoint
    (the body shifts before the first swing too), each next one ``K / 4`` moves further
    back."""
    k = len(rp)
    if k % 4:
        raise ValueError(f"a crawl needs a multiple of 4 waypoints, got {k}")
    s0, s1 = stance_run(rp)
    groups = tuple((LEGS.index(name),) for name in order)
    start = tuple((s1 - lead - g * (k // 4)) % k for g in range(4))
    phases = Phases(groups, start)
    check_phases(phases, rp)
    return phases


def check_phases(phases: Phases, rp: Sequence[bool]) -> None:
    """ValueError (the reason, naming the group) unless every leg is in exactly one group,
    there are at least two groups, and each group starts on a support waypoint."""
    seen = [leg for legs in phases.groups for leg in legs]
    if sorted(seen) != [0, 1, 2, 3]:
        missing = [LEGS[i] for i in range(4) if i not in seen]
        twice = sorted({LEGS[i] for i in seen if seen.count(i) > 1})
        what = (f"misses {', '.join(missing)}" if missing else "") + \
            ("; " if missing and twice else "") + \
            (f"names {', '.join(twice)} twice" if twice else "")
        raise ValueError(f"must name each of {', '.join(LEGS)} exactly once ({what})")
    if len(phases.groups) < 2:
        raise ValueError("needs at least two groups (with one, all four feet leave the "
                         "ground together)")
    if len(phases.start) != len(phases.groups):
        raise ValueError(f"start has {len(phases.start)} entries for "
                         f"{len(phases.groups)} groups")
    k = len(rp)
    for g, s in enumerate(phases.start):
        if not 0 <= s < k:
            raise ValueError(f"start[{g}] = {s} is not a waypoint index (0..{k - 1})")
        if not rp[s]:
            raise ValueError(f"start[{g}] = {s} is a swing waypoint: every leg starts on "
                             "the ground")


def phases_from_dict(value: Any, rp: Sequence[bool]) -> Phases:
    """Parse a gait file's ``phases`` (``{groups: [[FL, RR], ...], start: [i, ...]}``);
    ValueError naming the sub-field on bad input (the gait reader adds the file)."""
    if not isinstance(value, dict):
        raise ValueError("must be a mapping with groups and start")
    unknown = sorted(set(value) - {"groups", "start"})
    if unknown:
        raise ValueError(f"unknown key {unknown[0]!r} (expected groups, start)")
    groups_in = value.get("groups")
    if not isinstance(groups_in, list) or not groups_in:
        raise ValueError("groups must be a list of leg lists, e.g. [[FL, RR], [FR, RL]]")
    groups: list[tuple[int, ...]] = []
    for g, legs in enumerate(groups_in):
        if not isinstance(legs, list) or not legs:
            raise ValueError(f"groups[{g}] must be a non-empty list of legs")
        for name in legs:
            if name not in LEGS:
                raise ValueError(f"groups[{g}]: {name!r} is not a leg (one of "
                                 f"{', '.join(LEGS)})")
        groups.append(tuple(LEGS.index(name) for name in legs))
    if "start" in value:
        start_in = value["start"]
        if not isinstance(start_in, list) or \
                not all(isinstance(s, int) and not isinstance(s, bool) for s in start_in):
            raise ValueError("start must be a list of waypoint indices, one per group")
        start = tuple(start_in)
    elif len(groups) == 2:  # the report's start: the first group at s0, the second at s1
        start = stance_run(rp)
    else:
        raise ValueError("start is needed with more than two groups (the waypoint each "
                         "group starts at)")
    phases = Phases(tuple(groups), start)
    check_phases(phases, rp)
    return phases


# ----------------------------------------------------------- compiled: the start state
@jitable
def phase_start(ph: np.ndarray, k: np.ndarray, grounded: np.ndarray, advances: np.ndarray,
                turn: np.ndarray) -> None:
    """The start state (SPEC §5): each leg at its group's start waypoint, all grounded,
    no advance yet, the first group to lift off on turn."""
    for leg in range(4):
        k[leg] = ph[PH_START + leg]
        grounded[leg] = True
        advances[leg] = 0
    turn[0] = ph[PH_TURN]


@jitable
def group_grounded(ph: np.ndarray, grounded: np.ndarray, g: int) -> bool:
    """Every leg of group ``g`` grounded."""
    for leg in range(4):
        if ph[PH_GROUP + leg] == g and not grounded[leg]:
            return False
    return True


@jitable
def per_cycle_travel(ph: np.ndarray, travel: np.ndarray) -> float:
    """The body's travel per cycle from each leg's stance travel (SPEC §6):
    ``sum_g D_g / (G - 1)``, ``D_g`` the mean stance travel of group ``g``'s legs.

    Each group is in the air for 1/G of the cycle and on the ground for the rest, so a
    leg's stance travel is covered in (G-1)/G of the cycle. With the report's two groups
    it is ``D_A + D_B``, the report's formula, to the bit (the sum is divided by 1)."""
    ng = ph[PH_GROUPS]
    d = np.zeros(4)
    count = np.zeros(4)
    for leg in range(4):
        count[ph[PH_GROUP + leg]] += 1.0
    for leg in range(4):
        g = ph[PH_GROUP + leg]
        d[g] += travel[leg] / count[g]
    total = 0.0
    for g in range(ng):
        total += d[g]
    return total / (ng - 1)


__all__ = [
    "LEGACY_SYNC", "PH_GROUP", "PH_GROUPS", "PH_SIZE", "PH_START", "PH_TURN",
    "REPORT_GROUPS", "SYNC_CODES", "SYNC_PAIR", "SYNC_REPORT", "SYNC_RULES",
    "SYNC_SEQUENCE", "Phases", "check_phases", "crawl_phases", "default_phases",
    "group_grounded", "per_cycle_travel", "phase_start", "phases_from_dict", "stance_run",
]
