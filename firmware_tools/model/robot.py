"""RobotDescription: the robot's geometry, masses, motor model and tolerances (SPEC §1).

Robot configuration lives in YAML apart from code (``gaits/robot.yaml`` is the
default robot of SPEC §1); every command takes ``--robot FILE``. The
description has stable content fingerprints (sha256): the full model's, the
geometry's (what a gait's waypoints mean) and the servo map's with the geometry
(what a calibration means). Files record the ones they depend on, and
:mod:`firmware_tools.model.fingerprint` says whether one made for another robot
can be used on this one.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from firmware_tools.io.errors import FileFormatError
from firmware_tools.io.fileio import load_yaml
from firmware_tools.io.paths import ROBOT_FILE, packaged, robot_file, robot_folder
from firmware_tools.io.schema import Reader, describe_value
from firmware_tools.model.hardware import (
    ActuatorModel,
    ServoMap,
    actuator_from_dict,
    default_servo_map,
    servo_map_from_dict,
)

ROBOT_FORMAT = "firmware-tools/robot@1"
#: The conventions the geometry fingerprint is read in (SPEC §1's frames, the knee branch):
#: a new one would change every geometry fingerprint, a new robot format would not.
GEOMETRY_FINGERPRINT = "firmware-tools/geometry@1"
#: Likewise for the calibration fingerprint (``raw = sign·q + offset`` per joint).
CALIBRATION_FINGERPRINT = "firmware-tools/servo-geometry@1"

#: The default robot of SPEC §1, shipped as package data.
DEFAULT_ROBOT_PATH = packaged(ROBOT_FILE)

# Field layout of the YAML file: section -> keys (SPEC §1 names).
_SECTIONS: dict[str, tuple[str, ...]] = {
    "geometry": ("l1", "l2", "l3", "r1", "r2", "alpha"),
    "mass": ("m_body", "m_motor"),
    "motor": ("v_m", "q_min", "q_max"),
    "contact": ("r_e", "d_zs", "z_tol", "level_tol", "slip_tol"),
    "simulation": ("dt", "t_max"),
}
#: Plausible physical bounds per field, (low, high, unit): a value outside is a typo (a
#: length in mm, a mass in g) or nonsense (``l1: 1e308``, ``dt: 1e-9``), refused with one
#: line. Stated in docs/FORMATS.md; low bounds are exclusive where the field must be > 0.
BOUNDS: dict[str, tuple[float, float, str]] = {
    "l1": (0.0, 1.0, "m"), "l2": (0.0, 1.0, "m"), "l3": (0.0, 1.0, "m"),
    "r1": (0.0, 1.0, "m"), "r2": (0.0, 1.0, "m"),
    "alpha": (0.0, math.pi / 2, "rad"),
    "m_body": (0.0, 100.0, "kg"), "m_motor": (0.0, 10.0, "kg"),
    "v_m": (0.0, 100.0, "rad/s"),
    "q_min": (-2 * math.pi, 2 * math.pi, "rad"), "q_max": (-2 * math.pi, 2 * math.pi, "rad"),
    "r_e": (0.0, 0.1, "m"), "d_zs": (0.0, 0.1, "m"), "z_tol": (0.0, 0.1, "m"),
    "level_tol": (0.0, 0.1, "m"), "slip_tol": (0.0, 0.1, "m"),
    "dt": (1e-4, 0.1, "s"), "t_max": (0.0, 60.0, "s"),
}
#: What to do about a field missing from a section that is given (a file cut short, or a
#: field left out): every field of the model sections is required.
COMPLETE_FILE = ("compare with firmware_tools/data/robot.yaml (`firmware-tools init DIR` "
                 "writes a complete robot.yaml to start from)")
#: Why ``geometry.alpha`` lies in [0, π/2] (SPEC §1: the front-left leg's yaw from x; the
#: other legs mirror it): 0 points the legs along x, π/2 straight out sideways. Below 0 the
#: left legs point right, across the body; above π/2 the front legs point back at the rear
#: legs.
ALPHA_RANGE = ("alpha is the front-left leg's yaw from the x axis (SPEC §1): 0 points the "
               "legs along x, π/2 straight out sideways; below 0 the left legs would point "
               "right, across the body, above π/2 the front legs back at the rear ones")
# Hardware sections (firmware_tools.model.hardware), kept as given and read on demand.
_OPEN_SECTIONS = ("servos", "actuator", "runtime", "randomise", "links", "physics")
#: The static-walking rule's bounds (``physics:`` section, SPEC §6c): the largest fraction
#: of a physics run's gait ticks with no foot loaded, and with the CG more than ``d_zs``
#: outside the loaded feet's support. Outside the hash: they judge a physics run, they
#: do not change what a gait does in the model.
STATIC_DEFAULTS: dict[str, float] = {"max_flight": 0.02, "max_outside_support": 0.05}
#: ``physics.walking``: the rule upload's gate applies (static, the default, or dynamic).
WALKING_RULES = ("static", "dynamic")
#: The links of a leg the ``links:`` section may weigh, with the geometry field of their
#: length (the foot has none: its mass sits at the foot sphere's centre).
LINKS: dict[str, str | None] = {"coxa": "l1", "femur": "l2", "tibia": "l3", "foot": None}
#: Heaviest link accepted (kg): more is a typo (grams for kilograms).
MAX_LINK_MASS = 10.0


@dataclass(frozen=True)
class LinkMass:
    """One link's own mass (kg) and where its centre sits along it (m from its joint)."""

    mass: float = 0.0
    com: float = 0.0


@dataclass(frozen=True)
class LinkMasses:
    """The links' own masses (``links:`` section), per leg the same. Only the MuJoCo
    physics uses them: the kinematic model's CoG (SPEC §3) keeps its point masses at the
    motors, so the robot hash and every gait stay as they are (docs/DECISIONS.md)."""

    coxa: LinkMass = LinkMass()
    femur: LinkMass = LinkMass()
    tibia: LinkMass = LinkMass()
    foot: LinkMass = LinkMass()

    @property
    def per_leg(self) -> float:
        return self.coxa.mass + self.femur.mass + self.tibia.mass + self.foot.mass


@dataclass(frozen=True)
class StaticBounds:
    """The static-walking rule's bounds (``physics:`` section; fractions of the ticks), and
    which rule upload's gate applies (``physics.walking``)."""

    max_flight: float = STATIC_DEFAULTS["max_flight"]
    max_outside_support: float = STATIC_DEFAULTS["max_outside_support"]
    #: ``static`` (the report's premise, §4: no IMU, so the CG over the support at every
    #: instant) or ``dynamic`` (a robot that balances otherwise: the gate asks for no fall,
    #: no fault and 70 % of the model's speed, and not the static rule).
    walking: str = "static"

    @property
    def dynamic(self) -> bool:
        return self.walking == "dynamic"


@dataclass(frozen=True)
class RobotDescription:
    """Everything the model needs to know about one robot (SI units, radians)."""

    name: str
    l1: float
    l2: float
    l3: float
    r1: float
    r2: float
    alpha: float
    m_body: float
    m_motor: float
    v_m: float
    q_min: tuple[float, float, float]
    q_max: tuple[float, float, float]
    r_e: float
    d_zs: float
    z_tol: float
    level_tol: float
    slip_tol: float
    dt: float
    t_max: float
    extra: dict[str, Any] = field(default_factory=dict, compare=False)
    source: Path | None = field(default=None, compare=False)

    # ----------------------------------------------------------------- frames
    @cached_property
    def mounts(self) -> np.ndarray:
        """Hip mount ``M_L`` of each leg in the robot frame, shape (4, 3)."""
        sx = np.array([1.0, 1.0, -1.0, -1.0])
        sy = np.array([1.0, -1.0, 1.0, -1.0])
        return np.stack([sx * self.r1, sy * self.r2, np.zeros(4)], axis=-1)

    @cached_property
    def yaws(self) -> np.ndarray:
        """Leg-frame yaw ``ψ_L`` about z, shape (4,)."""
        a = self.alpha
        return np.array([a, -a, math.pi - a, -(math.pi - a)])

    @cached_property
    def rotations(self) -> np.ndarray:
        """``Rz(ψ_L)`` per leg, shape (4, 3, 3)."""
        c, s = np.cos(self.yaws), np.sin(self.yaws)
        r = np.zeros((4, 3, 3))
        r[:, 0, 0], r[:, 0, 1] = c, -s
        r[:, 1, 0], r[:, 1, 1] = s, c
        r[:, 2, 2] = 1.0
        return r

    @cached_property
    def transforms(self) -> np.ndarray:
        """Homogeneous leg -> robot transform per leg, shape (4, 4, 4)."""
        t = np.zeros((4, 4, 4))
        t[:, :3, :3] = self.rotations
        t[:, :3, 3] = self.mounts
        t[:, 3, 3] = 1.0
        return t

    @property
    def q_min_array(self) -> np.ndarray:
        return np.array(self.q_min)

    @property
    def q_max_array(self) -> np.ndarray:
        return np.array(self.q_max)

    @property
    def total_mass(self) -> float:
        return self.m_body + 12 * self.m_motor

    # ------------------------------------------------------------------- hash
    def canonical(self) -> dict[str, Any]:
        """The canonical form of the model: every model value, sections in a fixed order.

        Neither the name nor the hardware sections (servo wiring, actuator gains)
        are part of it: they do not change what a gait does in the model."""
        out: dict[str, Any] = {"format": ROBOT_FORMAT}
        for section, keys in _SECTIONS.items():
            out[section] = {k: _canon(getattr(self, k)) for k in keys}
        return out

    @property
    def folder(self) -> Path:
        """The robot folder: where its calibrations and gait store live."""
        return robot_folder(self.source)

    @cached_property
    def servo_map(self) -> ServoMap:
        """Which CAN channel and id drive each joint (default: one channel, ids 1-12)."""
        if "servos" not in self.extra:
            return default_servo_map()
        return servo_map_from_dict(self.extra["servos"], self.source)

    @cached_property
    def actuator(self) -> ActuatorModel:
        """Encodable ranges and gains of the servos (defaults: the MIT protocol's)."""
        return actuator_from_dict(self.extra.get("actuator", {}), self.source, self.servo_map)

    @cached_property
    def links(self) -> LinkMasses:
        """The links' own masses for the physics (default: massless links)."""
        return links_from_dict(self.extra.get("links", {}), self.source, self)

    @cached_property
    def static_bounds(self) -> StaticBounds:
        """The static-walking rule's bounds (default: 2 % flight, 5 % CG outside)."""
        return static_bounds_from_dict(self.extra.get("physics", {}), self.source)

    @cached_property
    def sha256(self) -> str:
        """The full model fingerprint: sha256 of the canonical form as compact sorted JSON
        (stable across formatting). A robustness report is made on it."""
        return _digest(self.canonical())

    def canonical_geometry(self) -> dict[str, Any]:
        """What a gait's joint coordinates mean: the leg lengths and the hip mounts
        (``geometry``), so which foot position a waypoint puts each foot at. Not the joint
        limits (each waypoint is checked against them), masses, motor, contact or time
        step (they change what a gait scores, not where it puts the feet)."""
        return {"format": GEOMETRY_FINGERPRINT,
                "geometry": {k: _canon(getattr(self, k)) for k in _SECTIONS["geometry"]}}

    @cached_property
    def geometry_sha256(self) -> str:
        """The geometry fingerprint (:meth:`canonical_geometry`): what a gait depends on."""
        return _digest(self.canonical_geometry())

    def canonical_calibration(self) -> dict[str, Any]:
        """What ``raw = sign·q + offset`` depends on: which servo drives each joint (its
        channel, CAN id and protocol, in joint order FL q1 … RR q3) and the geometry the
        jig's poses are read in. Not the bitrates, the master id, masses or gains."""
        m = self.servo_map
        servos = [[ch, int(sid), m.protocol_of(i)] for i, (ch, sid) in enumerate(m.joints)]
        return {"format": CALIBRATION_FINGERPRINT,
                "geometry": self.canonical_geometry()["geometry"], "servos": servos}

    @cached_property
    def calibration_sha256(self) -> str:
        """The servo-map + geometry fingerprint: what a calibration depends on."""
        return _digest(self.canonical_calibration())

    def reference(self) -> dict[str, str]:
        """What a gait table records about the robot it was made for."""
        return {"name": self.name, "sha256": self.sha256,
                "geometry_sha256": self.geometry_sha256}

    def calibration_reference(self) -> dict[str, str]:
        """What a calibration records about the robot it was made on."""
        return {"name": self.name, "sha256": self.sha256,
                "calibration_sha256": self.calibration_sha256}


def _digest(canonical: dict[str, Any]) -> str:
    text = json.dumps(canonical, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _canon(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _canon(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_canon(v) for v in value]
    if isinstance(value, (bool, str)) or value is None:
        return value
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    return str(value)


def robot_from_dict(data: Any, path: str | Path | None = None) -> RobotDescription:
    """Build and validate a description from parsed YAML; errors name the field."""
    r = Reader(path)
    data = r.mapping(data, None)
    r.only_keys(data, ("format", "name", *_SECTIONS, *_OPEN_SECTIONS), None)
    fmt = r.key(data, "format", None)
    if fmt != ROBOT_FORMAT:
        raise r.fail("format", f"expected {ROBOT_FORMAT!r}, got {describe_value(fmt)}")
    # The name becomes a file name (<robot folder>/calibration/<name>.yaml): no path in it.
    values: dict[str, Any] = {"name": r.name(r.key(data, "name", None), "name")}
    for section, keys in _SECTIONS.items():
        if section not in data:
            raise r.fail(section, f"missing: a robot description needs the sections "
                         f"{', '.join(_SECTIONS)}; {COMPLETE_FILE}")
        sec = r.mapping(data[section], section)
        r.only_keys(sec, keys, section)
        for k in keys:
            where = f"{section}.{k}"
            if k not in sec:
                raise r.fail(where, f"missing: the {section} section needs every one of "
                             f"{', '.join(keys)}; {COMPLETE_FILE}")
            raw = sec[k]
            lo, hi, unit = BOUNDS[k]
            if k in ("q_min", "q_max"):
                values[k] = r.vector(raw, where, 3, lo=lo, hi=hi, unit=unit)
            elif k == "alpha":
                values[k] = _alpha(r, raw, where)
            elif k == "z_tol" and isinstance(raw, (int, float)) and raw < 0:
                raise r.fail(where, f"must be >= 0, got {raw}: the largest drop (m) of a "
                             "swing foot below the stance feet; 0 is the report's strict "
                             "rule (SPEC §1)")
            else:
                values[k] = r.number(raw, where, positive=k not in ("z_tol", "dt"),
                                     non_negative=True, lo=lo, hi=hi, unit=unit)
    extra = {s: data[s] for s in _OPEN_SECTIONS if s in data}
    for s, v in extra.items():
        r.mapping(v, s)
    _check_consistency(r, values)
    robot = RobotDescription(**values, extra=extra, source=Path(path) if path else None)
    robot.servo_map  # noqa: B018 - validate the hardware sections now, naming their fields
    robot.actuator  # noqa: B018
    robot.links  # noqa: B018
    robot.static_bounds  # noqa: B018
    return robot


def _alpha(r: Reader, raw: Any, where: str) -> float:
    """``geometry.alpha`` in radians, within [0, π/2] (:data:`ALPHA_RANGE` says why)."""
    x = r.number(raw, where)
    if not 0.0 <= x <= math.pi / 2:
        hint = (f"; in degrees? give radians ({x:g}° = {math.radians(x):.4f} rad)"
                if math.pi < x <= 90 else "")
        raise r.fail(where, f"{x:g} rad is outside [0, π/2] rad (0 to 1.5708): "
                     f"{ALPHA_RANGE}{hint}")
    return x


def static_bounds_from_dict(data: Any, path: str | Path | None) -> StaticBounds:
    """The ``physics:`` section: ``max_flight`` and ``max_outside_support``, fractions in
    [0, 1] of a physics run's gait ticks; errors name the field."""
    r = Reader(path)
    sec = r.mapping(data, "physics")
    r.only_keys(sec, (*STATIC_DEFAULTS, "walking"), "physics")
    values = {k: r.number(sec.get(k, default), f"physics.{k}", non_negative=True, lo=0.0,
                          hi=1.0)
              for k, default in STATIC_DEFAULTS.items()}
    walking = sec.get("walking", "static")
    if walking not in WALKING_RULES:
        raise r.fail("physics.walking", f"must be one of {', '.join(WALKING_RULES)} (static: "
                     "the report's premise, the CG over the support at every instant; "
                     f"dynamic: the robot balances otherwise), got {describe_value(walking)}")
    return StaticBounds(**values, walking=walking)


def links_from_dict(data: Any, path: str | Path | None, robot: RobotDescription) -> LinkMasses:
    """The ``links:`` section: per link ``{mass: kg, com: m along the link from its
    joint}`` (the foot: ``{mass}``, at the foot's centre); errors name the field."""
    r = Reader(path)
    sec = r.mapping(data, "links")
    r.only_keys(sec, LINKS, "links")
    out = {}
    for name, length_field in LINKS.items():
        where = f"links.{name}"
        if name not in sec:
            if not sec:  # `links: {}`: massless links, as if the section were not there
                continue
            # A links section weighs every link: one left out would be massless silently.
            raise r.fail(where, f"missing: a links section weighs every one of "
                         f"{', '.join(LINKS)}; give it (`{name}: {{mass: 0}}` for a "
                         "massless one)")
        entry = r.mapping(sec[name], where)
        r.only_keys(entry, ("mass", "com") if length_field else ("mass",), where)
        mass = r.number(r.key(entry, "mass", where), f"{where}.mass", non_negative=True,
                        lo=0.0, hi=MAX_LINK_MASS, unit="kg")
        com = 0.0
        if length_field:
            length = getattr(robot, length_field)
            com = r.number(entry.get("com", length / 2), f"{where}.com", lo=0.0, hi=length,
                           unit=f"m (from the joint along {length_field})")
        out[name] = LinkMass(mass, com)
    return LinkMasses(**out)


def _check_consistency(r: Reader, v: dict[str, Any]) -> None:
    for j, (lo, hi) in enumerate(zip(v["q_min"], v["q_max"], strict=True)):
        if not lo < hi:
            raise r.fail(f"motor.q_min[{j}]", f"must be below motor.q_max[{j}] ({lo} >= {hi})")
    if not v["d_zs"] < v["r_e"]:
        raise r.fail("contact.d_zs", f"must be below contact.r_e (SPEC §6), got {v['d_zs']}")
    if not v["t_max"] > v["dt"]:
        raise r.fail("simulation.t_max", "must be longer than simulation.dt")
    if v["q_min"][2] < 0 or v["q_max"][2] > math.pi:
        # The knee branch k = +1 gives q3 = acos(c3) in [0, pi]: outside it the
        # IK could never return the joint values, so IK(FK(q)) = q would fail.
        raise r.fail("motor.q_min[2]", "q3 limits must lie in [0, pi] (knee branch k = +1)")


def load_robot(path: str | os.PathLike[str] | None = None) -> RobotDescription:
    """Load a robot description; ``None`` picks one as :func:`~firmware_tools.io.paths.robot_file`
    says (``./robot.yaml``, ``$FIRMWARE_TOOLS_ROBOT``, the user's folder, the default)."""
    p = robot_file(path)
    try:
        if p.is_dir():
            raise FileFormatError(p, None,
                                  "is a directory, expected a robot description YAML file")
    except OSError:
        pass  # load_yaml says what is wrong with it
    return robot_from_dict(load_yaml(p), p)

