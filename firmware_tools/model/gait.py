"""GaitTable: the joint-space gait file (SPEC §4), its validation and atomic save.

A gait is, per leg, K cyclic waypoints ``(q1, q2, q3)`` and one shared list of
K support flags ``rp`` (True = foot on the ground). Files look like::

    format: firmware-tools/gait@1
    name: trot-sprint
    event: sprint
    rp: [true, true, false, false]
    sync: pair                              # optional: the lift-off rule (SPEC §5)
    legs: {FL: [[q1, q2, q3], ...], FR: ..., RL: ..., RR: ...}
    robot: {name: default, sha256: ..., geometry_sha256: ...}   # optional, checked
                                            # when present (model/fingerprint.py)
    provenance: {...}                       # optional
    evaluation: {...}                       # optional

A gait with other phases than the report's two diagonal groups, or another motion, is
format 2 (``firmware-tools/gait@2``) and says so::

    phases: {groups: [[RL], [FL], [RR], [FR]], start: [27, 18, 9, 0]}
    motion: beat                            # SPEC §3: the twelve motors on one line

Extra top-level keys are kept as they are.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from firmware_tools import JOINTS, LEGS
from firmware_tools.io.errors import FileFormatError
from firmware_tools.io.fileio import atomic_write_text, dump_yaml, load_yaml
from firmware_tools.io.schema import Reader, describe_value
from firmware_tools.model.events import EVENT_NAMES as EVENTS
from firmware_tools.model.fingerprint import match_robot, read_reference, warn_other_robot
from firmware_tools.model.motor import DEFAULT_MOTION, MOTIONS
from firmware_tools.model.phases import (
    LEGACY_SYNC,
    SYNC_RULES,
    Phases,
    default_phases,
    phases_from_dict,
    stance_run,
)
from firmware_tools.model.robot import RobotDescription

GAIT_FORMAT = "firmware-tools/gait@1"
#: Most waypoints per leg (K): the shipped gaits have 7; the optimiser's and simulator's
#: memory grows with K (10^4 waypoints would ask for ~100 GiB). docs/FORMATS.md.
MAX_WAYPOINTS = 64
#: Joint angles a gait may hold at all (the robot's limits are checked too when it is known).
MAX_ANGLE = 2 * np.pi
_KNOWN = ("format", "name", "event", "rp", "sync", "phases", "motion", "legs", "robot",
          "provenance", "evaluation")
#: A file with a phase structure other than the report's two diagonal groups is written in
#: format 2 (a reader of format 1 would run it as a trot); format 1 files read as before.
GAIT_FORMAT_PHASES = "firmware-tools/gait@2"
GAIT_FORMATS = (GAIT_FORMAT, GAIT_FORMAT_PHASES)


@dataclass(frozen=True)
class GaitTable:
    """One gait: waypoints shaped (leg, waypoint, joint) = (4, K, 3), radians."""

    name: str
    event: str
    rp: tuple[bool, ...]
    waypoints: np.ndarray
    robot: dict[str, Any] | None = None
    provenance: dict[str, Any] | None = None
    evaluation: dict[str, Any] | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    source: Path | None = field(default=None, compare=False)
    sync: str = LEGACY_SYNC  # the lift-off rule it was made for (SPEC §5)
    #: Leg groups in lift-off order and their start waypoints (model/phases.py); None is
    #: the report's two diagonal groups, and reads as them (see ``__post_init__``).
    phases: Phases = None  # type: ignore[assignment]
    #: How the motors move between waypoints (SPEC §3, model/motor.py): ``joints`` (the
    #: report's) or ``beat``.
    motion: str = DEFAULT_MOTION

    def __post_init__(self) -> None:
        if self.phases is None:
            object.__setattr__(self, "phases", default_phases(self.rp))

    @property
    def format_one(self) -> bool:
        """What a format-1 reader runs as written: the report's two diagonal groups and
        the report's motion (anything else is written as format 2)."""
        return self.phases_are_default and self.motion == DEFAULT_MOTION

    @property
    def phases_are_default(self) -> bool:
        """The report's two diagonal groups (what a file without ``phases`` means)."""
        return self.phases.is_default(self.rp)

    @property
    def K(self) -> int:  # noqa: N802 - the SPEC's name
        return len(self.rp)

    @property
    def s0(self) -> int:
        return stance_run(self.rp)[0]

    @property
    def s1(self) -> int:
        return stance_run(self.rp)[1]

    @property
    def rp_array(self) -> np.ndarray:
        return np.array(self.rp, dtype=bool)

    def with_waypoints(self, waypoints: np.ndarray, **changes: Any) -> GaitTable:
        """A copy with other waypoints (and any other field changed)."""
        return replace(self, waypoints=np.array(waypoints, dtype=float), **changes)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "format": GAIT_FORMAT if self.format_one else GAIT_FORMAT_PHASES,
            "name": self.name,
            "event": self.event,
            "rp": [bool(v) for v in self.rp],
        }
        if self.sync != LEGACY_SYNC:  # files of the report's rule stay as they were
            out["sync"] = self.sync
        if not self.phases_are_default:  # two-group files stay as they were
            out["phases"] = self.phases.to_dict()
        if self.motion != DEFAULT_MOTION:
            out["motion"] = self.motion
        out["legs"] = {
            leg: [[float(v) for v in wp] for wp in self.waypoints[i]]
            for i, leg in enumerate(LEGS)
        }
        for key in ("robot", "provenance", "evaluation"):
            value = getattr(self, key)
            if value is not None:
                out[key] = value
        out.update(self.extra)
        return out

    def save(self, path: str | Path) -> Path:
        """Write the table atomically (temp file + rename)."""
        return atomic_write_text(path, dump_yaml(self.to_dict()))


def gait_from_dict(
    data: Any,
    path: str | Path | None = None,
    robot: RobotDescription | None = None,
) -> GaitTable:
    """Validate parsed YAML as a gait table; with ``robot``, check its limits and that the
    gait was made for its geometry too (:func:`check_for_robot`)."""
    r = Reader(path)
    data = r.mapping(data, None)
    fmt = r.key(data, "format", None)
    if fmt not in GAIT_FORMATS:
        raise r.fail("format", f"expected {GAIT_FORMAT!r} or {GAIT_FORMAT_PHASES!r}, got "
                     f"{describe_value(fmt)}")
    name = r.string(r.key(data, "name", None), "name", max_len=128)
    event = r.key(data, "event", None)
    if not isinstance(event, str) or event not in EVENTS:
        raise r.fail("event", f"must be one of {', '.join(EVENTS)}, got {describe_value(event)}")
    rp = _read_rp(r, r.key(data, "rp", None))
    waypoints = _read_legs(r, r.key(data, "legs", None), len(rp))
    try:
        stance_run(rp)
    except ValueError as exc:
        raise r.fail("rp", f"{exc} (got {[bool(v) for v in rp]})") from None
    sync = data.get("sync", LEGACY_SYNC)
    if sync not in SYNC_RULES:
        raise r.fail("sync", f"must be one of {', '.join(SYNC_RULES)} (the lift-off rule, "
                     f"SPEC §5), got {describe_value(sync)}")
    phases = None
    if data.get("phases") is not None:
        try:
            phases = phases_from_dict(data["phases"], rp)
        except ValueError as exc:
            raise r.fail("phases", f"{exc} (SPEC §4; e.g. groups: [[RL], [FL], [RR], [FR]], "
                         "start: [9, 6, 3, 0])") from None
        if fmt == GAIT_FORMAT and not phases.is_default(rp):
            raise r.fail("format", f"a gait with phases other than the two diagonal groups "
                         f"is {GAIT_FORMAT_PHASES!r}, not {fmt!r} (a format-1 reader would "
                         "run it as a trot): change the format line")
    motion = data.get("motion", DEFAULT_MOTION)
    if motion not in MOTIONS:
        raise r.fail("motion", f"must be one of {', '.join(MOTIONS)} (how the motors move "
                     f"between waypoints, SPEC §3), got {describe_value(motion)}")
    if fmt == GAIT_FORMAT and motion != DEFAULT_MOTION:
        raise r.fail("format", f"a gait with motion {motion!r} is {GAIT_FORMAT_PHASES!r}, not "
                     f"{fmt!r} (a format-1 reader would move its motors one by one): change "
                     "the format line")
    optional = {}
    for key in ("robot", "provenance", "evaluation"):
        if key in data and data[key] is not None:
            optional[key] = dict(r.mapping(data[key], key))
    if "robot" in optional:
        optional["robot"] = read_reference(r, optional["robot"])
    gait = GaitTable(
        name=name,
        event=event,
        rp=rp,
        waypoints=waypoints,
        extra={k: v for k, v in data.items() if k not in _KNOWN},
        source=Path(path) if path else None,
        sync=sync,
        phases=phases,
        motion=motion,
        **optional,
    )
    if robot is not None:
        check_for_robot(gait, robot)
    return gait


def _read_rp(r: Reader, value: Any) -> tuple[bool, ...]:
    if not isinstance(value, list) or not value:
        raise r.fail("rp", f"must be a non-empty list of true/false, got {describe_value(value)}")
    r.sequence(value, "rp", "support flags", MAX_WAYPOINTS)
    for i, v in enumerate(value):
        if not isinstance(v, bool):
            raise r.fail(f"rp[{i}]", f"must be true or false, got {describe_value(v)}")
    return tuple(value)


def _read_legs(r: Reader, value: Any, k_rp: int) -> np.ndarray:
    legs = r.mapping(value, "legs")
    r.only_keys(legs, LEGS, "legs")
    rows: list[list[tuple[float, ...]]] = []
    for leg in LEGS:
        field_name = f"legs.{leg}"
        wps = r.key(legs, leg, "legs")
        if not isinstance(wps, list) or not wps:
            got = describe_value(wps)
            raise r.fail(field_name, f"must be a non-empty list of waypoints, got {got}")
        r.sequence(wps, field_name, "waypoints", MAX_WAYPOINTS)
        leg_rows = []
        for i, wp in enumerate(wps):
            where = f"{field_name}[{i}]"
            if not isinstance(wp, list) or len(wp) != 3:
                got = describe_value(wp)
                raise r.fail(where, f"must hold 3 numbers (q1, q2, q3), got {got} (ragged)")
            leg_rows.append(tuple(r.number(v, f"{where}[{j}]", lo=-MAX_ANGLE, hi=MAX_ANGLE,
                                           unit="rad") for j, v in enumerate(wp)))
        if rows and len(leg_rows) != len(rows[0]):
            raise r.fail(
                field_name,
                f"has {len(leg_rows)} waypoints but legs.{LEGS[0]} has {len(rows[0])} (ragged)",
            )
        rows.append(leg_rows)
    k = len(rows[0])
    if k != k_rp:
        raise r.fail("rp", f"has {k_rp} entries but each leg has {k} waypoints")
    return np.array(rows, dtype=float)


def check_for_robot(gait: GaitTable, robot: RobotDescription) -> None:
    """Refuse a gait made for another leg geometry, or with a waypoint outside the joint
    limits; one made for another robot of the same geometry is used with one warning
    (model/fingerprint.py's rule)."""
    r = Reader(gait.source)
    match = match_robot(gait.robot, robot, "geometry")
    if not match.ok:
        raise r.fail(match.field, str(match.problem))
    lo, hi = robot.q_min_array, robot.q_max_array
    bad = (gait.waypoints < lo) | (gait.waypoints > hi)
    if np.any(bad):
        leg, i, j = (int(v) for v in np.argwhere(bad)[0])
        value = float(gait.waypoints[leg, i, j])
        raise r.fail(
            f"legs.{LEGS[leg]}[{i}][{j}]",
            f"{JOINTS[j]} = {value} outside its joint limits [{lo[j]}, {hi[j]}]"
            + (f" of robot {robot.name!r} (the gait was made for robot "
               f"{gait.robot.get('name')!r})" if match.warning and gait.robot else ""),
        )
    if match.warning:
        warn_other_robot(gait.source or f"gait {gait.name!r}", match.warning)


def load_gait(path: str | Path, robot: RobotDescription | None = None) -> GaitTable:
    """Read and validate a gait file (with ``robot``: its limits and geometry too)."""
    return gait_from_dict(load_yaml(path), path, robot)


def make_gait(
    name: str,
    event: str,
    rp: Sequence[bool],
    waypoints: np.ndarray,
    robot: RobotDescription | None = None,
    sync: str = LEGACY_SYNC,
    phases: Phases | None = None,
    motion: str = DEFAULT_MOTION,
    **optional: Mapping[str, Any],
) -> GaitTable:
    """Build a gait in code, validated exactly as a file would be."""
    rp_t = tuple(bool(v) for v in rp)
    default = phases is None or phases.is_default(rp_t)
    data = {
        "format": GAIT_FORMAT if default and motion == DEFAULT_MOTION else GAIT_FORMAT_PHASES,
        "name": name,
        "event": event,
        "rp": [bool(v) for v in rp],
        "sync": sync,
        "legs": {
            leg: [[float(v) for v in wp] for wp in np.asarray(waypoints)[i]]
            for i, leg in enumerate(LEGS)
        },
    }
    if not default:
        data["phases"] = phases.to_dict()
    if motion != DEFAULT_MOTION:
        data["motion"] = motion
    if robot is not None:
        data["robot"] = robot.reference()
    data.update({k: dict(v) for k, v in optional.items()})
    return gait_from_dict(data, None, robot)


__all__ = [
    "EVENTS",
    "GAIT_FORMAT",
    "GAIT_FORMAT_PHASES",
    "LEGACY_SYNC",
    "SYNC_RULES",
    "Phases",
    "FileFormatError",
    "GaitTable",
    "check_for_robot",
    "gait_from_dict",
    "load_gait",
    "make_gait",
    "stance_run",
]
