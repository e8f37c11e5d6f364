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
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace

import numpy as np

from firmware_tools.calibration.file import Calibration
from firmware_tools.io.errors import UserError
from firmware_tools.model import kinematics
from firmware_tools.model.events import event_spec
from firmware_tools.model.gait import GaitTable
from firmware_tools.model.jit import jitable
from firmware_tools.model.robot import RobotDescription, StaticBounds
from firmware_tools.physics.bus import PhysicsBus
from firmware_tools.physics.feasibility import Feasibility
from firmware_tools.physics.model import PhysicsModel
from firmware_tools.physics.perturb import NOMINAL, Perturbation
from firmware_tools.physics.support import L_DIST, SupportSampler, static_verdict
from firmware_tools.runtime.loop import RunSummary, Runtime, RuntimeSettings
from firmware_tools.sim.reference import simulate, steady_cycle_time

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
    # Feasibility (physics/feasibility.py), over the gait's ticks, sampled every MuJoCo step.
    peak_torque: float = math.nan  # N·m
    peak_torque_ratio: float = math.nan  # of the torque-speed line at that speed
    saturated: float = math.nan  # fraction of joint-samples at the line
    peak_joint_speed: float = math.nan  # rad/s
    joint_speed_p95: float = math.nan  # rad/s, of the fastest joint
    airborne: float = math.nan  # fraction of the time with no foot down
    slip_median: float = math.nan  # m/s, grounded feet's horizontal speed
    slip_max: float = math.nan
    impact: float = math.nan  # peak total vertical contact force / weight
    # Static walking (physics/support.py), once per gait tick over the same ticks as the
    # distance: the fraction of ticks with 0-4 feet loaded, flight (= loaded_0), the CG
    # more than d_zs outside the loaded feet's support, the longest flight (s), and the
    # verdict of the static-walking rule (SPEC §6c; the robot's physics: bounds).
    loaded_0: float = math.nan
    loaded_1: float = math.nan
    loaded_2: float = math.nan
    loaded_3: float = math.nan
    loaded_4: float = math.nan
    flight: float = math.nan
    outside_support: float = math.nan
    longest_flight: float = math.nan  # s
    #: How far (m) the CG stays inside the loaded support on 95 % of the ticks.
    static_margin: float = math.nan
    static_ok: bool = True
    static_reason: str | None = None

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

    def format_feasibility(self) -> str:
        """The feasibility figures as one line (``physics`` prints it under :meth:`format`)."""
        return (f"feasibility: peak torque {self.peak_torque:.2f} N·m = "
                f"{self.peak_torque_ratio:.0%} of the torque-speed line (at it "
                f"{self.saturated:.1%} of the time); peak joint speed "
                f"{self.peak_joint_speed:.2f} rad/s (p95 {self.joint_speed_p95:.2f}); no foot "
                f"down {self.airborne:.1%} of the time; stance slip {self.slip_median:.3f} m/s "
                f"median, {self.slip_max:.3f} max; impact {self.impact:.2f}x weight")

    def format_support(self) -> str:
        """The static-walking figures and verdict as one line (``physics`` prints it)."""
        if not math.isfinite(self.flight):
            return "static walking: not measured (the run never reached the gait)"
        feet = " / ".join(f"{getattr(self, f'loaded_{k}'):.1%}" for k in range(5))
        verdict = "ok" if self.static_ok else f"FAILED: {self.static_reason}"
        margin = (f"; the CG {self.static_margin * 1000:+.1f} mm inside it on 95 % of the "
                  "ticks" if math.isfinite(self.static_margin) else "")
        return (f"static walking: 0 / 1 / 2 / 3 / 4 feet loaded {feet} of the gait's ticks; "
                f"flight {self.flight:.1%} (longest {self.longest_flight * 1000:.0f} ms), CG "
                f"outside the loaded support {self.outside_support:.1%}{margin}: {verdict}")


def physics_verdict(r: PhysicsResult, bounds: StaticBounds) -> tuple[bool, str]:
    """The physics rule on one run, as ``physics`` ends with it: ``(passed, line)``. A run
    passes when it neither falls nor faults, walks statically (SPEC §6c, ``bounds``: the
    robot's ``physics:`` section) and makes at least :data:`PHYSICS_RATIO` of the model's
    speed; the line states the measured figures beside each bound (exit 1 on a FAIL)."""
    unit = event_spec(r.event).speed_unit
    fails = []
    if r.fell:
        fails.append("fell" + (f" ({r.reason})" if r.reason else ""))
    elif r.reason is not None:
        fails.append(f"fault: {r.reason}")
    if not (math.isfinite(r.ratio) and r.ratio >= PHYSICS_RATIO):
        fails.append(f"below {PHYSICS_RATIO:.0%} of the model's speed")
    if not r.static_ok:
        fails.append("not static walking")
    speed = (f"speed {r.speed:+.4f} {unit} = {r.ratio:.0%} of the model's (pass "
             f">={PHYSICS_RATIO:.0%})")
    if math.isfinite(r.flight):
        static = (f"flight {r.flight:.1%} (pass <={bounds.max_flight:.1%}), CG outside the "
                  f"loaded support {r.outside_support:.1%} (pass "
                  f"<={bounds.max_outside_support:.1%})")
    else:
        static = "static walking not measured"
    passed = not fails
    head = f"verdict: {'PASS (exit 0)' if passed else 'FAIL (exit 1)'}: "
    return passed, head + "".join(f"{f}; " for f in fails) + f"{speed}; {static}"


# ------------------------------------------------ what both evaluators measure
# The observer's measurements, once: a float state vector ``m`` (indices below) and the
# feet's stance starts ``stance`` (4, 2), updated by :func:`observe` once per gait tick.
# The runtime-driven check calls it as Python from its recorder; the fast evaluator
# (physics/fast.py) compiles the same function into its tick kernel (``jitable``).
(M_STARTED, M_X0, M_Y0, M_T0, M_X1, M_Y1, M_YAW1, M_T1, M_FROZEN, M_PREV_YAW, M_YAW,
 M_ROLL, M_PITCH, M_SLIP, M_FELL, M_FALL_Z, M_FALL_ROLL, M_FALL_PITCH, M_OBSERVED) = range(19)
M_SIZE = 20  # (a spare slot for the evaluators' own use)


def new_measurements() -> tuple[np.ndarray, np.ndarray]:
    """A fresh measurement state: ``m`` (M_SIZE,) and the stance starts (4, 2), NaN."""
    return np.zeros(M_SIZE), np.full((4, 2), np.nan)


@jitable
def rpy(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """Roll, pitch, yaw (rad) of the unit quaternion (w, x, y, z)."""
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    s = 2 * (w * y - z * x)
    if s > 1.0:
        s = 1.0
    elif s < -1.0:
        s = -1.0
    pitch = math.asin(s)
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


@jitable
def observe(m: np.ndarray, stance: np.ndarray, xpos: np.ndarray, xquat: np.ndarray,
            site_xpos: np.ndarray, torso: int, feet: np.ndarray, grounded: np.ndarray,
            t: float, done: bool, z0: float, fall_height: float, fall_tilt: float) -> bool:
    """One gait tick's measurements of the body and feet, in place on ``m`` / ``stance``.

    ``xpos`` / ``xquat`` / ``site_xpos``: MuJoCo's arrays now; ``feet``: the foot sites;
    ``grounded`` (4,): the engine's support after this tick's touch-downs; ``done``: the
    cycles asked for are complete (distance, yaw and time freeze after this tick). True
    when this tick is the first one with the body fallen (then ``m`` holds its pose)."""
    m[M_OBSERVED] += 1.0  # the ticks observed (the fast evaluator samples the support on them)
    px, py, pz = xpos[torso, 0], xpos[torso, 1], xpos[torso, 2]
    roll, pitch, yaw = rpy(xquat[torso, 0], xquat[torso, 1], xquat[torso, 2], xquat[torso, 3])
    if m[M_STARTED] == 0.0:
        m[M_STARTED] = 1.0
        m[M_X0] = px
        m[M_Y0] = py
        m[M_T0] = t
        m[M_PREV_YAW] = yaw
    dy = (yaw - m[M_PREV_YAW] + math.pi) % (2 * math.pi) - math.pi
    m[M_YAW] += dy
    m[M_PREV_YAW] = yaw
    if m[M_FROZEN] == 0.0:  # up to the tick that completes the last cycle asked for
        m[M_X1] = px
        m[M_Y1] = py
        m[M_YAW1] = m[M_YAW]
        m[M_T1] = t
        if done:
            m[M_FROZEN] = 1.0
    if abs(roll) > m[M_ROLL]:
        m[M_ROLL] = abs(roll)
    if abs(pitch) > m[M_PITCH]:
        m[M_PITCH] = abs(pitch)
    for leg in range(4):
        fx, fy = site_xpos[feet[leg], 0], site_xpos[feet[leg], 1]
        if grounded[leg]:
            if math.isnan(stance[leg, 0]):
                stance[leg, 0] = fx
                stance[leg, 1] = fy
            dx, dyf = fx - stance[leg, 0], fy - stance[leg, 1]
            slip = math.sqrt(dx * dx + dyf * dyf)
            if slip > m[M_SLIP]:
                m[M_SLIP] = slip
        else:
            stance[leg, 0] = np.nan
            stance[leg, 1] = np.nan
    if m[M_FELL] == 0.0 and (pz < fall_height * z0 or abs(roll) > fall_tilt
                             or abs(pitch) > fall_tilt):
        m[M_FELL] = 1.0
        m[M_FALL_Z] = pz
        m[M_FALL_ROLL] = roll
        m[M_FALL_PITCH] = pitch
        return True
    return False


def fall_reason(m: np.ndarray) -> str | None:
    """Why the run counts as a fall (the body's height and tilt when it fell), or None."""
    if not m[M_FELL]:
        return None
    return (f"body at {m[M_FALL_Z] * 1000:.0f} mm, roll {math.degrees(m[M_FALL_ROLL]):.0f}°, "
            f"pitch {math.degrees(m[M_FALL_PITCH]):.0f}°")


@dataclass(frozen=True)
class ModelFigures:
    """What the kinematic model says of a gait: what a physics result is compared with."""

    valid: bool
    cycle_time: float  # s, the period the gait settles into (sim.reference.steady_cycle_time)
    speed: float  # m/s or rad/s at that period: what a physics run's ratio is against
    first_cycle_time: float = math.nan  # s, SPEC §6's one cycle from the start state
    first_cycle_speed: float = math.nan  # and its speed (the model fitness's)


def steady_figures(valid: bool, first_time: float, first_speed: float, gait: GaitTable,
                   robot: RobotDescription) -> ModelFigures:
    """The model's figures from its first cycle's: the speed at the steady period (the
    same travel per cycle, the period of :func:`steady_cycle_time`)."""
    if not valid:
        return ModelFigures(False, first_time, 0.0, first_time, first_speed)
    period = steady_cycle_time(gait, robot)
    if not math.isfinite(period) or period <= 0:
        return ModelFigures(False, first_time, 0.0, first_time, first_speed)
    return ModelFigures(True, period, first_speed * first_time / period, first_time,
                        first_speed)


def model_figures(gait: GaitTable, robot: RobotDescription) -> ModelFigures:
    """The reference simulator's figures of ``gait``: its first cycle and the steady one."""
    model = simulate(gait, robot)
    return steady_figures(model.valid, model.cycle_time, model.speed, gait, robot)


def physics_result(gait: GaitTable, cycles: int, m: np.ndarray, summary_cycles: int,
                   exit_code: int, stop: str, model: ModelFigures,
                   feasibility: dict[str, float] | None = None,
                   support: dict[str, float] | None = None,
                   bounds: StaticBounds | None = None) -> PhysicsResult:
    """The result of a run from its measurements ``m``, how it ended, its feasibility
    figures (physics/feasibility.py ``result_fields``) and its static-walking figures
    (physics/support.py ``support_fields``) judged by ``bounds`` (the robot's
    ``static_bounds``): both evaluators build it here."""
    if m[M_STARTED]:
        x0, y0, t0 = float(m[M_X0]), float(m[M_Y0]), float(m[M_T0])
        x1, y1, yaw, t1 = float(m[M_X1]), float(m[M_Y1]), float(m[M_YAW1]), float(m[M_T1])
    else:
        x0 = y0 = t0 = x1 = y1 = yaw = t1 = 0.0
    t = max(t1 - t0, 1e-9)
    n = min(summary_cycles, cycles)
    speed = (yaw if event_spec(gait.event).rotation else x1 - x0) / t
    model_speed = model.speed if model.valid else math.nan
    reason = fall_reason(m)
    if reason is None and exit_code != 0:
        reason = stop
    static = dict(support or {})
    if static:
        b = bounds or StaticBounds()
        static["static_ok"], static["static_reason"] = static_verdict(
            static["flight"], static["outside_support"], b.max_flight, b.max_outside_support)
    return PhysicsResult(
        gait.name, gait.event, n, t, t / n if n else math.nan,
        model.cycle_time if model.valid else math.nan, x1 - x0, y1 - y0, yaw, speed,
        model_speed, speed / model_speed if model_speed else math.nan, float(m[M_ROLL]),
        float(m[M_PITCH]), float(m[M_SLIP]), bool(m[M_FELL]), reason, **(feasibility or {}),
        **static)


def physics_settings(rate: float, cycles: int,
                     reach_tol: float | None = None) -> RuntimeSettings:
    """The runtime's settings for a physics run (no missed replies or overruns: simulated
    time), shared by both evaluators; ``reach_tol`` (rad) instead of the runtime's own
    when given (benchmarks/sprint_losses.py sweeps it; the livelock test runs the
    former 0.03)."""
    s = RuntimeSettings(rate=rate, cycles=cycles, settle_time=0.2, stop_timeout=3.0,
                        missed_ticks=10**6, overrun_streak=10**9)
    return s if reach_tol is None else replace(s, reach_tol=float(reach_tol))


class _Observer:
    """A runtime recorder that watches the simulated body and feet (and forwards)."""

    def __init__(self, pm: PhysicsModel, data: object, z0: float, cycles: int,
                 inner: object = None, feasibility: Feasibility | None = None) -> None:
        self.pm, self.d, self.z0, self.inner = pm, data, z0, inner
        self.feasibility = feasibility
        self.cycles = cycles
        self.runtime: Runtime | None = None
        self.m, self.stance = new_measurements()
        self.support = SupportSampler(pm, data)

    @property
    def fell(self) -> bool:
        return bool(self.m[M_FELL])

    @property
    def reason(self) -> str | None:
        return fall_reason(self.m)

    def tick(self, tick: int, t: float, setpoint: np.ndarray, feedback: np.ndarray,
             grounded: np.ndarray, targets: np.ndarray) -> None:
        d, pm = self.d, self.pm
        done = self.runtime is not None and self.runtime.summary.cycles >= self.cycles
        # The support, counted over the ticks the distance is measured over (before the
        # observer: a fall stops the run from it).
        self.support.sample(count=not self.m[M_FROZEN])
        if self.inner is not None:
            record = getattr(self.inner, "support", None)
            if record is not None:
                sup = self.support
                record(t, sup.forces.copy(), sup.loaded, float(sup.last[L_DIST]),
                       np.array(d.site_xpos[pm.foot_sites]), np.array(d.subtree_com[0]))
        if observe(self.m, self.stance, d.xpos, d.xquat, d.site_xpos, pm.torso,
                   pm.foot_sites, grounded, t, done, self.z0, FALL_HEIGHT, FALL_TILT):
            if self.runtime is not None:
                self.runtime.request_stop("fell")
                self.runtime.abort("fell")
        if self.feasibility is not None:  # sampled over the same ticks as the distance
            self.feasibility.active = not self.m[M_FROZEN]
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


def start_state(pm: PhysicsModel, gait: GaitTable, data: object = None) -> tuple[object, float]:
    """MjData at the gait's start pose, four feet just touching the floor (``data``: reset
    that one, as a fresh one would be, instead of making one)."""
    robot = pm.robot
    if data is None:
        d = pm.data()
    else:
        d = data
        pm.mujoco.mj_resetData(pm.model, d)
    start = gait.waypoints[np.arange(4), gait.phases.start_k]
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
                perturbation: Perturbation | None = None, reach_tol: float | None = None
                ) -> tuple[PhysicsResult, RunSummary]:
    """:func:`physics_check`, with the runtime's own summary (its engine events by tick);
    ``reach_tol`` as :func:`physics_settings`."""
    pert = perturbation or NOMINAL
    pm = PhysicsModel(pert.robot(robot), **pert.model_options(robot))
    d, z0 = start_state(pm, gait)
    feas = Feasibility(pm, d)
    bus = PhysicsBus(pm, d, rate, **pert.bus_options(), observer=feas.step)
    obs = _Observer(pm, d, z0, cycles, recorder, feas)
    settings = physics_settings(rate, cycles, reach_tol)
    # A calibration error: the runtime believes the identity mounting, the joints sit off.
    cal = Calibration(pert.calibration_error(), np.ones((4, 3), dtype=int),
                      robot.calibration_reference())
    rt = Runtime(gait, robot, cal, bus, settings, obs,
                 clock=lambda: float(d.time), realtime=False)
    obs.runtime = rt
    summary = rt.run()
    result = physics_result(gait, cycles, obs.m, summary.cycles, summary.exit_code,
                            summary.stop, model_figures(gait, robot), feas.result_fields(),
                            obs.support.result_fields(1.0 / rate), robot.static_bounds)
    return result, summary


def physics_score(result: PhysicsResult) -> float:
    """The physics fitness: the measured speed (m/s or rad/s); ``-inf`` for a fall, and
    zero for a run that breaks the static-walking rule (SPEC §6c: speed bought by flight,
    or with the CG off its support, is not speed a robot without an IMU keeps)."""
    if result.fell or not math.isfinite(result.speed):
        return -math.inf
    return result.speed if result.static_ok else 0.0


def _check_one(args: tuple) -> PhysicsResult:
    gait, robot, cycles, rate, *pert = args
    return physics_check(gait, robot, cycles=cycles, rate=rate,
                         perturbation=pert[0] if pert else None)


#: The physics evaluators: ``fast`` (physics/fast.py: the runtime's rules compiled, the
#: same Plant; the default of the optimiser's physics fitnesses and the robustness
#: report) and ``runtime`` (the reference: the Python runtime on a PhysicsBus).
EVALUATORS = ("fast", "runtime")


def check_function(evaluator: str = "fast", feasibility: bool = True
                   ) -> Callable[[tuple], PhysicsResult]:
    """The job function of ``evaluator``: ``(gait, robot, cycles, rate[, perturbation])``
    -> PhysicsResult, picklable for process pools and clusters. ``feasibility=False``:
    the fast evaluator leaves the feasibility figures out (NaN; the same run, cheaper);
    the reference always has them."""
    if evaluator == "runtime":
        return _check_one
    if evaluator == "fast":
        from firmware_tools.physics import fast  # numba: only when it is used

        return fast.fast_one if feasibility else fast.fast_one_lean
    raise UserError(f"--evaluator {evaluator!r}: expected one of {', '.join(EVALUATORS)}")


def physics_population(gaits: list[GaitTable], robot: RobotDescription, cycles: int = 3,
                       rate: float = 200.0, workers: int = 1,
                       executor: object = None, evaluator: str = "fast",
                       feasibility: bool = True) -> list[PhysicsResult]:
    """Physics checks of many gaits, over ``workers`` processes (MuJoCo and the runtime
    loop are Python-driven, so processes, not threads, use both cores), or on an
    ``executor`` (anything with ``map(fn, jobs)``: local processes or a cluster);
    ``evaluator`` and ``feasibility`` as :func:`check_function`."""
    fn = check_function(evaluator, feasibility)
    jobs = [(g, robot, cycles, rate) for g in gaits]
    if executor is not None:
        return list(executor.map(fn, jobs))
    if workers <= 1 or len(jobs) <= 1:
        return [fn(j) for j in jobs]
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    ctx = multiprocessing.get_context("fork")
    with ProcessPoolExecutor(workers, mp_context=ctx) as ex:
        return list(ex.map(fn, jobs, chunksize=max(1, len(jobs) // (4 * workers))))
