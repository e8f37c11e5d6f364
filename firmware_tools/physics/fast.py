# ruff: noqa: ANN001 - the numba kernels take arrays, typed by numba at their first call
"""The fast physics evaluator: the runtime's rules compiled, the same Plant stepped directly.

The reference physics check (:func:`firmware_tools.physics.check.physics_run`) drives a
:class:`~firmware_tools.physics.bus.PhysicsBus` with the whole Python runtime: a
``Runtime``, its supervisor, numpy on (4, 3) arrays, per tick. Here one numba kernel does
a whole tick of the runtime's work (the replies through the calibration, the reach test
on joint feedback, the gait engine, the motor-model references, the supervisor's rules,
the observer's measurements) and the same :class:`~firmware_tools.physics.plant.Plant`
is stepped between calls, with the calls :class:`PhysicsBus` makes, in its order. So:

- the physics is the reference's by construction (same Plant, same MuJoCo model, same
  commands: the arithmetic of the setpoints and of the feedback is elementwise IEEE, the
  same in numba as in numpy), and the gait engine, motor model and measurements are the
  same functions (``model/engine.py``, ``model/motor.py``, ``check.observe``) compiled;
- the supervisor's rules that can fire on the physics (tracking, reach timeout,
  livelock, joint limits of the setpoints, the controlled stop and its timeout, a fall)
  are mirrored here from ``runtime/`` (the runtime's classes are plain Python): the
  parity tests (tests/test_fast_physics.py) hold them to the runtime's events, ticks,
  stop reasons and figures. Rules that cannot fire on simulated time (missed replies,
  overruns, the host-stall watchdog, servo-reported faults, late replies) are left out.
- the feasibility figures are the same :class:`~firmware_tools.physics.feasibility.
  Feasibility` observer on the Plant, sampled over the same ticks (``feasibility=False``
  leaves it out: the same run, its figures NaN, what the optimiser's fitnesses ask for);
- the model's cycle time, speed and nominal stance (for the livelock bound) come from a
  compiled pass of the reference simulator's loop, cached per gait.

Each tick's plant work (PhysicsBus.send: the reply, the command through the latency
queue, the servo law, one control period of MuJoCo steps with the torque-speed line and
the feasibility sampling) is one more compiled call (physics/native.py: MuJoCo's C
``mj_step`` from numba, the Plant's arithmetic, the same to the bit); without MuJoCo's
shared library it is the Plant's own Python, as the reference runs it.

One ``MjData`` per compiled model and worker (process or thread), reused across evaluations
(``mj_resetData`` + the start state, which is what a fresh one is); models are cached per
robot draw (by their MJCF), with the fields the Plant changes restored before each run.
What happens after a run ends (the safe stop's damping, the exits) is not simulated:
nothing is measured there.
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numba as nb
import numpy as np

from firmware_tools import JOINTS, LEGS
from firmware_tools.calibration.file import Calibration
from firmware_tools.model import kinematics
from firmware_tools.model.engine import (
    ADVANCED,
    LIFTED_OFF,
    SYNC_CODES,
    EngineEvent,
    GaitEngine,
    engine_advance,
    engine_complete,
    engine_start,
    engine_touch_down,
)
from firmware_tools.model.events import EVENTS
from firmware_tools.model.fitness import cycle_travel, swing_foot_below
from firmware_tools.model.gait import GaitTable
from firmware_tools.model.kinematics import feet_and_cg, frame_arrays
from firmware_tools.model.load import load_params, stance_torques
from firmware_tools.model.motor import MOTIONS, move_motors, retarget, step_motors
from firmware_tools.model.phases import PH_GROUP, PH_GROUPS, group_grounded
from firmware_tools.model.robot import RobotDescription
from firmware_tools.physics import check, native, support
from firmware_tools.physics.check import (
    FALL_HEIGHT,
    FALL_TILT,
    M_FROZEN,
    M_OBSERVED,
    M_STARTED,
    ModelFigures,
    PhysicsResult,
    new_measurements,
    observe,
    physics_result,
    physics_settings,
    start_state,
    steady_figures,
)
from firmware_tools.physics.model import PhysicsModel, mjcf
from firmware_tools.physics.perturb import NOMINAL, Perturbation
from firmware_tools.physics.plant import Plant
from firmware_tools.physics.support import SupportSampler, support_update
from firmware_tools.runtime.plausibility import (
    CalibrationRefused,
    check_calibration,
    check_rate_against_watchdog,
    plan_start,
)
from firmware_tools.runtime.summary import EXIT_FAULT, EXIT_OK, EXIT_PREFLIGHT, RunSummary
from firmware_tools.runtime.supervisor import (
    LivelockWatch,
    PreflightError,
    livelock_message,
    nominal_stance_ticks,
)
from firmware_tools.sim import batch

__all__ = ["fast_check", "fast_evaluate", "fast_model", "fast_one", "fast_one_lean",
           "fast_population", "fast_run", "warm_up"]


def _cache_dir() -> str:
    """numba's cache for these kernels: beside the batched evaluator's (keyed by the model
    sources it inlines), keyed again by this file and check.py, whose ``observe`` is
    inlined too, and support.py's ``support_update`` (numba itself checks only the
    kernel's own file)."""
    digest = hashlib.sha256()
    for path in (Path(__file__), Path(check.__file__), Path(support.__file__)):
        digest.update(path.read_bytes())
    return str(Path(nb.config.CACHE_DIR) / f"fast-{digest.hexdigest()[:12]}")


_saved_cache_dir = nb.config.CACHE_DIR
if _saved_cache_dir:  # set by the batched evaluator (or NUMBA_CACHE_DIR): a sub-folder
    nb.config.CACHE_DIR = _cache_dir()
_jit = nb.njit(cache=True, nogil=True)

# ------------------------------------------------------------------ the model's pass
_VALID, _SWING_BELOW, _DEAD = batch.VALID, batch.SWING_BELOW, batch.DEAD


@_jit
def _model_pass(W, rp, sync, ph, motion, par, mounts, cpsi, spsi, out):
    """The reference simulator's loop (sim/reference.py ``simulate``) for one gait, with
    its ``nominal_stance_steps`` watch: ``out`` = (steps, code, longest grounded run of a
    group of the phase structure ``ph``, in steps). ``par`` = (l1, l2, l3, q_min x3,
    q_max x3, max_step, dt, t_max, z_tol, m_motor / total_mass)."""
    l1, l2, l3 = par[0], par[1], par[2]
    q_min, q_max = par[3:6], par[6:9]
    max_step, dt, t_max, z_tol, mass_ratio = par[9], par[10], par[11], par[12], par[13]
    n_wp = rp.shape[0]
    k = np.empty(4, np.int64)
    grounded = np.empty(4, np.bool_)
    adv = np.empty(4, np.int64)
    went = np.empty(4, np.int64)
    touched = np.empty(4, np.bool_)
    reached = np.empty(4, np.bool_)
    fx, fy, fz = np.empty(4), np.empty(4), np.empty(4)
    q = np.empty((4, 3))
    tgt = np.empty((4, 3))
    turn = np.empty(1, np.int64)
    engine_start(ph, k, grounded, adv, turn)
    for leg in range(4):
        for j in range(3):
            q[leg, j] = W[leg, k[leg], j]
            tgt[leg, j] = q[leg, j]
    n_groups = ph[PH_GROUPS]
    run = np.zeros(4, np.int64)
    longest = np.zeros(4, np.int64)
    n = 0
    code = _VALID
    while True:
        for leg in range(4):
            reached[leg] = q[leg, 0] == tgt[leg, 0] and q[leg, 1] == tgt[leg, 1] and \
                q[leg, 2] == tgt[leg, 2]
        engine_advance(rp, ph, k, grounded, adv, reached, went, sync, turn, False)
        retarget(W, k, went, q_min, q_max, tgt)
        move_motors(q, tgt, max_step, motion)
        n += 1
        t = n * dt
        for leg in range(4):
            reached[leg] = q[leg, 0] == tgt[leg, 0] and q[leg, 1] == tgt[leg, 1] and \
                q[leg, 2] == tgt[leg, 2]
        engine_touch_down(rp, k, grounded, reached, touched)
        feet_and_cg(q, l1, l2, l3, mounts, cpsi, spsi, mass_ratio, fx, fy, fz)
        if swing_foot_below(fz, grounded, z_tol) >= 0:
            code = _SWING_BELOW
            break
        for g in range(n_groups):
            run[g] = run[g] + 1 if group_grounded(ph, grounded, g) else 0
            if run[g] > longest[g]:
                longest[g] = run[g]
        if engine_complete(adv, n_wp):
            break
        if t >= t_max:
            code = _DEAD
            break
    out[0] = n
    out[1] = code
    out[2] = longest.max()


_MODEL_CACHE: OrderedDict[tuple, tuple[ModelFigures, int]] = OrderedDict()
_MODEL_LOCK = threading.Lock()


def fast_model(gait: GaitTable, robot: RobotDescription) -> tuple[ModelFigures, int]:
    """The kinematic model's figures of ``gait`` (as ``check.model_figures``) and its
    nominal stance in model steps (as ``sim.reference.nominal_stance_steps``), from one
    compiled pass of the reference simulator's loop; cached per gait."""
    key = (robot.sha256, gait.event, gait.sync, gait.phases, gait.motion,
           gait.waypoints.tobytes(),
           gait.rp_array.tobytes())
    with _MODEL_LOCK:
        hit = _MODEL_CACHE.get(key)
        if hit is not None:
            _MODEL_CACHE.move_to_end(key)
            return hit
    W = np.ascontiguousarray(gait.waypoints, dtype=np.float64)
    rp = np.ascontiguousarray(gait.rp_array, dtype=np.bool_)
    ph = gait.phases.packed(gait.rp)
    par = np.array([robot.l1, robot.l2, robot.l3, *robot.q_min, *robot.q_max,
                    robot.v_m * robot.dt, robot.dt, robot.t_max, robot.z_tol,
                    robot.m_motor / robot.total_mass])
    mounts, cpsi, spsi = frame_arrays(robot)
    out = np.zeros(3, np.int64)
    _model_pass(W, rp, SYNC_CODES[gait.sync], ph, MOTIONS[gait.motion], par, mounts, cpsi,
                spsi, out)
    n, code, longest = int(out[0]), int(out[1]), int(out[2])
    t = n * robot.dt
    valid = code == _VALID
    speed = 0.0
    if valid:  # the reference's own arithmetic (simulate's stop())
        wp_feet = kinematics.waypoint_feet(gait.waypoints, robot)
        speed = cycle_travel(wp_feet, gait.rp_array, EVENTS[gait.event].travel,
                             gait.phases) / t
    stance = max(longest, 1) if valid else max(n, 1)
    hit = (steady_figures(valid, t, speed, gait, robot), stance)
    with _MODEL_LOCK:
        _MODEL_CACHE[key] = hit
        if len(_MODEL_CACHE) > 512:
            _MODEL_CACHE.popitem(last=False)
    return hit


@_jit
def _support_update(s, last, forces, site_xpos, feet, com, threshold, d_zs, count):
    """support.py's ``support_update`` compiled (the tick loop calls it once per measured
    gait tick, after the kernel's ``observe``)."""
    support_update(s, last, forces, site_xpos, feet, com, threshold, d_zs, count)


# ------------------------------------------------------------------- the tick kernel
# Integer state ``I``.
(I_PHASE, I_TICK, I_STOPPING, I_STOPREQ, I_SETTLE, I_HOLD, I_PENDING, I_TRACK_BAD,
 I_CYCLES, I_CYC_REP, I_ABORT, I_NEV, I_FAULT, I_FLEG, I_FJOINT, I_STOP_CYC) = range(16)
I_K, I_ADV, I_WENT, I_WAIT, I_HELD, I_TURN = 16, 20, 24, 28, 32, 36  # I_HELD: per group
I_SIZE = 37
# Bool state ``B``: grounded, at target, reference on target, touched, fresh replies.
B_GROUNDED, B_AT, B_REFON, B_TOUCHED, B_FRESH = 0, 4, 8, 12, 16
B_SIZE = 28
# (4, 3) float state ``J``.
J_REF, J_PREV, J_TARGET, J_FB, J_START, J_SIGN, J_OFFSET = range(7)
J_SIZE = 7
# Float state ``S``.
S_STOP_SINCE, S_FAULT_V, S_MAX_TRACK = range(3)
# Float parameters ``P`` and integer ones ``Q``.
(P_RATE, P_STEP, P_START_STEP, P_TOL, P_TRACK_TOL, P_Z0, P_STOP_TIMEOUT, P_T0, P_FALL_H,
 P_FALL_TILT) = range(10)
(Q_SYNC, Q_CYCLES, Q_SETTLE, Q_TRACK, Q_REACH, Q_LIVELOCK, Q_TORSO, Q_K, Q_MOTION) = range(9)
Q_FEET = 9  # 4 foot sites

PH_MOVE, PH_GAIT = 0, 1
SEND, DONE, FAULT = 0, 1, 2
F_NONE, F_TRACK, F_REACH, F_LIVELOCK, F_STOP_TIMEOUT, F_SETPOINT, F_FELL = range(7)
STOP_NONE, STOP_FELL, STOP_CYCLES = 0, 1, 2
EV_ADVANCE, EV_LIFT_OFF, EV_TOUCH_DOWN, EV_CYCLE = range(4)
EV_KINDS = ("advance", "lift-off", "touch-down", "cycle")


@_jit
def _push(ev, I, tick, kind, leg, waypoint):
    n = I[I_NEV]
    if n < ev.shape[0]:
        ev[n, 0] = tick
        ev[n, 1] = kind
        ev[n, 2] = leg
        ev[n, 3] = waypoint
    I[I_NEV] = n + 1


@_jit
def _outside(q, lo, hi):
    """The runtime's ``_outside`` for one joint: how far ``q`` lies out of [lo, hi]."""
    a = lo - q
    b = q - hi
    o = a if a >= b else b
    return o if o > 0.0 else 0.0


@_jit
def _send(J, I, S, P, qlim, cmd, ref, prev, grounded, G, mounts, cpsi, spsi, scr, tau):
    """The runtime's ``_send``: a setpoint further outside its joint limits than the last
    one is a fault (True); else the 12 commands through the calibration into ``cmd``
    (positions, velocities, and the ``grounded`` legs' load as feed-forward torque,
    model/load.py with ``G = load_params``)."""
    sign, offset = J[J_SIGN], J[J_OFFSET]
    for leg in range(4):
        for j in range(3):
            out = _outside(ref[leg, j], qlim[0, j], qlim[1, j])
            if out > 1e-9 and out > _outside(prev[leg, j], qlim[0, j], qlim[1, j]) + 1e-12:
                I[I_FAULT] = F_SETPOINT
                I[I_FLEG] = leg
                I[I_FJOINT] = j
                S[S_FAULT_V] = ref[leg, j]
                return True
    rate = P[P_RATE]
    for leg in range(4):
        for j in range(3):
            cmd[0, 3 * leg + j] = sign[leg, j] * ref[leg, j] + offset[leg, j]
            cmd[1, 3 * leg + j] = sign[leg, j] * ((ref[leg, j] - prev[leg, j]) * rate)
    if G[4] != 0.0:
        stance_torques(ref, grounded, G[0], G[1], G[2], mounts, cpsi, spsi, G[3], G[4],
                       scr[0], scr[1], scr[2], scr[3], tau)
    for leg in range(4):
        for j in range(3):
            cmd[2, 3 * leg + j] = sign[leg, j] * tau[leg, j] if G[4] != 0.0 else 0.0
    return False


@_jit
def _tick(W, rp, ph, J, I, B, S, P, Q, qlim, m, stance, ev, cmd, reply, xpos, xquat,
          site_xpos, now, G, mounts, cpsi, spsi, scr, tau):
    """One tick of the runtime (runtime/loop.py ``_move_to`` / ``_run_gait``), up to its
    commands in ``cmd`` (SEND); or the run's end: DONE (the controlled stop is complete)
    or FAULT (the fault in ``I[I_FAULT]``, what the runtime's safe stop would name)."""
    ref, prev, target, fb = J[J_REF], J[J_PREV], J[J_TARGET], J[J_FB]
    sign, offset = J[J_SIGN], J[J_OFFSET]
    k = I[I_K:I_K + 4]
    adv = I[I_ADV:I_ADV + 4]
    went = I[I_WENT:I_WENT + 4]
    waiting = I[I_WAIT:I_WAIT + 4]
    held = I[I_HELD:I_HELD + 4]
    turn = I[I_TURN:I_TURN + 1]
    grounded = B[B_GROUNDED:B_GROUNDED + 4]
    at = B[B_AT:B_AT + 4]
    refon = B[B_REFON:B_REFON + 4]
    touched = B[B_TOUCHED:B_TOUCHED + 4]
    fresh = B[B_FRESH:B_FRESH + 12]
    n_wp = Q[Q_K]
    # The replies collected while waiting for this release (runtime ``_feedback``).
    if I[I_PENDING]:
        for leg in range(4):
            for j in range(3):
                r = reply[3 * leg + j]
                got = np.isfinite(r)
                fresh[3 * leg + j] = got
                if got:
                    v = sign[leg, j] * (r - offset[leg, j])
                    if np.isfinite(v):
                        fb[leg, j] = v
    if I[I_PHASE] == PH_MOVE:
        # The bounded-speed move to the start pose, then the hold.
        prev[:, :] = ref
        step_motors(ref, J[J_START], P[P_START_STEP])
        if _send(J, I, S, P, qlim, cmd, ref, prev, grounded, G, mounts, cpsi, spsi, scr,
                 tau):
            return FAULT
        on = True
        for leg in range(4):
            for j in range(3):
                if ref[leg, j] != J[J_START][leg, j]:
                    on = False
        if on:
            I[I_HOLD] -= 1
            if I[I_HOLD] <= 0:  # the last move tick: its replies are not collected
                I[I_PHASE] = PH_GAIT
                I[I_PENDING] = 0
                ref[:, :] = J[J_START]
                target[:, :] = ref
                return SEND
        I[I_PENDING] = 1
        return SEND
    # ------------------------------------------------------------------ a gait tick
    if I[I_ABORT]:  # the runtime's _check_signals (a fall asked for the safe stop)
        I[I_FAULT] = F_FELL
        return FAULT
    tick = I[I_TICK]
    tol = P[P_TOL]
    for leg in range(4):
        on = True
        near = True
        for j in range(3):
            if ref[leg, j] != target[leg, j]:
                on = False
            if not abs(fb[leg, j] - target[leg, j]) < tol:
                near = False
        refon[leg] = on
        at[leg] = on and near
    cyc = adv.min() // n_wp
    if tick:
        # The last tick's engine events, then this tick's touch-downs.
        for leg in range(4):
            if went[leg] == LIFTED_OFF:
                _push(ev, I, tick, EV_LIFT_OFF, leg, k[leg])
            elif went[leg] == ADVANCED:
                _push(ev, I, tick, EV_ADVANCE, leg, k[leg])
        engine_touch_down(rp, k, grounded, at, touched)
        for leg in range(4):
            if touched[leg]:
                _push(ev, I, tick, EV_TOUCH_DOWN, leg, k[leg])
        cyc = adv.min() // n_wp
        if cyc > I[I_CYC_REP]:
            I[I_CYC_REP] = cyc
            _push(ev, I, tick, EV_CYCLE, -1, -1)
        I[I_CYCLES] = cyc
        if observe(m, stance, xpos, xquat, site_xpos, Q[Q_TORSO], Q[Q_FEET:Q_FEET + 4],
                   grounded, now - P[P_T0], cyc >= Q[Q_CYCLES], P[P_Z0], P[P_FALL_H],
                   P[P_FALL_TILT]):
            if I[I_STOPREQ] == STOP_NONE:
                I[I_STOPREQ] = STOP_FELL
            I[I_ABORT] = 1
        # Supervisor.tracking
        worst = 0.0
        wl, wj = 0, 0
        first = True
        for leg in range(4):
            for j in range(3):
                e = abs(fb[leg, j] - ref[leg, j]) if fresh[3 * leg + j] else 0.0
                if first or e > worst:
                    worst, wl, wj = e, leg, j
                    first = False
        if worst > S[S_MAX_TRACK]:
            S[S_MAX_TRACK] = worst
        I[I_TRACK_BAD] = I[I_TRACK_BAD] + 1 if worst > P[P_TRACK_TOL] else 0
        if I[I_TRACK_BAD] >= Q[Q_TRACK]:
            I[I_FAULT] = F_TRACK
            I[I_FLEG] = wl
            I[I_FJOINT] = wj
            return FAULT
        # Supervisor.reach
        for leg in range(4):
            waiting[leg] = waiting[leg] + 1 if (refon[leg] and not at[leg]) else 0
        for leg in range(4):
            if waiting[leg] >= Q[Q_REACH]:
                bj, be = 0, -1.0
                for j in range(3):
                    e = abs(fb[leg, j] - target[leg, j])
                    if e > be:
                        bj, be = j, e
                I[I_FAULT] = F_REACH
                I[I_FLEG] = leg
                I[I_FJOINT] = bj
                S[S_FAULT_V] = be
                return FAULT
        # LivelockWatch (a controlled stop holds four feet down on purpose)
        if I[I_STOPPING] == STOP_NONE:
            wait_any = False
            for leg in range(4):
                if refon[leg] and not at[leg]:
                    wait_any = True
            if not wait_any:
                for g in range(ph[PH_GROUPS]):
                    h = True
                    for leg in range(4):
                        if ph[PH_GROUP + leg] == g and not (grounded[leg] and at[leg]):
                            h = False
                    held[g] = held[g] + 1 if h else 0
                    if held[g] > Q[Q_LIVELOCK]:
                        I[I_FAULT] = F_LIVELOCK
                        I[I_FLEG] = g
                        I[I_FJOINT] = held[g]
                        return FAULT
        if I[I_STOPPING] != STOP_NONE:
            down = True
            for leg in range(4):
                if not (grounded[leg] and at[leg]):
                    down = False
            I[I_SETTLE] = I[I_SETTLE] + 1 if down else 0
            if I[I_SETTLE] >= Q[Q_SETTLE]:
                return DONE
            if now - S[S_STOP_SINCE] > P[P_STOP_TIMEOUT]:
                I[I_FAULT] = F_STOP_TIMEOUT
                return FAULT
    if I[I_STOPPING] == STOP_NONE:
        if I[I_STOPREQ] != STOP_NONE:
            I[I_STOPPING] = I[I_STOPREQ]
        elif cyc >= Q[Q_CYCLES]:
            I[I_STOPPING] = STOP_CYCLES
            I[I_STOP_CYC] = cyc
        if I[I_STOPPING] != STOP_NONE:
            S[S_STOP_SINCE] = now
    if I[I_STOPPING] != STOP_NONE:  # grounded legs hold; swinging ones land
        for leg in range(4):
            at[leg] = at[leg] and not grounded[leg]
    engine_advance(rp, ph, k, grounded, adv, at, went, Q[Q_SYNC], turn,
                   I[I_STOPPING] != STOP_NONE)
    retarget(W, k, went, qlim[0], qlim[1], target)
    prev[:, :] = ref
    move_motors(ref, target, P[P_STEP], Q[Q_MOTION])
    if _send(J, I, S, P, qlim, cmd, ref, prev, grounded, G, mounts, cpsi, spsi, scr,
                 tau):
        return FAULT
    I[I_TICK] = tick + 1
    I[I_PENDING] = 1
    if I[I_ABORT]:  # the next tick's _check_signals stops it; nothing is measured there
        I[I_FAULT] = F_FELL
        return FAULT
    return SEND


# ------------------------------------------------------------- models, one per process
#: The model fields the Plant may change while it runs (gains, limits): restored before
#: each run on a cached model, so it starts as a freshly compiled one.
_MUTABLE_FIELDS = ("actuator_gainprm", "actuator_biasprm", "actuator_forcerange",
                   "actuator_ctrlrange", "dof_damping", "dof_frictionloss", "dof_armature",
                   "jnt_stiffness")


class _Slot:
    """A compiled model of one robot draw, its one MjData and the fields to restore."""

    def __init__(self, pm: PhysicsModel) -> None:
        self.pm = pm
        self.data = pm.data()
        self.saved = [(name, getattr(pm.model, name).copy()) for name in _MUTABLE_FIELDS
                      if hasattr(pm.model, name)]

    def restore(self) -> None:
        for name, value in self.saved:
            getattr(self.pm.model, name)[...] = value


#: Per thread (a cluster's worker may run tasks on several threads): its models and data.
_LOCAL = threading.local()
_MAX_SLOTS = 96


def _slot(robot: RobotDescription, pert: Perturbation) -> _Slot:
    """The cached model of ``robot`` under ``pert`` (keyed by its MJCF: the hardware
    section is outside the robot's hash)."""
    robot_p = pert.robot(robot)
    options = pert.model_options(robot)
    # The servo's figures the plant applies (torque-speed line, latencies, noise) are not
    # all in the MJCF: the actuator model is part of the key.
    key = repr((mjcf(robot_p, **options), robot_p.actuator, sorted(options.items())))
    slots: OrderedDict[str, _Slot] | None = getattr(_LOCAL, "slots", None)
    if slots is None:
        slots = _LOCAL.slots = OrderedDict()
    slot = slots.get(key)
    if slot is None:
        slot = _Slot(PhysicsModel(robot_p, **options))
        slots[key] = slot
        if len(slots) > _MAX_SLOTS:
            slots.popitem(last=False)
    else:
        slots.move_to_end(key)
    return slot


# ------------------------------------------------------------------------ one run
_MAX_TICKS = 10**7  # a run the runtime's supervisor would never end (it always does)


def _fault_text(kind: int, I: np.ndarray, S: np.ndarray, robot: RobotDescription,
                settings: Any, livelock: LivelockWatch, gait: GaitTable) -> str:
    """The runtime's message for a fault the kernel found (the same words)."""
    leg, j = int(I[I_FLEG]), int(I[I_FJOINT])
    s = settings
    if kind == F_TRACK:
        return (f"tracking error of {LEGS[leg]} {JOINTS[j]} above {s.track_tol} rad for "
                f"{s.track_time} s")
    if kind == F_REACH:
        return (f"tracking error: {LEGS[leg]} did not reach its waypoint within "
                f"{s.reach_timeout:g} s ({JOINTS[j]} off by {float(S[S_FAULT_V]):.3f} rad)")
    if kind == F_LIVELOCK:
        return livelock_message(gait.phases, leg, j, s.rate, livelock)
    if kind == F_STOP_TIMEOUT:
        return f"four feet not down {s.stop_timeout:g} s after the stop"
    if kind == F_SETPOINT:
        q_min, q_max = robot.q_min_array, robot.q_max_array
        return (f"setpoint {LEGS[leg]} {JOINTS[j]} = {float(S[S_FAULT_V]):.4f} rad would "
                f"leave its joint limits [{q_min[j]}, {q_max[j]}]")
    if kind == F_FELL:
        return "fell"
    raise AssertionError(f"fault kind {kind}")


def fast_run(gait: GaitTable, robot: RobotDescription, cycles: int = 20,
             rate: float = 200.0, perturbation: Perturbation | None = None,
             events: bool = True, feasibility: bool = True, reach_tol: float | None = None
             ) -> tuple[PhysicsResult, RunSummary]:
    """The physics check of ``gait`` (as :func:`~firmware_tools.physics.check.physics_run`)
    with the runtime's rules compiled; the summary carries the engine events by tick
    (``events``), the ticks, cycles, how the run ended and its exit code.

    ``feasibility``: sample the feasibility figures after every MuJoCo step, as the
    reference does (physics/feasibility.py); without it they are NaN and the run is the
    same (the sampling only reads the physics) but costs less than half (a Python
    observer per MuJoCo step): what the optimiser's fitnesses, which do not use them,
    ask for.

    ``reach_tol``: the runtime's reach tolerance in rad instead of its default
    (``benchmarks/sprint_losses.py`` sweeps it)."""
    pert = perturbation or NOMINAL
    settings = physics_settings(rate, cycles, reach_tol)
    slot = _slot(robot, pert)
    pm = slot.pm
    slot.restore()
    d, z0 = start_state(pm, gait, slot.data)
    feas = native.feasibility(pm, d) if feasibility else None  # after every MuJoCo step
    plant = Plant(pm, d, rate, **pert.bus_options(),
                  observer=feas.step if feas is not None else None)
    # One control period: one compiled call stepping MuJoCo's C library directly (the
    # same steps, servo line and sampling as plant.advance; that without the library).
    advance = native.advancer(plant, feas)
    plant.reply()  # PhysicsBus's constructor takes a first reply
    summary = RunSummary(gait.name, gait.event)
    model, stance_steps = fast_model(gait, robot)
    m, stance = new_measurements()
    # The support, sampled on the gait ticks whose distance is measured (physics/support.py).
    sup = SupportSampler(pm, d, _support_update)
    sample = sup.sample

    def ended() -> tuple[PhysicsResult, RunSummary]:
        return physics_result(gait, cycles, m, summary.cycles, summary.exit_code,
                              summary.stop, model,
                              feas.result_fields() if feas is not None else None,
                              sup.result_fields(1.0 / rate), robot.static_bounds), summary

    # Pre-flight, with the runtime's own checks (the rate's whole timesteps: the Plant).
    check_rate_against_watchdog(rate, robot.actuator.watchdog)
    cal = Calibration(pert.calibration_error(), np.ones((4, 3), dtype=int), robot.reference())
    engine = GaitEngine.for_gait(gait)
    start = gait.waypoints[np.arange(4), engine.k].copy()
    try:
        try:
            check_calibration(cal, robot)
        except CalibrationRefused as exc:
            raise PreflightError(str(exc)) from None
        # PhysicsBus.read_positions: a command to the readings (limp: no torque), its reply.
        held = plant.reply()[0]
        res = plant.reply()
        zero = np.zeros(12)
        plant.command(held, zero, zero.copy(), zero.copy())
        advance()
        plan = plan_start(res[0], cal, robot, start)
    except PreflightError as exc:
        summary.stop, summary.exit_code = f"pre-flight failed: {exc}", EXIT_PREFLIGHT
        summary.faults.append(str(exc))
        return ended()
    plant.set_mode(list(range(12)), True)
    plant.reply()  # the enter-motor-mode replies
    cal = plan.calibration

    J = np.zeros((J_SIZE, 4, 3))
    J[J_REF] = plan.q_now
    J[J_FB] = plan.q_now
    J[J_START] = start
    J[J_SIGN] = cal.sign
    J[J_OFFSET] = cal.offset
    ist = np.zeros(I_SIZE, dtype=np.int64)
    ist[I_PHASE] = PH_MOVE
    ist[I_HOLD] = int(settings.settle_time * settings.rate)
    ist[I_K:I_K + 4] = engine.k
    ist[I_TURN] = engine.turn[0]
    bst = np.zeros(B_SIZE, dtype=np.bool_)
    bst[B_GROUNDED:B_GROUNDED + 4] = engine.grounded
    bst[B_FRESH:B_FRESH + 12] = True
    sst = np.zeros(3)
    period = 1.0 / settings.rate
    livelock = LivelockWatch(nominal_stance_ticks(stance_steps, robot.dt, settings.rate),
                             settings.livelock_factor)
    par = np.array([settings.rate, robot.v_m * period, settings.start_speed * period,
                    settings.reach_tol, settings.track_tol, z0, settings.stop_timeout, 0.0,
                    FALL_HEIGHT, FALL_TILT])
    qpar = np.array([SYNC_CODES[gait.sync], cycles, max(1, int(settings.settle_time *
                                                                settings.rate)),
                     settings.ticks(settings.track_time), settings.ticks(settings.reach_timeout),
                     livelock.limit, pm.torso, int(gait.rp_array.shape[0]),
                     MOTIONS[gait.motion], *pm.foot_sites],
                    dtype=np.int64)
    qlim = np.stack([robot.q_min_array, robot.q_max_array]).astype(np.float64)
    W = np.ascontiguousarray(gait.waypoints, dtype=np.float64)
    rp = np.ascontiguousarray(gait.rp_array, dtype=np.bool_)
    ph = engine.ph
    ev = np.zeros((64 * (cycles + 2) * len(rp) if events else 16, 4), dtype=np.int64)
    cmd = np.zeros((3, 12))
    load = load_params(robot)
    mounts, cpsi, spsi = frame_arrays(robot)
    scr = np.zeros((4, 4))
    tau = np.zeros((4, 3))
    act = robot.actuator
    kp = np.full(12, float(act.run_kp))
    kd = np.full(12, float(act.run_kd))
    # PhysicsBus.send per tick: the reply (into send.reply, read by the next tick), the
    # command, one period; in one compiled call with the direct calls (physics/native.py).
    send = native.sender(plant, advance, kp, kd)
    reply = send.reply
    xpos, xquat, site_xpos = d.xpos, d.xquat, d.site_xpos
    code = SEND
    for _ in range(_MAX_TICKS):
        if events and ist[I_NEV] + 16 > ev.shape[0]:
            ev = np.concatenate([ev, np.zeros_like(ev)])
        elif not events:
            ist[I_NEV] = 0  # events not kept: the buffer is scratch
        observed, frozen = m[M_OBSERVED], m[M_FROZEN]
        code = _tick(W, rp, ph, J, ist, bst, sst, par, qpar, qlim, m, stance, ev, cmd, reply,
                     xpos, xquat, site_xpos, d.time, load, mounts, cpsi, spsi, scr, tau)
        if m[M_OBSERVED] != observed and not frozen:  # a measured gait tick
            sample()
        if code != SEND:
            break
        if feas is not None and m[M_STARTED]:  # sampled while the distance is
            feas.active = not m[M_FROZEN]
        send(cmd)  # PhysicsBus.send: the reply, the command, one period
    else:
        raise RuntimeError(f"{gait.name}: the fast physics run did not end in "
                           f"{_MAX_TICKS} ticks")
    # Simulated seconds of physics this run stepped (the reference's total_time also has
    # the safe stop's damping and the exits, which are not simulated here).
    summary.total_time = float(d.time)
    summary.cycles = int(ist[I_CYCLES])
    summary.ticks = int(ist[I_TICK])
    summary.max_tracking_error = float(sst[S_MAX_TRACK])
    if code == DONE:
        summary.stop = f"controlled stop (completed {int(ist[I_STOP_CYC])} cycles)" \
            if ist[I_STOPPING] == STOP_CYCLES else "controlled stop (fell)"
        summary.exit_code = EXIT_OK
    else:
        reason = _fault_text(int(ist[I_FAULT]), ist, sst, robot, settings, livelock, gait)
        summary.faults.append(reason)
        summary.stop = f"safe stop: {reason}"
        summary.exit_code = EXIT_FAULT
    if events:
        summary.events = [(int(t), EngineEvent(EV_KINDS[int(kind)], int(leg), int(wp)))
                          for t, kind, leg, wp in ev[:int(ist[I_NEV])]]
    return ended()


def fast_check(gait: GaitTable, robot: RobotDescription, cycles: int = 20,
               rate: float = 200.0, perturbation: Perturbation | None = None,
               feasibility: bool = True, reach_tol: float | None = None) -> PhysicsResult:
    """:func:`~firmware_tools.physics.check.physics_check` on the fast evaluator."""
    return fast_run(gait, robot, cycles, rate, perturbation, events=False,
                    feasibility=feasibility, reach_tol=reach_tol)[0]


def fast_one(args: tuple) -> PhysicsResult:
    """One job ``(gait, robot, cycles, rate[, perturbation])``: the form executors map."""
    gait, robot, cycles, rate, *pert = args
    return fast_check(gait, robot, cycles=cycles, rate=rate,
                      perturbation=pert[0] if pert else None)


def fast_one_lean(args: tuple) -> PhysicsResult:
    """:func:`fast_one` without the feasibility figures (NaN): the same run, cheaper."""
    gait, robot, cycles, rate, *pert = args
    return fast_check(gait, robot, cycles=cycles, rate=rate,
                      perturbation=pert[0] if pert else None, feasibility=False)


def fast_evaluate(jobs: Sequence[tuple], executor: Any = None) -> list[PhysicsResult]:
    """A batch of (gait, robot, cycles, rate, perturbation) jobs, in order: here (each
    robot draw's model compiled once, one MjData reused) or on ``executor`` (``map``)."""
    if executor is not None:
        return list(executor.map(fast_one, list(jobs)))
    return [fast_one(j) for j in jobs]


def fast_population(gaits: list[GaitTable], robot: RobotDescription, cycles: int = 3,
                    rate: float = 200.0, workers: int = 1,
                    executor: Any = None) -> list[PhysicsResult]:
    """:func:`~firmware_tools.physics.check.physics_population` on the fast evaluator."""
    jobs = [(g, robot, cycles, rate) for g in gaits]
    if executor is not None or workers <= 1 or len(jobs) <= 1:
        return fast_evaluate(jobs, executor)
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    ctx = multiprocessing.get_context("fork")
    with ProcessPoolExecutor(workers, mp_context=ctx) as ex:
        return list(ex.map(fast_one, jobs, chunksize=max(1, len(jobs) // (4 * workers))))


def warm_up() -> float:
    """Compile (or load from numba's cache) the kernels; returns the seconds it took."""
    import time

    from firmware_tools.io.paths import packaged_gait
    from firmware_tools.model.gait import load_gait
    from firmware_tools.model.robot import load_robot

    t0 = time.perf_counter()
    robot = load_robot(packaged_gait("robot").with_name("robot.yaml"))
    fast_check(load_gait(packaged_gait("trot-sprint"), robot), robot, cycles=1)
    return time.perf_counter() - t0


nb.config.CACHE_DIR = _saved_cache_dir  # the kernels above are bound to their folder

if __name__ == "__main__":
    print(f"fast physics evaluator ready ({warm_up():.1f} s)")
