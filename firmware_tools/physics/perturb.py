"""Plausible robots: perturbations of the physics model a gait must walk on.

A gait is good when it walks on many plausible robots, not when it scores on one
simulated trajectory. A :class:`Perturbation` changes what the real robot may differ
in from its description: friction, body and motor masses, a centre-of-gravity
offset, the servos' real gains against the commanded ones, their torque limit, a
command latency, a constant calibration error per joint, MuJoCo's timestep, and the
physical servo's reflected inertia (armature), joint friction and reply latency. The
fixed set is the single perturbations of issue 13 (one thing at a time); random
robots are drawn from the ranges of the robot description's ``randomise:`` section
(defaults below), each from its own seed, so every candidate of an optimisation can
meet the same robots (common random numbers).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from firmware_tools.io.schema import Reader
from firmware_tools.model.robot import RobotDescription
from firmware_tools.physics.model import TIMESTEP


@dataclass(frozen=True)
class Perturbation:
    """One plausible robot, as changes to the nominal one (scales are factors)."""

    label: str = "nominal"
    friction: float = 1.0
    body_mass: float = 1.0
    motor_mass: float = 1.0
    cog: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m, the body's centre of mass
    kp: float = 1.0  # the servos' real position gain / the commanded one
    kd: float = 1.0
    torque: float = 1.0  # torque limit scale
    latency: int = 0  # ticks from a command's send to the servo acting on it
    calibration: tuple[float, ...] = field(default=(0.0,) * 12)  # rad, per joint
    timestep: float = TIMESTEP
    armature: float = 1.0  # reflected inertia scale
    joint_friction: float = 1.0  # joint friction scale (Coulomb and viscous together)
    reply_latency: int = 0  # ticks on top of the servo's own

    def robot(self, robot: RobotDescription) -> RobotDescription:
        """The robot with this perturbation's masses (geometry and everything else kept)."""
        return dataclasses.replace(robot, m_body=robot.m_body * self.body_mass,
                                   m_motor=robot.m_motor * self.motor_mass)

    def model_options(self, robot: RobotDescription) -> dict[str, Any]:
        """Keyword arguments of :class:`~firmware_tools.physics.model.PhysicsModel`."""
        from firmware_tools.physics.model import FRICTION

        return {"friction": FRICTION * self.friction, "timestep": self.timestep,
                "cog": self.cog, "torque_scale": self.torque, "armature_scale": self.armature,
                "joint_friction_scale": self.joint_friction}

    def bus_options(self) -> dict[str, Any]:
        """Keyword arguments of the plant (and PhysicsBus): the real gains' scales, and the
        command and reply latencies on top of the servo's own."""
        return {"kp_scale": self.kp, "kd_scale": self.kd, "latency": self.latency,
                "reply_latency": self.reply_latency}

    def calibration_error(self) -> np.ndarray:
        """(4, 3) rad: the robot's joints sit this far from where the calibration says."""
        return np.asarray(self.calibration, dtype=float).reshape(4, 3)


NOMINAL = Perturbation()


def fixed_set() -> list[Perturbation]:
    """The single perturbations of issue 13, one thing changed at a time."""
    deg = math.radians(1.0)
    return [
        Perturbation("friction x0.5", friction=0.5),
        Perturbation("friction x0.7", friction=0.7),
        Perturbation("friction x1.5", friction=1.5),
        Perturbation("body mass +20 %", body_mass=1.2),
        Perturbation("body mass -20 %", body_mass=0.8),
        Perturbation("motor mass +30 %", motor_mass=1.3),
        Perturbation("motor mass -30 %", motor_mass=0.7),
        Perturbation("kp x0.5", kp=0.5),
        Perturbation("kp x2", kp=2.0),
        Perturbation("kd x0.5", kd=0.5),
        Perturbation("kd x2", kd=2.0),
        Perturbation("torque limit x0.7", torque=0.7),
        Perturbation("1 tick of command latency", latency=1),
        Perturbation("CoG 1 cm forward", cog=(0.01, 0.0, 0.0)),
        Perturbation("CoG 1 cm left", cog=(0.0, 0.01, 0.0)),
        Perturbation("timestep 0.5 ms", timestep=0.0005),
        Perturbation("calibration +1 deg on every joint", calibration=(deg,) * 12),
        Perturbation("armature x2", armature=2.0),
        Perturbation("joint friction x2", joint_friction=2.0),
        Perturbation("1 tick of reply latency", reply_latency=1),
    ]


def tiny_set(n: int = 8, seed: int = 1) -> list[Perturbation]:
    """Gains within ±5 % and friction within ±2 %: a result that moves by half under these
    is not a result."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        kp, kd = rng.uniform(0.95, 1.05, size=2)
        fr = rng.uniform(0.98, 1.02)
        out.append(Perturbation(f"tiny {i}", friction=float(fr), kp=float(kp), kd=float(kd)))
    return out


#: Ranges of the random robots: ``name: [low, high]`` (a factor, or an absolute value for
#: cog (m), latency (ticks, integers), calibration (rad, per joint, symmetric) and the
#: timestep choices). The robot description's ``randomise:`` section overrides them.
DEFAULT_RANGES: dict[str, Any] = {
    "friction": [0.6, 1.4],
    "body_mass": [0.85, 1.15],
    "motor_mass": [0.8, 1.2],
    "cog": [-0.008, 0.008],
    "kp": [0.8, 1.25],
    "kd": [0.7, 1.4],
    "torque": [0.75, 1.0],
    "latency": [0, 1],
    "calibration": [-0.01, 0.01],
    "timestep": [0.001, 0.0005],
    "armature": [0.7, 1.5],
    "joint_friction": [0.5, 2.0],
}


def ranges_from(robot: RobotDescription) -> dict[str, Any]:
    """The random robots' ranges: the defaults, overridden by ``randomise:``."""
    r = Reader(robot.source)
    raw = robot.extra.get("randomise") or {}
    sec: Mapping[str, Any] = r.mapping(raw, "randomise")
    r.only_keys(sec, DEFAULT_RANGES, "randomise")
    out = dict(DEFAULT_RANGES)
    for key, value in sec.items():
        if key == "timestep":
            if not isinstance(value, list) or not value:
                raise r.fail("randomise.timestep", "must list the timesteps to choose from")
            out[key] = [r.number(v, f"randomise.timestep[{i}]", positive=True)
                        for i, v in enumerate(value)]
            continue
        lo, hi = r.vector(value, f"randomise.{key}", 2)
        if lo > hi:
            raise r.fail(f"randomise.{key}", f"needs low <= high, got [{lo}, {hi}]")
        out[key] = [lo, hi]
    return out


def random_robot(ranges: Mapping[str, Any], seed: int, index: int) -> Perturbation:
    """Random robot ``index`` of the set seeded ``seed``: the same draw whoever asks."""
    rng = np.random.default_rng([seed, index])

    def u(key: str) -> float:
        lo, hi = ranges[key]
        return float(rng.uniform(lo, hi))

    lat_lo, lat_hi = (int(v) for v in ranges["latency"])
    cog = tuple(u("cog") for _ in range(3))
    cal = tuple(u("calibration") for _ in range(12))
    p = Perturbation(
        f"random {seed}/{index}", friction=u("friction"), body_mass=u("body_mass"),
        motor_mass=u("motor_mass"), cog=(cog[0], cog[1], 0.25 * cog[2]), kp=u("kp"),
        kd=u("kd"), torque=u("torque"), latency=int(rng.integers(lat_lo, lat_hi + 1)),
        calibration=cal, timestep=float(rng.choice(ranges["timestep"])))
    # Drawn after the others, so the robots drawn before these fields existed stay the same.
    return dataclasses.replace(p, armature=u("armature"), joint_friction=u("joint_friction"))


def random_set(robot: RobotDescription, n: int, seed: int) -> list[Perturbation]:
    ranges = ranges_from(robot)
    return [random_robot(ranges, seed, i) for i in range(n)]
