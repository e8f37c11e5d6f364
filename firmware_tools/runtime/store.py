"""The robot's gait store: a folder of installed gait tables and an index.

``upload`` installs a gait under its name, atomically, with its sha256, after
checking everything the runtime will rely on; a refused gait leaves the store
as it was. Layout::

    STORE/index.yaml          name -> file, sha256, event, score, installed
    STORE/<name>.yaml         the gait table, as uploaded
    STORE/.lock               taken (fcntl.flock) around every change of the index

Integrity: the whole read-modify-write of the index is done under an exclusive lock,
so concurrent uploads cannot lose each other's entries; the index is validated like
every other file (one line naming the entry and field); an entry names only its own
file ``<name>.yaml`` inside the store; a name is a full match of
``[A-Za-z0-9][A-Za-z0-9._-]{0,63}`` and not ``index``; what is hashed is what is parsed.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import fcntl
import hashlib
import os
import re
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from firmware_tools import JOINTS, LEGS
from firmware_tools.calibration.file import Calibration
from firmware_tools.io.errors import FileFormatError, UserError
from firmware_tools.io.fileio import (
    atomic_write_bytes,
    atomic_write_text,
    dump_yaml,
    parse_yaml,
    read_file_bytes,
)
from firmware_tools.io.schema import Reader, describe_value, name_problem
from firmware_tools.model.events import EVENT_NAMES, event_spec
from firmware_tools.model.fingerprint import match_robot
from firmware_tools.model.gait import GaitTable, gait_from_dict
from firmware_tools.model.robot import RobotDescription
from firmware_tools.runtime.plausibility import check_calibration
from firmware_tools.runtime.settings import RuntimeSettings
from firmware_tools.sim.reference import simulate

INDEX = "index.yaml"
LOCK = ".lock"
STORE_FORMAT = "firmware-tools/store@1"
#: Most gaits one store holds (docs/FORMATS.md).
MAX_ENTRIES = 512
#: How long an upload waits for another one holding the store's lock, s.
LOCK_TIMEOUT = 30.0
_SHA256 = re.compile(r"[0-9a-f]{64}")


def default_store(robot: RobotDescription) -> Path:
    """``<robot folder>/store``: next to the robot description it is for."""
    return robot.folder / "store"


class UploadRefused(UserError):
    """An upload refused for a reason the user can fix; the store is left as it was."""


@dataclass(frozen=True)
class StoredGait:
    name: str
    file: str
    sha256: str
    event: str
    score: float | None
    installed: str


def check_gait_for_upload(gait: GaitTable, robot: RobotDescription,
                          calibration: Calibration) -> dict[str, Any]:
    """Everything ``upload`` checks; returns the evaluation. Raises :class:`UploadRefused`."""
    where = str(gait.source) if gait.source else gait.name
    problem = name_problem(gait.name)
    if problem:
        raise UploadRefused(f"{where}: name: {problem} (it is the store name)")
    if gait.robot is None:
        raise UploadRefused(f"{where}: robot: missing, so it cannot be shown to be made for "
                            f"this robot ({robot.name}, {robot.sha256[:12]}…)")
    # gait_from_dict(..., robot) already checked the geometry and the joint limits; the
    # robustness gate (check_robustness) asks for a report made on this very robot.
    ev = simulate(gait, robot)
    if not ev.valid:
        raise UploadRefused(f"{where}: not valid in the simulator: {ev.reason}")
    check_calibration(calibration, robot)  # names a robot, joint ranges encodable
    raw = calibration.to_raw(np.swapaxes(gait.waypoints, 0, 1))  # (K, 4, 3)
    lo, hi = robot.actuator.ranges.position
    bad = (raw < lo) | (raw > hi)
    if np.any(bad):
        k, leg, j = (int(v) for v in np.argwhere(bad)[0])
        raise UploadRefused(
            f"{where}: legs.{LEGS[leg]}[{k}][{j}]: {JOINTS[j]} becomes servo angle "
            f"{raw[k, leg, j]:.3f} rad through the calibration, outside the actuator's "
            f"encodable range [{lo}, {hi}]")
    # Joint-space moves are straight lines per joint, so checking the waypoints
    # checks every setpoint in between; the velocity setpoint is at most v_m.
    vlo, vhi = robot.actuator.ranges.velocity
    if not (vlo <= -robot.v_m and robot.v_m <= vhi):
        raise UploadRefused(f"motor speed v_m = {robot.v_m} rad/s is outside the encodable "
                            f"velocity range [{vlo}, {vhi}]")
    return ev.to_dict()


def motion_sha256(gait: GaitTable) -> str:
    """A hash of what the physics plays (rp, the lift-off rule, the phase structure and the
    motion, the waypoints' float64 bits): stored with a report so that ``upload`` can tell a report
    made for other waypoints.
    YAML writes floats by ``repr``, which reads back bit for bit, so a saved gait keeps it."""
    h = hashlib.sha256()
    h.update(bytes(bool(v) for v in gait.rp))
    h.update(gait.sync.encode())
    if not gait.phases_are_default:  # two-group gaits keep the hash their reports store
        h.update(repr(gait.phases.to_dict()).encode())
    if not gait.format_one:  # the motion too (format 2): a report is of one motion
        h.update(f"motion {gait.motion}".encode())
    h.update(np.ascontiguousarray(gait.waypoints, dtype="<f8").tobytes())
    return h.hexdigest()


#: The robustness an upload asks for by default: this fraction of the report's random robots
#: walk (no fall or fault) at 70 % of the model's speed or more (``upload --min-success``).
DEFAULT_MIN_SUCCESS = 0.70


def robustness_hint(where: str | Path) -> str:
    """The command that writes a gait's robustness report (a shipped gait is copied first:
    ``--write`` does not write inside the installed package)."""
    from firmware_tools.io.paths import is_packaged

    if is_packaged(Path(where)):
        return (f"copy {where} to ./{Path(where).name}, then `firmware-tools robustness "
                f"./{Path(where).name} --write`")
    return f"`firmware-tools robustness {where} --write`"


def _quantiles(q: Any) -> dict[str, float] | None:
    """A stored quantile mapping with p10 / p50 / p90 numbers, or None."""
    if isinstance(q, dict) and all(isinstance(q.get(k), int | float)
                                   and not isinstance(q.get(k), bool)
                                   for k in ("p10", "p50", "p90")):
        return q
    return None


def format_speeds(block: dict[str, Any], unit: str) -> str:
    """A report block's speeds as shown: as measured (and as a fraction of the model's),
    then as scored, where the rule's failures count zero (never only the zeroed ones: a
    gait that walks at the model's speed but breaks the static rule shows both). A block
    stored before the measured speeds were kept shows the scored ones, saying so."""
    m = _quantiles(block.get("measured_speed_quantiles"))
    r = _quantiles(block.get("measured_ratio_quantiles"))
    s = _quantiles(block.get("speed_quantiles"))
    parts = []
    if m is not None:
        parts.append(f"speed as measured p10 {m['p10']:.3f} p50 {m['p50']:.3f} p90 "
                     f"{m['p90']:.3f} {unit}"
                     + (f" ({r['p10']:.0%}-{r['p90']:.0%} of the model's)" if r else ""))
    if s is not None:
        parts.append(f"scored (a fall, a fault or a static failure counts 0) p10 "
                     f"{s['p10']:.3f} p50 {s['p50']:.3f} p90 {s['p90']:.3f} {unit}")
        if m is None:
            parts.append("no measured speeds in this report (made before they were "
                         "stored): make it again to see them")
    return "; ".join(parts) or "speed: not measured"


@dataclass(frozen=True)
class Robustness:
    """What a gait's stored robustness report says, as ``upload`` reads it."""

    success: float  # random set, success at 70 % of the model's speed
    runs: int
    summary: str  # one line for the user


def stored_robustness(gait: GaitTable, robot: RobotDescription,
                      command: str = "upload") -> Robustness | None:
    """The gait's ``evaluation.robustness`` (written by ``robustness --write`` or an
    ``optimise --fitness robust`` recheck), checked; ``None`` when it has none.

    Raises :class:`UploadRefused` when the report is damaged, has no random set, was
    made for other waypoints (its ``motion_sha256``) or on another robot than ``robot``
    (its ``robot.sha256``, the full model fingerprint): a figure that is not this gait's
    on this robot must not let it through."""
    rep = (gait.evaluation or {}).get("robustness")
    if rep is None:
        return None
    return read_robustness(rep, gait, robot, command)


def read_robustness(rep: Any, gait: GaitTable, robot: RobotDescription,
                    command: str = "upload") -> Robustness:
    """A robustness report (``RobustnessReport.to_dict()``, stored or just made) as the
    gate reads it, checked as :func:`stored_robustness` says; ``command`` is the one
    whose ``--force`` the refusals name (``upload``, ``run``). A robot that accepts
    dynamic gaits (``physics.walking: dynamic``) is judged by the report's
    ``dynamic_success_70`` (no fall or fault, 70 % of the model's speed), not the static
    rule's success."""
    dynamic = robot.static_bounds.dynamic
    where = str(gait.source) if gait.source else gait.name
    again = robustness_hint(where)
    field = "evaluation.robustness"
    if not isinstance(rep, dict):
        raise UploadRefused(f"{where}: {field}: must be a mapping (a robustness report); "
                            f"make it again: {again}")
    sha = rep.get("motion_sha256")
    if sha is not None and sha != motion_sha256(gait):
        raise UploadRefused(f"{where}: {field} was made for other waypoints (motion_sha256 "
                            f"differs); make it again: {again}")
    check_report_robot(rep, gait, robot, where, f"{field}", again, command)
    rnd = rep.get("random")
    if not isinstance(rnd, dict) or not rnd.get("runs"):
        raise UploadRefused(f"{where}: {field}.random: missing, so the success on random "
                            f"robots is unknown; make a report with random robots: {again}")

    def fraction(key: str) -> float:
        v = rnd.get(key)
        if isinstance(v, bool) or not isinstance(v, int | float) or not 0.0 <= v <= 1.0:
            raise UploadRefused(f"{where}: {field}.random.{key}: must be a fraction in [0, 1], "
                                f"got {describe_value(v)}; make it again: {again}")
        return float(v)

    runs = rnd["runs"]
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise UploadRefused(f"{where}: {field}.random.runs: must be a whole number >= 1, got "
                            f"{describe_value(runs)}; make it again: {again}")
    s70, s50 = fraction("success_70"), fraction("success_50")
    if dynamic:
        s70 = fraction("dynamic_success_70")
    static = rnd.get("static_failures")
    if isinstance(static, bool) or not isinstance(static, int) or not 0 <= static <= runs:
        what = "missing: the report predates the static-walking rule (SPEC §6c), so its " \
            "success does not count flight or the CG off its support" if static is None \
            else f"must be a whole number in [0, {runs}], got {describe_value(static)}"
        raise UploadRefused(f"{where}: {field}.random.static_failures: {what}; make it "
                            f"again: {again} (or {command} --force)")
    tol, now = rep.get("reach_tol"), RuntimeSettings().reach_tol
    if isinstance(tol, bool) or not isinstance(tol, int | float) or abs(tol - now) > 1e-12:
        if tol is None:
            made = "missing: the report was made at the former reach tolerance (0.03 rad)"
        elif isinstance(tol, bool) or not isinstance(tol, int | float):
            made = f"must be a number of radians, got {describe_value(tol)}"
        else:
            made = f"made at {tol:g} rad"
        raise UploadRefused(f"{where}: {field}.reach_tol: {made}, but the runtime moves a "
                            f"leg on within {now:g} rad of its waypoint, so the report's "
                            f"figures are not this runtime's; make it again: {again} (or "
                            f"{command} --force)")
    parts = [f"random {runs} robots: success {s70:.0%} at 70 % of the model's speed "
             + ("(the dynamic rule: physics.walking: dynamic)" if dynamic else
                f"({s50:.0%} at 50 %)") + f", {static} static-walking failures"]
    if _quantiles(rnd.get("speed_quantiles")) or _quantiles(rnd.get(
            "measured_speed_quantiles")):
        parts.append(format_speeds(rnd, event_spec(gait.event).speed_unit))
    fixed = rep.get("fixed")
    if isinstance(fixed, dict) and isinstance(fixed.get("success_70"), int | float):
        parts.append(f"fixed set {fixed['success_70']:.0%}")
    lo = rep.get("long")
    if isinstance(lo, dict) and "cycles" in lo:
        ratio = lo.get("ratio")
        parts.append(f"{lo['cycles']}-cycle run "
                     + ("FELL" if lo.get("fell") else
                        f"{ratio:.0%}" if isinstance(ratio, int | float) else "?"))
    cycles = rep.get("cycles")
    head = f"robustness ({cycles} cycles per run): " if isinstance(cycles, int) else \
        "robustness: "
    return Robustness(s70, runs, head + "; ".join(parts))


def check_report_robot(rep: dict[str, Any], gait: GaitTable, robot: RobotDescription,
                       where: str, field: str, again: str, command: str) -> None:
    """Refuse a report made on another robot than ``robot`` (model/fingerprint.py's rule
    on the full model fingerprint: the figures are the masses', motor's and contact's). A
    report without ``robot`` (made before reports recorded theirs) is read as made on the
    gait's robot: ``robustness --write`` and ``optimise --recheck`` then refused a gait made
    for another robot than the one in use."""
    made_on = rep.get("robot")
    if made_on is None:
        match = match_robot(gait.robot, robot, "model")
        if not match.ok:
            raise UploadRefused(f"{where}: {field}: records no robot, so it is read as made "
                                f"on the gait's robot (as every report was before reports "
                                f"recorded theirs), {match.problem}: {again} (or {command} "
                                "--force)")
        return
    if not isinstance(made_on, dict) or not isinstance(made_on.get("sha256"), str):
        raise UploadRefused(f"{where}: {field}.robot: must be {{name, sha256}} (the robot it "
                            f"was made on), got {describe_value(made_on)}; make it again: "
                            f"{again}")
    match = match_robot(made_on, robot, "model")
    if not match.ok:
        raise UploadRefused(f"{where}: {field}.robot: {match.problem}: {again} (or {command} "
                            "--force)")


def check_robustness(gait: GaitTable, robot: RobotDescription, min_success: float,
                     command: str = "upload") -> Robustness:
    """Refuse (:class:`UploadRefused`, one line naming the gait, the rule that failed, its
    figures and their bounds, and a fix that can work) a gait whose stored report shows
    less than ``min_success`` of its random robots succeeding under the robot's rule
    (``physics.walking``), or that has no report at all; the line names ``command
    --force``."""
    where = str(gait.source) if gait.source else gait.name
    rob = stored_robustness(gait, robot, command)
    if rob is None:
        raise UploadRefused(
            f"{where}: no robustness report (evaluation.robustness), so it is not shown to walk "
            f"on robots other than the nominal one; make one: "
            f"{robustness_hint(where)} (or {command} --force)")
    if rob.success < min_success:
        raise UploadRefused(f"{where}: {refusal_reason(gait, rob, min_success, robot)}; or "
                            f"{command} --force")
    return rob


def refusal_reason(gait: GaitTable, rob: Robustness, min_success: float,
                   robot: RobotDescription) -> str:
    """Why the gate refuses: the rule that failed (the robot's ``physics.walking``), with
    the report's figures and their bounds, and a fix that can work for it."""
    dynamic = robot.static_bounds.dynamic
    rnd = ((gait.evaluation or {}).get("robustness") or {}).get("random") or {}
    head = (f"success {rob.success:.0%} of {rob.runs} random robots at 70 % of the model's "
            f"speed, below the threshold {min_success:.0%} (--min-success)")
    if dynamic:
        return (f"{head} under the dynamic rule (no fall or fault, >= 70 % of the model's "
                f"speed; physics.walking: dynamic): make it walk on more robots: optimise "
                f"--fitness robust --static ignore --from {gait.name}")
    static = rnd.get("static_failures")
    flight, outside = rnd.get("flight_median"), rnd.get("outside_support_median")
    if isinstance(static, int) and static * 2 >= rob.runs and \
            isinstance(flight, int | float) and isinstance(outside, int | float):
        return (f"{head} under the static rule (the report's premise: no IMU): {static} of "
                f"{rob.runs} break it, median flight {flight:.1%} (bound "
                f"physics.max_flight) and CG outside the loaded support {outside:.1%} (bound "
                f"physics.max_outside_support); a two-group gait cannot meet it (a diagonal "
                f"pair's support is a line): use a crawl (the shipped sprint and rotation, or "
                f"firmware-tools crawl, then optimise --fitness robust --static graded), or "
                f"set physics.walking: dynamic for a robot that balances otherwise")
    return (f"{head} (no fall or fault, static walking, >= 70 % of the model's speed): "
            f"make it walk on more robots: optimise --fitness robust --static graded "
            f"--from {gait.name}")


def gate_verdict(rep: Any, gait: GaitTable, robot: RobotDescription,
                 min_success: float) -> tuple[bool | None, str]:
    """Upload's gate on a robustness report, as one verdict line: ``(True, "verdict: PASS
    …")`` when at least ``min_success`` of its random robots walk (no fall or fault,
    statically by the robot's rule, at >= 70 % of the model's speed), ``False`` (FAIL)
    below it or when the gate cannot read it, ``None`` (NOT JUDGED) for a report with no
    random set (``robustness --random 0``). The line shows the speeds as measured beside
    the rule's count of static failures."""
    rnd = rep.get("random") if isinstance(rep, dict) else None
    if not isinstance(rnd, dict) or not rnd.get("runs"):
        return None, ("verdict: NOT JUDGED (exit 0): no random robots (--random 0), and "
                      "upload's gate judges the random set")
    try:
        rob = read_robustness(rep, gait, robot)
    except UploadRefused as exc:
        return False, f"verdict: FAIL (exit 1): upload's gate cannot read it: {exc}"
    passed = rob.success >= min_success
    static = rnd.get("static_failures")
    m = _quantiles(rnd.get("measured_speed_quantiles"))
    r = _quantiles(rnd.get("measured_ratio_quantiles"))
    measured = ""
    if m is not None:
        measured = (f"; as measured the median robot walks at {m['p50']:.3f} "
                    f"{event_spec(gait.event).speed_unit}"
                    + (f" ({r['p50']:.0%} of the model's)" if r is not None else ""))
    rule = "dynamic rule" if robot.static_bounds.dynamic else "static walking"
    return passed, (
        f"verdict: {'PASS (exit 0)' if passed else 'FAIL (exit 1)'}: upload's gate: "
        f"success {rob.success:.0%} of {rob.runs} random robots (no fall or fault, {rule}, "
        f">= 70 % of the model's speed), {'at least' if passed else 'below'} "
        f"--min-success {min_success:.0%}; {static} of {rob.runs} break the static-walking "
        f"rule{measured}")


def upload(path: str | Path, robot: RobotDescription, calibration: Calibration,
           store: Path, min_success: float | None = None) -> StoredGait:
    """Validate and install a gait file; the store is untouched when it is refused.

    The file is read once: the bytes checked are the bytes hashed and installed. The
    index's read-modify-write runs under the store's lock (:func:`store_lock`).
    ``min_success`` (``upload``'s default :data:`DEFAULT_MIN_SUCCESS`; ``None`` here, as
    ``--force``) also asks for a stored robustness report at least that good
    (:func:`check_robustness`), checked after the store's index is read, so a damaged
    index is still the first thing said."""
    path = Path(path)
    content = read_file_bytes(path)
    gait = gait_from_dict(parse_yaml(content, path), path, robot)
    ev = check_gait_for_upload(gait, robot, calibration)
    digest = hashlib.sha256(content).hexdigest()
    entry = StoredGait(gait.name, f"{gait.name}.yaml", digest, gait.event, ev["score"],
                       dt.datetime.now(dt.UTC).replace(microsecond=0).isoformat())
    with store_lock(store):
        index = read_index(store)
        if min_success is not None:
            check_robustness(gait, robot, min_success)
        for other in index:
            if other != gait.name and other.lower() == gait.name.lower():
                raise UploadRefused(f"{path}: name {gait.name!r} differs from the installed "
                                    f"{other!r} only by case (one file on some file "
                                    "systems); choose another name")
        if gait.name not in index and len(index) >= MAX_ENTRIES:
            raise UploadRefused(f"{store}: holds {len(index)} gaits, the most a store may; "
                                "remove some first")
        try:
            atomic_write_bytes(store / entry.file, content)
            index[gait.name] = entry
            write_index(store, index)
        except OSError as exc:
            raise UserError(f"{store}: cannot write the store: {exc.strerror or exc}") from None
    return entry


@contextlib.contextmanager
def store_lock(store: Path, shared: bool = False,
               timeout: float = LOCK_TIMEOUT) -> Iterator[None]:
    """Hold the store's lock (``STORE/.lock``, fcntl.flock): exclusive to change the index,
    shared to read an entry and its file as one consistent pair.

    A separate lock file, not the index: the index is replaced by a rename, so a lock
    on it would be on a file that no longer is the index. A shared lock on a store that
    cannot be written (read-only medium) is skipped: nobody can change it then either."""
    fd = None
    try:
        if not shared:
            store.mkdir(parents=True, exist_ok=True)
        fd = os.open(store / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        if not shared:
            raise UserError(f"{store}: cannot use the gait store: {exc.strerror or exc}") from None
    if fd is None:
        yield
        return
    try:
        mode = fcntl.LOCK_SH if shared else fcntl.LOCK_EX
        deadline = time.monotonic() + timeout
        while True:
            try:
                fcntl.flock(fd, mode | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > deadline:
                    raise UserError(f"{store}: the gait store is locked by another process "
                                    f"(waited {timeout:g} s); try again when it is done") from None
                time.sleep(0.01)
        try:
            yield
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


def read_index(store: Path) -> dict[str, StoredGait]:
    """The store's index, validated (a missing index is an empty store)."""
    p = store / INDEX
    try:
        if not p.exists() and not p.is_symlink():
            return {}
    except OSError:
        pass  # read_file_bytes says what is wrong
    return index_from_dict(parse_yaml(read_file_bytes(p), p), p)


def index_from_dict(data: Any, path: str | Path | None = None) -> dict[str, StoredGait]:
    """Validate a parsed index: every failure is one line naming the entry and field."""
    r = Reader(path)
    if data is None:
        raise r.fail(None, f"empty; a store index starts `format: {STORE_FORMAT}` and lists "
                     "`gaits:`; restore it, or upload the gaits again into a new store")
    data = r.mapping(data, None)
    r.only_keys(data, ("format", "gaits"), None)
    fmt = r.key(data, "format", None)
    if fmt != STORE_FORMAT:
        raise r.fail("format", f"expected {STORE_FORMAT!r}, got {describe_value(fmt)}")
    gaits = r.mapping(r.key(data, "gaits", None), "gaits")
    if len(gaits) > MAX_ENTRIES:
        raise r.fail("gaits", f"lists {len(gaits)} gaits; at most {MAX_ENTRIES} are accepted")
    out: dict[str, StoredGait] = {}
    for name, e in gaits.items():
        if not isinstance(name, str):
            raise r.fail(f"gaits.{name!s:.40}", "a gait name must be text")
        field = f"gaits.{name:.64}"
        problem = name_problem(name)
        if problem:
            raise r.fail(field, problem)
        e = r.mapping(e, field)
        r.only_keys(e, ("file", "sha256", "event", "score", "installed"), field)
        file = r.string(r.key(e, "file", field), f"{field}.file")
        if file != f"{name}.yaml":
            raise r.fail(f"{field}.file", f"{file[:80]!r}: an entry may only name its own file "
                         f"{name}.yaml inside the store")
        sha = r.key(e, "sha256", field)
        if not isinstance(sha, str) or not _SHA256.fullmatch(sha):
            raise r.fail(f"{field}.sha256", f"must be 64 lowercase hex digits, got "
                         f"{describe_value(sha)}")
        event = r.key(e, "event", field)
        if not isinstance(event, str) or event not in EVENT_NAMES:
            raise r.fail(f"{field}.event", f"must be one of {', '.join(EVENT_NAMES)}, got "
                         f"{describe_value(event)}")
        score = e.get("score")
        if score is not None:
            score = r.number(score, f"{field}.score", lo=-1e6, hi=1e6)
        installed = e.get("installed") or ""
        if installed:
            installed = r.string(installed, f"{field}.installed", max_len=64)
        out[name] = StoredGait(name, file, sha, event, score, installed)
    return out


def write_index(store: Path, index: dict[str, StoredGait]) -> None:
    """Write the index atomically (call under :func:`store_lock`)."""
    data = {"format": STORE_FORMAT, "gaits": {
        n: {"file": e.file, "sha256": e.sha256, "event": e.event, "score": e.score,
            "installed": e.installed} for n, e in sorted(index.items())}}
    atomic_write_text(store / INDEX, dump_yaml(data))


def is_file_argument(arg: str) -> bool:
    """True when a gait argument names a file rather than a store entry: it holds a path
    separator (``./sprint``, ``gaits/x``) or ends in ``.yaml`` / ``.yml``. A bare name is
    always the store's gait, whatever files the current folder holds."""
    seps = {"/", os.sep} | ({os.altsep} if os.altsep else set())
    return any(c in arg for c in seps) or Path(arg).suffix.lower() in (".yaml", ".yml")


def resolve(name_or_path: str, store: Path, robot: RobotDescription) -> GaitTable:
    """A gait by store name, or a gait file (see :func:`is_file_argument`); a stored file
    must still match the sha256 recorded at upload (checked on the bytes then parsed)."""
    if is_file_argument(name_or_path):
        p = Path(name_or_path)
        return gait_from_dict(parse_yaml(read_file_bytes(p), p), p, robot)
    problem = name_problem(name_or_path)
    if problem:
        raise UserError(f"gait {problem}; a file is given as ./FILE or FILE.yaml")
    with store_lock(store, shared=True):
        index = read_index(store)
        if name_or_path not in index:
            known = ", ".join(sorted(index)) or "none"
            raise UserError(f"no gait {name_or_path!r} in the store {store} (installed: "
                            f"{known}); give a file (./FILE or FILE.yaml) or `firmware-tools "
                            "upload` it first")
        e = index[name_or_path]
        f = store / e.file
        try:
            content = read_file_bytes(f)
        except FileFormatError as exc:
            raise UserError(f"store entry {name_or_path!r}: {exc}; upload it again") from None
    if hashlib.sha256(content).hexdigest() != e.sha256:
        raise UserError(f"{f}: content does not match the sha256 recorded at upload; "
                        "upload it again")
    gait = gait_from_dict(parse_yaml(content, f), f, robot)
    if gait.name != e.name:
        raise UserError(f"{f}: holds gait {gait.name!r}, not {e.name!r}; upload it again")
    return gait
