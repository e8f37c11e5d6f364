"""Whether a file made for one robot can be used on another: one rule, in one place.

A file records under ``robot:`` the fingerprints (model/robot.py) of the robot it was made
for: ``name``, ``sha256`` (the full model) and the fingerprint of what it depends on::

    kind          key                 covers
    geometry      geometry_sha256     the leg geometry: what a gait's waypoints mean
    calibration   calibration_sha256  the servo map and the geometry: raw = sign·q + offset
    model         sha256              the whole model: a robustness report's figures

:func:`match_robot` compares them with the robot in use. The same full fingerprint is the
same robot. Another robot with the same fingerprint of what the file depends on may use
it, with one warning line (:func:`warn_other_robot`; the command line prints it once).
Another fingerprint is refused, with what to do. A file written before it recorded its
fingerprint is read as docs/DECISIONS.md ("Fingerprints") says: the same full fingerprint
is the same robot; the shipped robot's full fingerprint gives its geometry; otherwise it
is used with a warning saying what could not be checked.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

from firmware_tools.io.errors import OtherRobotWarning
from firmware_tools.io.schema import Reader, describe_value
from firmware_tools.model.robot import DEFAULT_ROBOT_PATH, RobotDescription, load_robot


@dataclass(frozen=True)
class Need:
    """What one kind of file depends on, and what to say about it."""

    key: str  # the fingerprint it records (a RobotDescription property of that name)
    what: str  # what that fingerprint covers
    why: str  # why another one cannot be used
    holds: str  # what still holds on another robot with the same fingerprint
    remedy: str  # what to do when it is refused


NEEDS: dict[str, Need] = {
    "geometry": Need(
        "geometry_sha256", "leg geometry",
        "its waypoints would put the feet elsewhere",
        "its waypoints put the feet where they did; its stored evaluation is the other "
        "robot's",
        "remake it for this robot (`firmware-tools trot` or `crawl`, then `firmware-tools "
        "optimise --from` that)"),
    "calibration": Need(
        "calibration_sha256", "servo map and leg geometry",
        "its offsets and signs are other servos' or another geometry's",
        "its offsets and signs hold",
        "calibrate this robot: `firmware-tools calibrate`"),
    "model": Need(
        "sha256", "model",
        "its figures are another robot's (masses, motor, contact, time step)",
        "",  # the same full fingerprint is the same model: nothing to warn about
        "make it again on this robot"),
}
#: The fingerprint keys a ``robot:`` record may hold besides ``name`` and ``sha256``.
FINGERPRINT_KEYS = ("geometry_sha256", "calibration_sha256")
_HEX64 = re.compile(r"[0-9a-f]{64}")


@dataclass(frozen=True)
class Match:
    """The verdict on one file: refused (``problem``), used with a ``warning``, or same."""

    field: str  # the field the verdict is about (robot.geometry_sha256 ...)
    problem: str | None = None  # why it cannot be used here (one line, with what to do)
    warning: str | None = None  # made for another robot it can be used on: say so

    @property
    def ok(self) -> bool:
        return self.problem is None


def short(sha: Any) -> str:
    """A fingerprint as shown: its first 12 hex digits."""
    return f"{str(sha)[:12]}…"


@lru_cache(maxsize=1)
def _shipped_geometry() -> dict[str, str]:
    """The shipped robot's full fingerprint -> its geometry fingerprint: what a file made
    for it before files recorded their geometry was made for."""
    r = load_robot(DEFAULT_ROBOT_PATH)
    return {r.sha256: r.geometry_sha256}


def known_geometry(ref: Mapping[str, Any]) -> str | None:
    """The geometry fingerprint of the robot ``ref`` names, when it is known: recorded, or
    the shipped robot's (the same full fingerprint); else None."""
    g = ref.get("geometry_sha256")
    return str(g) if g is not None else _shipped_geometry().get(str(ref.get("sha256")))


def match_robot(ref: Mapping[str, Any] | None, robot: RobotDescription,
                kind: str) -> Match:
    """The one rule: can a file of ``kind`` (:data:`NEEDS`) whose ``robot:`` record is
    ``ref`` be used on ``robot``? ``None`` (no record) is not judged here: callers that
    need one (``upload``) refuse it themselves."""
    need = NEEDS[kind]
    field = f"robot.{need.key}"
    if ref is None:
        return Match(field)
    full = ref.get("sha256")
    made = f"{'made on' if kind == 'model' else 'made for'} robot {ref.get('name')!r} " \
           f"({short(full)})"
    this = f"robot {robot.name!r} ({short(robot.sha256)})"
    mine = getattr(robot, need.key)
    theirs = ref.get(need.key)
    if theirs is None and kind == "model":
        return Match(field, f"{made}: records no sha256, so it is not shown to be made on "
                     f"this {this}; {need.remedy}")
    if theirs is None:  # a file from before it recorded this fingerprint
        if full == robot.sha256:
            return Match(field)  # the same model: the same robot, as these files were read
        geometry = known_geometry(ref)
        if geometry is not None and geometry != robot.geometry_sha256:
            return Match("robot.sha256", f"{made}, whose leg geometry ({short(geometry)}) is "
                         f"not this {this}'s ({short(robot.geometry_sha256)}): {need.why}; "
                         f"{need.remedy}")
        if geometry is not None and kind == "geometry":  # the shipped robot's: known
            return Match(field, warning=f"{made}, used on {this}, which has the same "
                         f"{need.what} (the shipped robot's, {need.key} {short(mine)}): "
                         f"{need.holds}")
        return Match(field, warning=f"{made}, written before files recorded {need.key}, so "
                     f"its {need.what} cannot be checked: used on {this} as it is; if its "
                     f"{need.what} differ, {need.remedy}")
    if theirs != mine:
        if kind == "model":
            return Match(field, f"{made}, not this {this}: {need.why}; {need.remedy}")
        return Match(field, f"{made}, but this {this} has another {need.what} "
                     f"({need.key} {short(theirs)}, this robot's {short(mine)}): {need.why}; "
                     f"{need.remedy}")
    if full == robot.sha256:
        return Match(field)
    return Match(field, warning=f"{made}, used on {this}, which has the same {need.what} "
                 f"({need.key} {short(mine)}): {need.holds}")


def warn_other_robot(where: object, text: str) -> None:
    """Say that a file made for another robot is used on this one (one line, naming the
    file); the command line prints it on stderr once per command."""
    warnings.warn(f"{where}: {text}", OtherRobotWarning, stacklevel=3)


def read_reference(r: Reader, value: Any) -> dict[str, Any]:
    """A ``robot:`` record: ``name`` (text) and ``sha256``, and any of
    :data:`FINGERPRINT_KEYS`, each 64 lowercase hex digits (a damaged one must not read as
    "another robot", which may be used with a warning); other keys are kept."""
    ref = dict(r.mapping(value, "robot"))
    r.string(r.key(ref, "name", "robot"), "robot.name")
    r.key(ref, "sha256", "robot")
    for k in ("sha256", *FINGERPRINT_KEYS):
        if k in ref and not (isinstance(ref[k], str) and _HEX64.fullmatch(ref[k])):
            raise r.fail(f"robot.{k}", f"must be 64 lowercase hex digits (`firmware-tools "
                         f"robot` prints this robot's), got {describe_value(ref[k])}")
    return ref
