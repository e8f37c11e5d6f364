"""The batched evaluator: SPEC §5-§6b for a whole population in one call.

The report's limit was speed. Here each gait's time stepping is a numba-compiled
loop (no Python per step), the gait engine and the per-step fitness rules are
the *same functions* the reference simulator runs (compiled, not copied), and
the population is split into one chunk per core, run in parallel by numba's
threads without the GIL: both cores work with no pickling or process start-up.

Waypoints are shaped ``(population, leg, waypoint, joint)``. The result agrees
with :func:`firmware_tools.sim.reference.simulate` (tested on hundreds of random gaits).
"""

from __future__ import annotations

import hashlib
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numba as nb
import numpy as np

from firmware_tools import LEGS
from firmware_tools.model import engine, fitness, jit, kinematics, motor, phases
from firmware_tools.model.engine import (
    SYNC_CODES,
    engine_advance,
    engine_complete,
    engine_start,
    engine_touch_down,
)
from firmware_tools.model.events import EVENTS
from firmware_tools.model.fitness import (
    ground_level,
    ground_slip,
    group_speed,
    stability_penalty,
    stance_travel,
    support_distance,
    swing_foot_below,
)
from firmware_tools.model.jit import register_all
from firmware_tools.model.kinematics import feet_and_cg, frame_arrays
from firmware_tools.model.motor import DEFAULT_MOTION, MOTIONS, legs_reached, move_motors, retarget
from firmware_tools.model.phases import LEGACY_SYNC, Phases, default_phases
from firmware_tools.model.robot import RobotDescription
from firmware_tools.sim.reference import REASON_DEAD, REASON_SWING_BELOW, Evaluation

VALID, SWING_BELOW, DEAD = 0, 1, 2

register_all()  # the model's functions, compiled inline into the kernels below


def _cache_dir() -> Path:
    """Where numba caches the compiled kernels: the user's cache folder, keyed by a hash of
    every source the kernels compile. numba checks only the kernel's own file, not the
    model functions it inlines, so an edited rule would otherwise run stale machine code;
    and an installed package's own folder may not be writable."""
    import platformdirs

    digest = hashlib.sha256()
    for mod in (engine, fitness, motor, kinematics, jit, phases):
        digest.update(Path(mod.__file__).read_bytes())
    digest.update(Path(__file__).read_bytes())
    digest.update(f"{nb.__version__} {np.__version__}".encode())
    return Path(platformdirs.user_cache_dir("firmware-tools", appauthor=False)) / "numba" / \
        digest.hexdigest()[:16]


if not os.environ.get("NUMBA_CACHE_DIR"):  # the user's own choice wins
    nb.config.CACHE_DIR = str(_cache_dir())

_jit = nb.njit(cache=True, nogil=True)

# Float results per gait (columns of ``out_f``) and integer results (``out_i``).
_F_T, _F_STAB, _F_GROUND, _F_LEVEL, _F_SLIP, _F_DEPTH, _F_SPEED = range(7)
_I_CODE, _I_STEPS, _I_LEG = range(3)


@_jit
def _simulate_one(W, rp, sync, ph, motion, par, mounts, cpsi, spsi, travel_rule, out_f, out_i,
                  k, grounded, adv, went, touched, reached, fx, fy, fz, ref, together, q, tgt,
                  wx, wy, turn):
    """One gait, one cycle; ``par`` = (l1, l2, l3, q_min x3, q_max x3, max_step, dt, t_max,
    z_tol, d_zs, r_e, level_tol, slip_tol, m_motor / total_mass). The rest is scratch."""
    l1, l2, l3 = par[0], par[1], par[2]
    q_min, q_max = par[3:6], par[6:9]
    max_step, dt, t_max = par[9], par[10], par[11]
    z_tol, d_zs, r_e = par[12], par[13], par[14]
    level_tol, slip_tol, mass_ratio = par[15], par[16], par[17]
    n_wp = rp.shape[0]
    together[:, :] = False
    engine_start(ph, k, grounded, adv, turn)
    for leg in range(4):
        for j in range(3):
            q[leg, j] = W[leg, k[leg], j]
            tgt[leg, j] = q[leg, j]
    stab = 0.0
    gpen = 0.0
    max_level = 0.0
    max_slip = 0.0
    n = 0
    code = VALID
    t = 0.0
    while True:
        # The same compilable functions as the reference simulator, step for step.
        legs_reached(q, tgt, reached)
        engine_advance(rp, ph, k, grounded, adv, reached, went, sync, turn, False)
        retarget(W, k, went, q_min, q_max, tgt)
        move_motors(q, tgt, max_step, motion)
        n += 1
        t = n * dt
        legs_reached(q, tgt, reached)
        engine_touch_down(rp, k, grounded, reached, touched)
        cg_x, cg_y, _ = feet_and_cg(q, l1, l2, l3, mounts, cpsi, spsi, mass_ratio, fx, fy, fz)
        below = swing_foot_below(fz, grounded, z_tol)
        if below >= 0:
            z_hi = -math.inf
            for leg in range(4):
                if grounded[leg] and fz[leg] > z_hi:
                    z_hi = fz[leg]
            out_f[_F_DEPTH] = z_hi - fz[below]
            out_i[_I_LEG] = below
            code = SWING_BELOW
            break
        dist = support_distance(cg_x, cg_y, fx, fy, grounded)
        stab += stability_penalty(dist, d_zs, r_e, dt)
        level = ground_level(fz, grounded)
        slip = ground_slip(fx, fy, grounded, ref, together)
        if level > max_level:
            max_level = level
        if slip > max_slip:
            max_slip = slip
        if level > level_tol or slip > slip_tol:
            gpen += 20.0 * dt
        if engine_complete(adv, n_wp):
            break
        if t >= t_max:
            code = DEAD
            break
    speed = 0.0
    if code == VALID:
        # Speed from the waypoints (SPEC §6): the same rule as the reference.
        travel = np.empty(4)
        for i in range(n_wp):  # the waypoints' feet, by the same forward model
            feet_and_cg(W[:, i, :], l1, l2, l3, mounts, cpsi, spsi, mass_ratio, fx, fy, fz)
            for leg in range(4):
                wx[leg, i] = fx[leg]
                wy[leg, i] = fy[leg]
        for leg in range(4):
            travel[leg] = stance_travel(wx[leg], wy[leg], rp, travel_rule)
        speed = group_speed(ph, travel, t)
    out_f[_F_SPEED] = speed
    out_f[_F_T] = t
    out_f[_F_STAB] = stab
    out_f[_F_GROUND] = gpen
    out_f[_F_LEVEL] = max_level
    out_f[_F_SLIP] = max_slip
    out_i[_I_CODE] = code
    out_i[_I_STEPS] = n


@nb.njit(cache=True, nogil=True, parallel=True)
def _simulate_all(W, rp, sync, ph, motion, par, mounts, cpsi, spsi, travel_rule, out_f, out_i,
                  n_chunks):
    """Every gait of ``W``, in ``n_chunks`` contiguous chunks run in parallel; scratch is
    allocated once per chunk, not per gait or step."""
    pop = W.shape[0]
    n_wp = rp.shape[0]
    for c in nb.prange(n_chunks):
        k = np.empty(4, np.int64)
        grounded = np.empty(4, np.bool_)
        adv = np.empty(4, np.int64)
        went = np.empty(4, np.int64)
        touched = np.empty(4, np.bool_)
        reached = np.empty(4, np.bool_)
        fx = np.empty(4)
        fy = np.empty(4)
        fz = np.empty(4)
        ref = np.zeros((4, 4))
        together = np.zeros((4, 4), np.bool_)
        q = np.empty((4, 3))
        tgt = np.empty((4, 3))
        wx = np.empty((4, n_wp))
        wy = np.empty((4, n_wp))
        turn = np.empty(1, np.int64)
        for p in range(c * pop // n_chunks, (c + 1) * pop // n_chunks):
            _simulate_one(W[p], rp, sync, ph, motion, par, mounts, cpsi, spsi, travel_rule,
                          out_f[p], out_i[p], k, grounded, adv, went, touched, reached, fx, fy,
                          fz, ref, together, q, tgt, wx, wy, turn)


@dataclass
class BatchResult:
    """Per-gait results of one batched evaluation (arrays of length ``population``)."""

    event: str
    fitness: str
    valid: np.ndarray
    score: np.ndarray  # -inf when not valid
    speed: np.ndarray
    stability_penalty: np.ndarray
    ground_penalty: np.ndarray
    cycle_time: np.ndarray
    code: np.ndarray  # VALID, SWING_BELOW, DEAD
    steps: np.ndarray
    max_level: np.ndarray
    max_slip: np.ndarray
    fail_leg: np.ndarray
    fail_depth: np.ndarray
    t_max: float

    def __len__(self) -> int:
        return int(self.valid.shape[0])

    def evaluation(self, i: int) -> Evaluation:
        """Gait ``i`` as the reference simulator would report it."""
        valid = bool(self.valid[i])
        report = grounded = None
        if valid:
            report = float(self.speed[i] - self.stability_penalty[i])
            grounded = report - float(self.ground_penalty[i])
        reason = None
        if self.code[i] == SWING_BELOW:
            t = float(self.cycle_time[i])
            reason = (f"{REASON_SWING_BELOW} ({LEGS[int(self.fail_leg[i])]} "
                      f"{float(self.fail_depth[i]) * 1000:.1f} mm below at t = {t:.3f} s)")
        elif self.code[i] == DEAD:
            reason = f"{REASON_DEAD} ({self.t_max:g} s)"
        ground = float(self.ground_penalty[i]) if self.fitness == "grounded" else 0.0
        return Evaluation(
            self.event, self.fitness, valid,
            grounded if self.fitness == "grounded" else report,
            float(self.speed[i]), float(self.stability_penalty[i]) + ground,
            float(self.stability_penalty[i]), float(self.ground_penalty[i]),
            float(self.cycle_time[i]), reason, float(self.max_level[i]),
            float(self.max_slip[i]), int(self.steps[i]), report, grounded,
        )


def default_workers() -> int:
    """Threads to use: the cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


class ThreadChooser:
    """Picks the evaluator's thread count per population size by measuring, so a small
    population never runs slower on more threads.

    Two threads pay a hand-over per call (a fraction of a millisecond when both cores are
    free, several when the other core is busy), which a small population does not win
    back. For each population size (rounded up to a power of two) the chooser times one
    call on one thread and one on all of them (after a first, warm-up call), keeps the
    faster, and measures again every ``probe_every`` calls, since the machine's load
    changes. Results do not depend on it: threads only split the population into chunks."""

    def __init__(self, probe_every: int = 64) -> None:
        self.probe_every = probe_every
        self._best: dict[int, int] = {}
        self._calls: dict[int, int] = {}
        self._probe: dict[int, dict[int, float]] = {}

    @staticmethod
    def _size(population: int) -> int:
        return 1 << max(0, population - 1).bit_length()

    def choose(self, population: int, available: int) -> int:
        """Threads for the next call of ``population`` gaits (at most ``available``)."""
        if available <= 1 or population < 2:
            return 1
        size = self._size(population)
        n = self._calls.get(size, 0)
        self._calls[size] = n + 1
        phase = n % self.probe_every
        if phase == 1:
            return 1
        if phase == 2:
            return available
        return self._best.get(size, 1)

    def record(self, population: int, threads: int, seconds: float) -> None:
        """The time a call took; probes decide the best thread count of its size."""
        size = self._size(population)
        phase = (self._calls.get(size, 0) - 1) % self.probe_every
        if phase not in (1, 2):
            return
        probe = self._probe.setdefault(size, {})
        probe[threads] = seconds
        if phase == 2 and 1 in probe and len(probe) > 1:
            self._best[size] = min(probe, key=lambda w: (probe[w], w))
            self._probe[size] = {}


_CHOOSER = ThreadChooser()


def evaluate_population(
    waypoints: np.ndarray,
    rp: tuple[bool, ...] | np.ndarray,
    robot: RobotDescription,
    event: str,
    fitness_name: str = "grounded",
    workers: int | None = None,
    sync: str = LEGACY_SYNC,
    phases: Phases | None = None,
    motion: str = DEFAULT_MOTION,
) -> BatchResult:
    """Evaluate every gait of ``waypoints`` (P, 4, K, 3) sharing the support flags ``rp``,
    the lift-off rule ``sync``, the phase structure ``phases`` (SPEC §4-§5; None: the
    report's two diagonal groups) and the motors' ``motion`` (SPEC §3)."""
    if event not in EVENTS:
        raise ValueError(f"unknown event {event!r}")
    if fitness_name not in fitness.FITNESSES:
        raise ValueError(f"unknown fitness {fitness_name!r}")
    W = np.ascontiguousarray(waypoints, dtype=np.float64)
    if W.ndim != 4 or W.shape[1] != 4 or W.shape[3] != 3:
        raise ValueError(f"waypoints must be shaped (population, 4, K, 3), got {W.shape}")
    rp_arr = np.ascontiguousarray(rp, dtype=np.bool_)
    if rp_arr.shape[0] != W.shape[2]:
        raise ValueError(f"rp has {rp_arr.shape[0]} entries, waypoints have {W.shape[2]}")
    rp_t = tuple(bool(v) for v in rp_arr)
    ph = (phases if phases is not None else default_phases(rp_t)).packed(rp_t)
    pop = W.shape[0]
    par = np.array([
        robot.l1, robot.l2, robot.l3, *robot.q_min, *robot.q_max, robot.v_m * robot.dt,
        robot.dt, robot.t_max, robot.z_tol, robot.d_zs, robot.r_e, robot.level_tol,
        robot.slip_tol, robot.m_motor / robot.total_mass,
    ])
    mounts, cpsi, spsi = frame_arrays(robot)
    out_f = np.zeros((pop, 7))
    out_i = np.zeros((pop, 3), dtype=np.int64)
    available = max(1, min(default_workers(), pop, nb.config.NUMBA_NUM_THREADS))
    if workers is None:  # measured: never slower on more threads
        workers = _CHOOSER.choose(pop, available)
    workers = max(1, min(workers, pop, nb.config.NUMBA_NUM_THREADS))
    nb.set_num_threads(workers)
    t0 = time.perf_counter()
    _simulate_all(W, rp_arr, SYNC_CODES[sync], ph, MOTIONS[motion], par, mounts, cpsi, spsi,
                  EVENTS[event].travel, out_f, out_i, workers)
    _CHOOSER.record(pop, workers, time.perf_counter() - t0)
    code = out_i[:, _I_CODE]
    valid = code == VALID
    speed, stab, ground = out_f[:, _F_SPEED], out_f[:, _F_STAB], out_f[:, _F_GROUND]
    score = speed - stab
    if fitness_name == "grounded":
        score = score - ground
    score = np.where(valid, score, -np.inf)
    return BatchResult(event, fitness_name, valid, score, speed, stab, ground, out_f[:, _F_T],
                       code, out_i[:, _I_STEPS], out_f[:, _F_LEVEL], out_f[:, _F_SLIP],
                       out_i[:, _I_LEG], out_f[:, _F_DEPTH], robot.t_max)


def warm_up() -> float:
    """Compile (or load from the cache) the kernels once; returns the seconds it took.

    ``make setup`` runs it, so the first optimisation after an install does not pay the
    compilation (about 10 s here)."""
    from firmware_tools.io.paths import packaged_gait
    from firmware_tools.model.gait import load_gait
    from firmware_tools.model.robot import load_robot

    t0 = time.perf_counter()
    robot = load_robot(packaged_gait("robot").with_name("robot.yaml"))
    gait = load_gait(packaged_gait("trot-sprint"), robot)
    evaluate_population(gait.waypoints[None], gait.rp, robot, "sprint", workers=1)
    return time.perf_counter() - t0


if __name__ == "__main__":
    print(f"batched evaluator ready ({warm_up():.1f} s; cache {nb.config.CACHE_DIR})")
