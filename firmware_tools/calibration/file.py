"""The calibration file: per joint ``raw = sign·q + offset`` (model angle q, servo angle raw).

This module is the one place in the code where model angles become servo
angles and back. The emulated robot's hidden mounting uses the same file shape::

    format: firmware-tools/calibration@1
    robot: {name: default, sha256: ..., calibration_sha256: ...}
    legs:
      FL: {offset: [o1, o2, o3], sign: [1, -1, 1]}
      FR: {...}
      RL: {...}
      RR: {...}
    report: {...}     # residuals per mark, date, jig, tool version
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from firmware_tools import JOINTS, LEGS
from firmware_tools.io.errors import UserError
from firmware_tools.io.fileio import atomic_write_text, dump_yaml, load_yaml
from firmware_tools.io.schema import Reader, describe_value, name_problem
from firmware_tools.model.fingerprint import match_robot, read_reference, warn_other_robot
from firmware_tools.model.robot import RobotDescription

CALIBRATION_FORMAT = "firmware-tools/calibration@1"
#: Largest offset a calibration may hold, rad (two turns): beyond it the file is damaged.
#: Whether the joint range still fits the servo's encodable range is checked where the
#: actuator is known (upload, run). docs/FORMATS.md.
MAX_OFFSET = 4 * np.pi


@dataclass(frozen=True)
class Calibration:
    """Offsets (rad) and signs (+1 / -1) per joint, shaped (leg, joint) = (4, 3)."""

    offset: np.ndarray
    sign: np.ndarray
    robot: dict[str, Any] | None = None
    report: dict[str, Any] | None = None
    source: Path | None = field(default=None, compare=False)

    @classmethod
    def identity(cls, robot: RobotDescription | None = None) -> Calibration:
        return cls(np.zeros((4, 3)), np.ones((4, 3), dtype=int),
                   robot.calibration_reference() if robot else None)

    def to_raw(self, q: np.ndarray) -> np.ndarray:
        """Model angles (..., 4, 3) -> raw servo angles: ``sign·q + offset``."""
        return self.sign * np.asarray(q, dtype=float) + self.offset

    def to_model(self, raw: np.ndarray) -> np.ndarray:
        """Raw servo angles (..., 4, 3) -> model angles: ``sign·(raw - offset)``."""
        return self.sign * (np.asarray(raw, dtype=float) - self.offset)

    def velocity_to_raw(self, dq: np.ndarray) -> np.ndarray:
        """Model joint velocities -> servo velocities: ``sign·dq``."""
        return self.sign * np.asarray(dq, dtype=float)

    def torque_to_raw(self, tau: np.ndarray) -> np.ndarray:
        """Model joint torques -> servo torques: ``sign·tau`` (a turned servo pushes back)."""
        return self.sign * np.asarray(tau, dtype=float)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"format": CALIBRATION_FORMAT}
        if self.robot is not None:
            out["robot"] = dict(self.robot)
        out["legs"] = {
            leg: {"offset": [float(v) for v in self.offset[i]],
                  "sign": [int(v) for v in self.sign[i]]}
            for i, leg in enumerate(LEGS)
        }
        if self.report is not None:
            out["report"] = self.report
        return out

    def save(self, path: str | Path) -> Path:
        """Write atomically; a calibration being replaced is kept as ``PATH.bak``."""
        return atomic_write_text(path, dump_yaml(self.to_dict()), backup=True)


def calibration_from_dict(data: Any, path: str | Path | None = None,
                          robot: RobotDescription | None = None) -> Calibration:
    r = Reader(path)
    data = r.mapping(data, None)
    r.only_keys(data, ("format", "robot", "legs", "report"), None)
    fmt = r.key(data, "format", None)
    if fmt != CALIBRATION_FORMAT:
        raise r.fail("format", f"expected {CALIBRATION_FORMAT!r}, got {describe_value(fmt)}")
    ref = None
    warning = None
    if data.get("robot") is not None:
        ref = read_reference(r, data["robot"])
        if robot is not None:
            match = match_robot(ref, robot, "calibration")
            if not match.ok:
                raise r.fail(match.field, str(match.problem))
            warning = match.warning
    legs = r.mapping(r.key(data, "legs", None), "legs")
    r.only_keys(legs, LEGS, "legs")
    offset = np.zeros((4, 3))
    sign = np.zeros((4, 3), dtype=int)
    for i, leg in enumerate(LEGS):
        entry = r.mapping(r.key(legs, leg, "legs"), f"legs.{leg}")
        r.only_keys(entry, ("offset", "sign"), f"legs.{leg}")
        offset[i] = r.vector(r.key(entry, "offset", f"legs.{leg}"), f"legs.{leg}.offset", 3,
                             lo=-MAX_OFFSET, hi=MAX_OFFSET, unit="rad")
        signs = r.key(entry, "sign", f"legs.{leg}")
        if not isinstance(signs, list) or len(signs) != 3:
            got = describe_value(signs)
            raise r.fail(f"legs.{leg}.sign", f"must list 3 signs (1 or -1), got {got}")
        for j, s in enumerate(signs):
            if isinstance(s, bool) or not isinstance(s, (int, float)) or s not in (1, -1):
                raise r.fail(f"legs.{leg}.sign[{j}]",
                             f"{JOINTS[j]}: a sign must be 1 or -1, got {describe_value(s)}")
            sign[i, j] = int(s)
    report = data.get("report")
    if report is not None:
        report = dict(r.mapping(report, "report"))
    if warning:
        warn_other_robot(path or "calibration", warning)
    return Calibration(offset, sign, ref, report, Path(path) if path else None)


def load_calibration(path: str | Path, robot: RobotDescription | None = None) -> Calibration:
    """Read and validate a calibration (with ``robot``: refuse one made for other servos or
    another geometry; model/fingerprint.py's rule)."""
    return calibration_from_dict(load_yaml(path), path, robot)


def default_calibration_path(robot: RobotDescription) -> Path:
    """The robot's current calibration: ``<robot folder>/calibration/<robot name>.yaml``.

    The name is checked again here (the robot file's reader already refuses it) because it
    becomes a path: ``name: ../../x`` must never write outside the robot folder."""
    problem = name_problem(robot.name)
    if problem:
        raise UserError(f"robot name: {problem}")
    return robot.folder / "calibration" / f"{robot.name}.yaml"


def random_mounting(rng: np.random.Generator, robot: RobotDescription | None = None,
                    max_offset: float = np.pi / 2) -> Calibration:
    """A random hidden mounting for the emulated robot: offsets within ±max_offset, random signs."""
    return Calibration(rng.uniform(-max_offset, max_offset, size=(4, 3)),
                       rng.choice([-1, 1], size=(4, 3)),
                       robot.calibration_reference() if robot else None)
