"""The physics check: play a gait on the MuJoCo model with the runtime's own setpoints.

The runtime (gait engine, motor-model references, reached on joint feedback) drives
a :class:`~firmware_tools.physics.bus.PhysicsBus` on simulated time, so the
physics sees exactly the setpoint stream the robot would. Reported: distance along
the heading and lateral drift (sprint), yaw change (rotation), speed or yaw rate
against the kinematic model's, body roll / pitch extremes, foot slip in stance,
and whether the robot fell (body below half its start height, or tipped past 30°).
Distance, yaw and speed are measured over the whole cycles asked for (the stop
that follows, four feet down, is watched for a fall but not timed); the cycle
time is reported beside the model's, since waiting for the servos' feedback at
each waypoint makes the real cycle longer than the model's ideal motors do.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from firmware_tools.calibration.file import Calibration
from firmware_tools.model import kinematics
from firmware_tools.model.engine import GaitEngine
from firmware_tools.model.events import event_spec
from firmware_tools.model.gait import GaitTable
from firmware_tools.model.robot import RobotDescription
from firmware_tools.physics.bus import PhysicsBus
from firmware_tools.physics.model import PhysicsModel
from firmware_tools.physics.perturb import NOMINAL, Perturbation
from firmware_tools.runtime.loop import RunSummary, Runtime, RuntimeSettings
from firmware_tools.sim.reference import simulate

FALL_HEIGHT = 0.5  # fraction of the start height
PHYSICS_RATIO = 0.7  # a gait passes when its real speed is at least this much of the model's
FALL_TILT = math.radians(30)


@dataclass
class PhysicsResult:
    gait: str
    event: str
    cycles: int
    time: float  # s of gait over those cycles
    cycle_time: float  # s, measured
    model_cycle_time: float  # s, the kinematic model's
    distance: float  # m along the start heading
    drift: float  # m sideways
    yaw: float  # rad, counter-clockwise
    speed: float  # m/s (sprint) or rad/s (rotation), measured
    model_speed: float  # what the kinematic model predicts
    ratio: float  # speed / model_speed
    max_roll: float  # rad
    max_pitch: float
    max_slip: float  # m: largest horizontal travel of a foot during one stance
    fell: bool
    reason: str | None

    def to_dict(self) -> dict:
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in asdict(self).items()}

    def format(self) -> str:
        unit = event_spec(self.event).speed_unit
        return (f"{self.gait}: {'FELL' if self.fell else 'standing'} after {self.cycles} cycles "
                f"({self.time:.2f} s; cycle {self.cycle_time:.3f} s vs model "
                f"{self.model_cycle_time:.3f}); distance {self.distance:+.3f} m, drift "
                f"{self.drift:+.3f} m, yaw {math.degrees(self.yaw):+.1f}°; speed "
                f"{self.speed:+.4f} {unit} vs model {self.model_speed:+.4f} ({self.ratio:.0%}); "
                f"roll ≤ {math.degrees(self.max_roll):.1f}°, pitch ≤ "
                f"{math.degrees(self.max_pitch):.1f}°, stance slip ≤ {self.max_slip * 1000:.1f} mm"
                + (f" [{self.reason}]" if self.reason else ""))


def _rpy(quat: np.ndarray) -> tuple[float, float, float]:
    w, x, y, z = quat
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


class _Observer:
    """A runtime recorder that watches the simulated body and feet (and forwards)."""

    def __init__(self, pm: PhysicsModel, data: object, z0: float, cycles: int,
                 inner: object = None) -> None:
        self.pm, self.d, self.z0, self.inner = pm, data, z0, inner
        self.cycles = cycles
        self.runtime: Runtime | None = None
        self.start: tuple[float, float, float, float] | None = None  # x, y, yaw, t
        self.last = (0.0, 0.0, 0.0, 0.0)  # at the end of the last whole cycle asked for
        self._frozen = False
        self.yaw_unwrapped = 0.0
        self.max_roll = self.max_pitch = self.max_slip = 0.0
        self.stance_start = np.full((4, 2), np.nan)
        self.fell = False
        self.reason: str | None = None

    def tick(self, tick: int, t: float, setpoint: np.ndarray, feedback: np.ndarray,
             grounded: np.ndarray, targets: np.ndarray) -> None:
        d = self.d
        pos = d.xpos[self.pm.torso]
        roll, pitch, yaw = _rpy(d.xquat[self.pm.torso])
        if self.start is None:
            self.start = (float(pos[0]), float(pos[1]), 0.0, t)
            self._prev_yaw = yaw
        dy = (yaw - self._prev_yaw + math.pi) % (2 * math.pi) - math.pi
        self.yaw_unwrapped += dy
        self._prev_yaw = yaw
        if not self._frozen:  # up to the tick that completes the last cycle asked for
            self.last = (float(pos[0]), float(pos[1]), self.yaw_unwrapped, t)
            self._frozen = self.runtime is not None and self.runtime.summary.cycles >= self.cycles
        self.max_roll = max(self.max_roll, abs(roll))
        self.max_pitch = max(self.max_pitch, abs(pitch))
        feet = d.site_xpos[self.pm.foot_sites][:, :2]
        for leg in range(4):
            if grounded[leg]:
                if np.isnan(self.stance_start[leg, 0]):
                    self.stance_start[leg] = feet[leg]
                slip = float(np.hypot(*(feet[leg] - self.stance_start[leg])))
                self.max_slip = max(self.max_slip, slip)
            else:
                self.stance_start[leg] = np.nan
        if not self.fell and (pos[2] < FALL_HEIGHT * self.z0 or abs(roll) > FALL_TILT
                              or abs(pitch) > FALL_TILT):
            self.fell = True
            self.reason = (f"body at {pos[2] * 1000:.0f} mm, roll {math.degrees(roll):.0f}°, "
                           f"pitch {math.degrees(pitch):.0f}°")
            if self.runtime is not None:
                self.runtime.request_stop("fell")
                self.runtime.abort("fell")
        if self.inner is not None:
            self._world(t)
            self.inner.tick(tick, t, setpoint, feedback, grounded, targets)

    def _world(self, t: float) -> None:
        """MuJoCo's world to a recorder that takes it (``physics``): the body's pose, the
        contacts with their normal forces and the joint torques, read only."""
        physics = getattr(self.inner, "physics", None)
        if physics is not None:
            physics(t, *world_state(self.pm, self.d))

    def motion(self, t: float, setpoint: object, feedback: object, phase: str) -> None:
        motion = getattr(self.inner, "motion", None)
        if motion is not None:
            self._world(t)
            motion(t, setpoint, feedback, phase)

    def event(self, t: float, text: str, level: str = "info") -> None:
        if self.inner is not None:
            self.inner.event(t, text, level)

    def close(self) -> None:
        if self.inner is not None:
            self.inner.close()


def world_state(pm: PhysicsModel, d: object
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The torso's position and quaternion (w, x, y, z), the contact points (n, 3) and
    their normal forces as vectors (n, 3, N, pointing up out of the floor), and the joint
    torques the actuators apply (4, 3, N·m): what a viewer shows of the physics."""
    mj = pm.mujoco
    n = int(d.ncon)
    points, forces = np.zeros((n, 3)), np.zeros((n, 3))
    f6 = np.zeros(6)
    for i in range(n):
        c = d.contact[i]
        mj.mj_contactForce(pm.model, d, i, f6)
        normal = np.asarray(c.frame[:3])
        points[i] = c.pos
        forces[i] = f6[0] * (normal if normal[2] >= 0 else -normal)
    torques = np.asarray(d.qfrc_actuator)[pm.dof_adr].reshape(4, 3)
    return (np.array(d.xpos[pm.torso]), np.array(d.xquat[pm.torso]), points, forces,
            torques.copy())


def start_state(pm: PhysicsModel, gait: GaitTable) -> tuple[object, float]:
    """MjData at the gait's start pose, four feet just touching the floor."""
    robot = pm.robot
    d = pm.data()
    start = gait.waypoints[np.arange(4), GaitEngine(gait.rp, gait.sync).start_indices()]
    feet = kinematics.feet(start, robot)
    z0 = -float(feet[:, 2].min()) + robot.r_e + 0.0005
    d.qpos[:3] = (0.0, 0.0, z0)
    d.qpos[3:7] = (1.0, 0.0, 0.0, 0.0)
    d.qpos[pm.qpos_adr] = start.reshape(12)
    pm.mujoco.mj_forward(pm.model, d)
    return d, z0


def physics_check(gait: GaitTable, robot: RobotDescription, cycles: int = 20,
                  rate: float = 200.0, recorder: object = None,
                  perturbation: Perturbation | None = None) -> PhysicsResult:
    """Run ``cycles`` gait cycles on the physics; deterministic for a given gait (and
    ``perturbation``: a plausible robot other than the nominal one)."""
    return physics_run(gait, robot, cycles, rate, recorder, perturbation)[0]


def physics_run(gait: GaitTable, robot: RobotDescription, cycles: int = 20,
                rate: float = 200.0, recorder: object = None,
                perturbation: Perturbation | None = None
                ) -> tuple[PhysicsResult, RunSummary]:
    """:func:`physics_check`, with the runtime's own summary (its engine events by tick)."""
    pert = perturbation or NOMINAL
    pm = PhysicsModel(pert.robot(robot), **pert.model_options(robot))
    d, z0 = start_state(pm, gait)
    bus = PhysicsBus(pm, d, rate, **pert.bus_options())
    obs = _Observer(pm, d, z0, cycles, recorder)
    settings = RuntimeSettings(rate=rate, cycles=cycles, settle_time=0.2, stop_timeout=3.0,
                               missed_ticks=10**6, overrun_streak=10**9)
    # A calibration error: the runtime believes the identity mounting, the joints sit off.
    cal = Calibration(pert.calibration_error(), np.ones((4, 3), dtype=int), robot.reference())
    rt = Runtime(gait, robot, cal, bus, settings, obs,
                 clock=lambda: float(d.time), realtime=False)
    obs.runtime = rt
    summary = rt.run()
    model = simulate(gait, robot)
    x0, y0, _, t0 = obs.start or (0.0, 0.0, 0.0, 0.0)
    x1, y1, yaw, t1 = obs.last
    t = max(t1 - t0, 1e-9)
    n = min(summary.cycles, cycles)
    speed = (yaw if event_spec(gait.event).rotation else x1 - x0) / t
    model_speed = model.speed if model.valid else math.nan
    reason = obs.reason
    if reason is None and summary.exit_code != 0:
        reason = summary.stop
    return PhysicsResult(
        gait.name, gait.event, n, t, t / n if n else math.nan,
        model.cycle_time if model.valid else math.nan, x1 - x0, y1 - y0, yaw, speed,
        model_speed, speed / model_speed if model_speed else math.nan, obs.max_roll,
        obs.max_pitch, obs.max_slip, obs.fell, reason), summary


def physics_score(result: PhysicsResult) -> float:
    """The physics fitness: the measured speed (m/s or rad/s); ``-inf`` for a fall."""
    return -math.inf if result.fell or not math.isfinite(result.speed) else result.speed


def _check_one(args: tuple) -> PhysicsResult:
    gait, robot, cycles, rate, *pert = args
    return physics_check(gait, robot, cycles=cycles, rate=rate,
                         perturbation=pert[0] if pert else None)


def physics_population(gaits: list[GaitTable], robot: RobotDescription, cycles: int = 3,
                       rate: float = 200.0, workers: int = 1,
                       executor: object = None) -> list[PhysicsResult]:
    """Physics checks of many gaits, over ``workers`` processes (MuJoCo and the runtime
    loop are Python-driven, so processes, not threads, use both cores), or on an
    ``executor`` (anything with ``map(fn, jobs)``: local processes or a cluster)."""
    jobs = [(g, robot, cycles, rate) for g in gaits]
    if executor is not None:
        return list(executor.map(_check_one, jobs))
    if workers <= 1 or len(jobs) <= 1:
        return [_check_one(j) for j in jobs]
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    ctx = multiprocessing.get_context("fork")
    with ProcessPoolExecutor(workers, mp_context=ctx) as ex:
        return list(ex.map(_check_one, jobs, chunksize=max(1, len(jobs) // (4 * workers))))
