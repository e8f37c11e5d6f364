"""Could a real robot do what the physics did? Feasibility figures of a physics run.

A gait can walk in MuJoCo by asking the servos for what no servo gives, or by hopping
and skating: these figures say how close a run came to the servos' limits and how it
met the ground. Sampled after every MuJoCo step (impacts last milliseconds, shorter
than a control period) while the gait runs:

- **peak torque ratio**: the largest ``|tau| / available torque at that speed`` over
  joints and time, the available torque being the torque-speed line capped by the
  torque limit in the torque's direction (``ActuatorModel.available_torque``, at the
  speed the step started from: the force range the plant gave it); 1.0 means a servo was
  at its limit (the plant clamps there), beside the peak ``|tau|`` and the fraction of
  joint-samples at the limit;
- **peak joint speed** (and the 95th percentile of the fastest joint), rad/s, against
  the servo's no-load speed;
- **airborne**: the fraction of time with no foot on the ground;
- **stance slip speed**: the horizontal speed of the feet touching the ground, median
  and max (m/s);
- **impact**: the peak total vertical contact force over the robot's weight (1.0
  standing still).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from firmware_tools.physics.model import PhysicsModel

#: A joint-sample at this fraction of its available torque or more counts as saturated.
SATURATED = 0.999


@dataclass
class FeasibilityFigures:
    peak_torque: float  # N·m, largest |tau| of any joint
    peak_torque_ratio: float  # largest |tau| / available torque at that speed
    saturated: float  # fraction of joint-samples at the torque-speed limit
    peak_joint_speed: float  # rad/s, largest |dq| of any joint
    joint_speed_p95: float  # rad/s, 95th percentile of the fastest joint's |dq|
    no_load_speed: float  # rad/s, the servo's (for comparison)
    airborne: float  # fraction of the time with no foot on the ground
    slip_median: float  # m/s, horizontal speed of grounded feet, median
    slip_max: float  # m/s, and max
    impact: float  # peak total vertical contact force / robot weight
    samples: int  # MuJoCo steps sampled

    def to_dict(self) -> dict:
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in asdict(self).items()}

    def format(self) -> str:
        return (f"feasibility: peak torque {self.peak_torque:.2f} N·m = "
                f"{self.peak_torque_ratio:.0%} of the torque-speed line (at the limit "
                f"{self.saturated:.1%} of the time); peak joint speed "
                f"{self.peak_joint_speed:.2f} rad/s (p95 {self.joint_speed_p95:.2f}; no-load "
                f"{self.no_load_speed:.2f}); no foot down {self.airborne:.1%} of the time; "
                f"stance slip {self.slip_median:.3f} m/s median, {self.slip_max:.3f} max; "
                f"impact {self.impact:.2f}x the robot's weight")


class Feasibility:
    """Accumulates the figures; call :meth:`step` after each MuJoCo step (the plant's
    ``observer``) while :attr:`active`."""

    def __init__(self, pm: PhysicsModel, data: object) -> None:
        self.pm, self.d = pm, data
        self.servo = pm.servo
        self.dt = float(pm.model.opt.timestep)
        self.weight = float(pm.model.body_mass.sum()) * float(np.linalg.norm(pm.model.opt.gravity))
        self.active = False
        # The foot geoms' ids -> foot index, for the contact list.
        self._foot_of = {int(g): i for i, g in enumerate(pm.foot_geoms)}
        self._prev_feet: np.ndarray | None = None
        self.n = 0
        self.airborne_steps = 0
        self.peak_tau = 0.0
        self.peak_ratio = 0.0
        self.saturated_samples = 0
        self.peak_speed = 0.0
        self.fastest: list[float] = []  # per step, the fastest joint's |dq|
        self.slips: list[float] = []  # per grounded foot and step, m/s
        self.peak_force = 0.0
        self.impulse = 0.0  # N·s, total vertical contact impulse while active

    def vertical_forces(self) -> np.ndarray:
        """Vertical contact force on each foot now (N, (4,)), from mj_contactForce."""
        mj, m, d = self.pm.mujoco, self.pm.model, self.d
        out = np.zeros(4)
        f6 = np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            foot = self._foot_of.get(g1, self._foot_of.get(g2))
            if foot is None:
                continue
            mj.mj_contactForce(m, d, i, f6)
            # The force in the contact frame (rows: normal, two tangents), to world; it acts
            # on geom2 from geom1 along the normal (from geom1 to geom2). Its z written out:
            # ``frame.T @ f`` goes through BLAS, whose rounding depends on the CPU's kernel
            # (FMA or not), and the fast evaluator's compiled sampling does the same sum.
            fr = c.frame
            z = fr[2] * f6[0] + fr[5] * f6[1] + fr[8] * f6[2]
            out[foot] += abs(z) if g1 == self.pm.floor or g2 == self.pm.floor else 0.0
        return out

    def step(self) -> None:
        """Sample the state after one MuJoCo step."""
        if not self.active:
            self._prev_feet = None
            return
        pm, d = self.pm, self.d
        self.n += 1
        w = d.qvel[pm.dof_adr]
        tau = d.actuator_force[pm.act]
        # The torque-speed line at the speed the step started from: the force range the
        # plant set for it (so a clamped servo is at exactly 1.0).
        fr = pm.model.actuator_forcerange[pm.act]
        avail = np.where(tau >= 0, fr[:, 1], -fr[:, 0])
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(np.abs(tau) > 0, np.abs(tau) / np.maximum(avail, 1e-12), 0.0)
        self.peak_ratio = max(self.peak_ratio, float(ratio.max()))
        self.saturated_samples += int(np.count_nonzero(ratio >= SATURATED))
        self.peak_tau = max(self.peak_tau, float(np.abs(tau).max()))
        fastest = float(np.abs(w).max())
        self.peak_speed = max(self.peak_speed, fastest)
        self.fastest.append(fastest)
        fz = self.vertical_forces()
        down = fz > 0.0
        if not down.any():
            self.airborne_steps += 1
        total = float(fz.sum())
        self.peak_force = max(self.peak_force, total)
        self.impulse += total * self.dt
        feet = d.site_xpos[pm.foot_sites][:, :2].copy()
        if self._prev_feet is not None:
            speed = np.hypot(*(feet - self._prev_feet).T) / self.dt
            self.slips.extend(speed[down].tolist())
        self._prev_feet = feet

    def figures(self) -> FeasibilityFigures:
        n = max(self.n, 1)
        return FeasibilityFigures(
            peak_torque=self.peak_tau, peak_torque_ratio=self.peak_ratio,
            saturated=self.saturated_samples / (12 * n), peak_joint_speed=self.peak_speed,
            joint_speed_p95=float(np.percentile(self.fastest, 95)) if self.fastest else 0.0,
            no_load_speed=float(self.servo.no_load_speed),
            airborne=self.airborne_steps / n,
            slip_median=float(np.median(self.slips)) if self.slips else 0.0,
            slip_max=float(np.max(self.slips)) if self.slips else 0.0,
            impact=self.peak_force / self.weight if self.weight > 0 else math.nan,
            samples=self.n)

    def result_fields(self) -> dict[str, float]:
        """The figures :class:`~firmware_tools.physics.check.PhysicsResult` carries."""
        f = self.figures()
        return {k: getattr(f, k) for k in RESULT_FIELDS}


#: The figures a physics result carries (its fields of the same names).
RESULT_FIELDS = ("peak_torque", "peak_torque_ratio", "saturated", "peak_joint_speed",
                 "joint_speed_p95", "airborne", "slip_median", "slip_max", "impact")


#: The convergence bar: a gait's speed (and ratio) at half the timestep within this of the
#: speed at the model's timestep, relative.
CONVERGENCE_TOL = 0.10


@dataclass
class Convergence:
    """A physics result at the model's timestep and at half of it (issue 13): a result
    that moves by more than :data:`CONVERGENCE_TOL` is the integrator's, not the gait's."""

    timestep: float
    coarse: object  # PhysicsResult at ``timestep``
    fine: object  # PhysicsResult at ``timestep / 2``

    @property
    def speed_diff(self) -> float:
        """|fine - coarse| / |coarse| of the speed (inf when the coarse speed is 0)."""
        a, b = self.coarse.speed, self.fine.speed
        return abs(b - a) / abs(a) if a else math.inf

    @property
    def ratio_diff(self) -> float:
        a, b = self.coarse.ratio, self.fine.ratio
        return abs(b - a) / abs(a) if a and math.isfinite(a) else math.inf

    @property
    def passed(self) -> bool:
        return (not self.coarse.fell and not self.fine.fell
                and self.speed_diff <= CONVERGENCE_TOL)

    def to_dict(self) -> dict:
        def fin(v: float) -> float | None:
            return v if math.isfinite(v) else None
        return {"timestep": self.timestep, "coarse": self.coarse.to_dict(),
                "fine": self.fine.to_dict(), "speed_diff": fin(self.speed_diff),
                "ratio_diff": fin(self.ratio_diff), "tolerance": CONVERGENCE_TOL,
                "passed": self.passed}

    def format(self) -> str:
        unit = "rad/s" if self.coarse.event == "rotation" else "m/s"
        verdict = "converged" if self.passed else "NOT converged"
        fell = "".join(f" ({name} FELL)" for name, r in (("coarse", self.coarse),
                                                        ("fine", self.fine)) if r.fell)
        return (f"convergence: timestep {self.timestep * 1000:g} ms speed "
                f"{self.coarse.speed:+.4f} {unit} ({self.coarse.ratio:.0%}), "
                f"{self.timestep * 500:g} ms {self.fine.speed:+.4f} {unit} "
                f"({self.fine.ratio:.0%}): speed differs by {self.speed_diff:.1%} "
                f"(bar {CONVERGENCE_TOL:.0%}): {verdict}{fell}")


def convergence(gait: object, robot: object, cycles: int = 20, rate: float = 200.0,
                coarse: object = None) -> Convergence:
    """The gait's physics result at the model's timestep (``coarse`` when already run)
    and at half of it. The contact's time constant (physics/model.py ``SOLREF``) is at
    least twice either step, so only the integration changes between the two."""
    from firmware_tools.physics.check import physics_check
    from firmware_tools.physics.model import TIMESTEP
    from firmware_tools.physics.perturb import Perturbation

    if coarse is None:
        coarse = physics_check(gait, robot, cycles=cycles, rate=rate)
    fine = physics_check(gait, robot, cycles=cycles, rate=rate,
                         perturbation=Perturbation("half timestep", timestep=TIMESTEP / 2))
    return Convergence(TIMESTEP, coarse, fine)
