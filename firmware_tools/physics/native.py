# ruff: noqa: ANN001 - the numba kernels take arrays, typed by numba at their first call
"""The fast evaluator's plant tick in one compiled call: MuJoCo's C ``mj_step`` from numba.

:meth:`Plant.advance <firmware_tools.physics.plant.Plant.advance>` runs Python around every
MuJoCo step (the torque-speed line into the actuators' force range, the bindings'
``mj_step``, the feasibility observer), which cost the fast evaluator more than its
physics. Here one numba call runs a whole control period: per step the same torque-speed
line (``ActuatorModel.available_torque``'s arithmetic), ``mj_step`` called through a
function pointer of the very ``libmujoco`` the bindings loaded (``MjModel._address`` /
``MjData._address`` are the C structs), and the feasibility sampling
(:meth:`Feasibility.step <firmware_tools.physics.feasibility.Feasibility.step>`'s
arithmetic, ported; the contact forces from MuJoCo's own ``mj_contactForce``); and
:func:`sender` makes the whole of PhysicsBus.send one call per tick: the reply (reply
latency; the encoder noise drawn ahead in chunks from the Plant's own Generator, the same
calls in the same order, so the same numbers), ``Plant.command`` (the command latency's
queue, the real gains) and the period. The arithmetic is the Python path's, elementwise
IEEE in the same order, so the runs are the same to the bit
(tests/test_native_physics.py, and the parity tests against the reference).

What a direct C call gives up, and how it is made up for:

- **errors**: the bindings turn MuJoCo's fatal errors (``mju_error``: the arena or the
  stack out of memory) into ``mujoco.FatalError``; called directly, MuJoCo's default
  handler ends the process. They only come from memory: the first period of a fresh or
  reset ``MjData`` goes through the bindings, and then before every step the kernel
  checks MuJoCo's own high-water marks (``maxuse_stack + maxuse_arena``) against
  :data:`MEMORY_GUARD` of the arena; past it, and after any MuJoCo warning (``d.warning``:
  a diverging simulation, bad qacc / qvel / ctrl, which MuJoCo answers by resetting the
  data; contact or constraint lists full), the rest of the run is stepped through the
  bindings, as the reference is (the same C code: the same run, the warning on stdout
  as MuJoCo prints it, a later error a Python exception);
- **layout**: the few ``mjData`` / ``mjContact`` fields read from C (the contact list and
  its length, the memory figures) are located once per process on a small test model
  and checked against the bindings' own views of the same fields in several states; a
  library that cannot be found or fails the check leaves the Python path in force, with
  one warning line (:func:`status`). ``FIRMWARE_TOOLS_NATIVE_PHYSICS=0`` asks for the
  Python path (to compare the two).

The reference (PhysicsBus + runtime) never comes here: it stays on the Python Plant, the
independent side of the parity tests.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import struct
import sys
import threading
from pathlib import Path
from typing import Any

import numba as nb
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from firmware_tools.physics import feasibility as _feasibility_module
from firmware_tools.physics.feasibility import SATURATED, Feasibility
from firmware_tools.physics.model import PhysicsModel
from firmware_tools.physics.plant import Plant
from firmware_tools.sim import batch as _batch  # noqa: F401 - sets numba's cache folder

__all__ = ["ENV", "MEMORY_GUARD", "NativeFeasibility", "advancer", "feasibility", "reset",
           "sender", "status"]

#: ``0`` / ``off`` / ``no`` / ``false``: the Python path (the Plant's own advance).
ENV = "FIRMWARE_TOOLS_NATIVE_PHYSICS"
#: The share of MuJoCo's arena a run may have used (high-water mark) and stay on the direct
#: calls: MuJoCo gives this robot 14 MB and a walk uses 40 kB, so no plausible step jumps
#: from under an eighth to out of memory, which the direct call could not survive.
MEMORY_GUARD = 1 / 8


def _cache_dir() -> str:
    """numba's cache for these kernels: a sub-folder of the batched evaluator's, keyed by
    this file and feasibility.py (whose ``SATURATED`` the sampling inlines)."""
    digest = hashlib.sha256()
    for path in (Path(__file__), Path(_feasibility_module.__file__)):
        digest.update(path.read_bytes())
    return str(Path(nb.config.CACHE_DIR) / f"native-{digest.hexdigest()[:12]}")


_saved_cache_dir = nb.config.CACHE_DIR
if _saved_cache_dir:
    nb.config.CACHE_DIR = _cache_dir()
_jit = nb.njit(cache=True, nogil=True)


# -------------------------------------------------------------- calls and loads in C
@intrinsic
def _c_step(typingctx, fn, m, d):
    """``fn(m, d)``: ``void mj_step(const mjModel*, mjData*)`` at address ``fn``."""
    def codegen(context, builder, signature, args):
        i8p = ir.IntType(8).as_pointer()
        f = builder.inttoptr(args[0], ir.FunctionType(ir.VoidType(), [i8p, i8p]).as_pointer())
        builder.call(f, [builder.inttoptr(args[1], i8p), builder.inttoptr(args[2], i8p)])
        return context.get_dummy_value()
    return types.void(types.int64, types.int64, types.int64), codegen


@intrinsic
def _c_contact_force(typingctx, fn, m, d, i, out):
    """``void mj_contactForce(const mjModel*, const mjData*, int id, mjtNum result[6])``."""
    def codegen(context, builder, signature, args):
        i8p = ir.IntType(8).as_pointer()
        f64p = ir.DoubleType().as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [i8p, i8p, ir.IntType(32), f64p])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(args[1], i8p), builder.inttoptr(args[2], i8p),
                         builder.trunc(args[3], ir.IntType(32)),
                         builder.inttoptr(args[4], f64p)])
        return context.get_dummy_value()
    return types.void(types.int64, types.int64, types.int64, types.int64, types.int64), codegen


def _loader(width: int, llty: ir.Type, nbty: types.Type) -> Any:
    @intrinsic
    def load(typingctx, addr):
        def codegen(context, builder, signature, args):
            v = builder.load(builder.inttoptr(args[0], llty.as_pointer()))
            return builder.sext(v, ir.IntType(64)) if width < 64 else v
        return nbty(types.int64), codegen
    return load


_ld_i32 = _loader(32, ir.IntType(32), types.int64)  # an int field, widened
_ld_i64 = _loader(64, ir.IntType(64), types.int64)
_ld_f64 = _loader(64, ir.DoubleType(), types.float64)

# The kernel's integer configuration ``C``.
(C_STEP, C_FORCE, C_M, C_D, C_NCON, C_CONTACT, C_MAXSTACK, C_MAXARENA, C_NARENA, C_STRIDE,
 C_FRAME, C_GEOM1, C_GEOM2, C_FLOOR, C_NGEOM, C_F6) = range(16)
C_DOF, C_ACT, C_SITE, C_QPOS = 16, 28, 40, 44
C_SIZE = 56
# Its floats ``F``: the servo's line and the timestep.
F_STALL, F_W0, F_LIMIT, F_DT = range(4)
# The feasibility accumulators: floats ``A`` and integers ``N``.
A_PEAK_TAU, A_PEAK_RATIO, A_PEAK_SPEED, A_PEAK_FORCE, A_IMPULSE = range(5)
(N_SAMPLES, N_AIRBORNE, N_SATURATED, N_FASTEST, N_SLIPS, N_PREV, N_WARNINGS,
 N_GUARD) = range(8)
# What a period ended on.
DONE, GUARD, WARNED = 0, 1, 2
# ... and what a tick handed back for Python to do: the period's steps through the bindings
# (a fresh MjData's first period, or after the guard or a warning), or refills.
BINDINGS, NEED_NOISE, NEED_ROOM = 3, 4, 5
# The plant's state for a whole tick, ``T`` (integers; the offsets index ``W``, floats).
(T_TICKS, T_LAT, T_RLAT, T_QHEAD, T_QLEN, T_HHEAD, T_HLEN, T_NOISE_ON, T_NOISE_TICK, T_NIDX,
 T_DIRECT, T_PRIMED, T_STEPS, W_NOISE, W_KP, W_KD, W_LAST, W_QUEUE, W_HIST) = range(19)
T_SIZE = 19
W_KP_SCALE, W_KD_SCALE = 0, 1
#: One command block in ``W``: the Plant's five columns (position, velocity, kp, kd,
#: feed-forward torque), 12 each.
CMD = 60


@_jit
def _torque_line(C, F, qvel, fr):
    """``Plant._limit_torque``: ``ActuatorModel.available_torque`` at the joints' speed
    now, as the actuators' force range (np.clip's NaN passes through here too)."""
    stall, w0, lim = F[F_STALL], F[F_W0], F[F_LIMIT]
    for i in range(12):
        w = qvel[C[C_DOF + i]] / w0
        hi = stall * (1.0 - w)
        lo = -stall * (1.0 + w)
        if hi < -lim:
            hi = -lim
        elif hi > lim:
            hi = lim
        if lo < -lim:
            lo = -lim
        elif lo > lim:
            lo = lim
        a = C[C_ACT + i]
        fr[a, 0] = lo
        fr[a, 1] = hi


@_jit
def _sample(C, F, qvel, fr, tau_a, site_xpos, foot_of, A, N, fastest, slips, prev, f6,
            active):
    """``Feasibility.step`` after one MuJoCo step (the same arithmetic in the same order)."""
    if not active:
        N[N_PREV] = 0
        return
    N[N_SAMPLES] += 1
    peak_ratio = peak_tau = fastest_now = 0.0
    sat = 0
    for i in range(12):
        a = C[C_ACT + i]
        tau = tau_a[a]
        avail = fr[a, 1] if tau >= 0 else -fr[a, 0]
        t = abs(tau)
        # np.where(|tau| > 0, |tau| / np.maximum(avail, 1e-12), 0) (np.maximum passes NaN)
        ratio = t / (avail if not avail < 1e-12 else 1e-12) if t > 0 else 0.0
        w = abs(qvel[C[C_DOF + i]])
        if i == 0:
            peak_ratio, peak_tau, fastest_now = ratio, t, w
        else:  # ndarray.max: the largest, a NaN wins
            if ratio > peak_ratio or ratio != ratio:
                peak_ratio = ratio if peak_ratio == peak_ratio else peak_ratio
            if t > peak_tau or t != t:
                peak_tau = t if peak_tau == peak_tau else peak_tau
            if w > fastest_now or w != w:
                fastest_now = w if fastest_now == fastest_now else fastest_now
        if ratio >= SATURATED:
            sat += 1
    # Python's max(peak, x): x only when it is larger (a NaN x never is).
    if peak_ratio > A[A_PEAK_RATIO]:
        A[A_PEAK_RATIO] = peak_ratio
    N[N_SATURATED] += sat
    if peak_tau > A[A_PEAK_TAU]:
        A[A_PEAK_TAU] = peak_tau
    if fastest_now > A[A_PEAK_SPEED]:
        A[A_PEAK_SPEED] = fastest_now
    fastest[N[N_FASTEST]] = fastest_now
    N[N_FASTEST] += 1
    # Feasibility.vertical_forces: each foot's contacts, MuJoCo's own contact force.
    fz0 = fz1 = fz2 = fz3 = 0.0
    d = C[C_D]
    ncon = _ld_i32(d + C[C_NCON])
    base = _ld_i64(d + C[C_CONTACT])
    for i in range(ncon):
        c = base + i * C[C_STRIDE]
        g1 = _ld_i32(c + C[C_GEOM1])
        g2 = _ld_i32(c + C[C_GEOM2])
        foot = -1
        if 0 <= g1 < C[C_NGEOM]:
            foot = foot_of[g1]
        if foot < 0 and 0 <= g2 < C[C_NGEOM]:
            foot = foot_of[g2]
        if foot < 0:
            continue
        _c_contact_force(C[C_FORCE], C[C_M], d, i, C[C_F6])
        fr_ = c + C[C_FRAME]
        # The force in the contact frame (rows: normal, two tangents) to world, its z.
        z = _ld_f64(fr_ + 16) * f6[0] + _ld_f64(fr_ + 40) * f6[1] + _ld_f64(fr_ + 64) * f6[2]
        v = abs(z) if (g1 == C[C_FLOOR] or g2 == C[C_FLOOR]) else 0.0
        if foot == 0:
            fz0 += v
        elif foot == 1:
            fz1 += v
        elif foot == 2:
            fz2 += v
        else:
            fz3 += v
    if not (fz0 > 0.0 or fz1 > 0.0 or fz2 > 0.0 or fz3 > 0.0):
        N[N_AIRBORNE] += 1
    total = fz0 + fz1 + fz2 + fz3
    if total > A[A_PEAK_FORCE]:
        A[A_PEAK_FORCE] = total
    A[A_IMPULSE] += total * F[F_DT]
    dt = F[F_DT]
    for f in range(4):
        s = C[C_SITE + f]
        x, y = site_xpos[s, 0], site_xpos[s, 1]
        if N[N_PREV]:
            down = (fz0 if f == 0 else fz1 if f == 1 else fz2 if f == 2 else fz3) > 0.0
            if down:
                slips[N[N_SLIPS]] = np.hypot(x - prev[f, 0], y - prev[f, 1]) / dt
                N[N_SLIPS] += 1
        prev[f, 0] = x
        prev[f, 1] = y
    N[N_PREV] = 1


@_jit
def _period(C, F, n, qvel, fr, tau_a, site_xpos, foot_of, A, N, fastest, slips, prev, f6,
            warn, sample, active):
    """One control period: ``n`` times the torque-speed line, ``mj_step`` and (``sample``)
    the feasibility sampling. Returns the steps run and why it ended: DONE, or GUARD (the
    memory guard: the step not run) or WARNED (MuJoCo counted a warning in that step)."""
    d = C[C_D]
    limit = C[C_NARENA] * MEMORY_GUARD
    before = 0
    for k in range(warn.shape[0]):
        before += warn[k]
    for s in range(n):
        if _ld_i64(d + C[C_MAXSTACK]) + _ld_i64(d + C[C_MAXARENA]) > limit:
            N[N_GUARD] = 1
            return s, GUARD
        _torque_line(C, F, qvel, fr)
        _c_step(C[C_STEP], C[C_M], d)
        if sample:
            _sample(C, F, qvel, fr, tau_a, site_xpos, foot_of, A, N, fastest, slips, prev,
                    f6, active)
        after = 0
        for k in range(warn.shape[0]):
            after += warn[k]
        if after != before:
            N[N_WARNINGS] += after - before
            return s + 1, WARNED
    return n, DONE


@_jit
def _finish_tick(C, T, W, qpos):
    """The end of ``Plant.advance``: the tick counted, the joint state into the history."""
    T[T_TICKS] += 1
    if T[T_RLAT]:
        cap = T[T_RLAT] + 1
        if T[T_HLEN] == cap:  # deque(maxlen): the oldest goes
            slot = T[T_HHEAD]
            T[T_HHEAD] = (slot + 1) % cap
        else:
            slot = (T[T_HHEAD] + T[T_HLEN]) % cap
            T[T_HLEN] += 1
        h = T[W_HIST] + 12 * slot
        for i in range(12):
            W[h + i] = qpos[C[C_QPOS + i]]


@_jit
def _put_command(T, W, at, cmd):
    """One command block at ``W[at:at + CMD]``: ``cmd``'s positions, velocities and torques
    with the gains in force (the Plant's ``cols``)."""
    for i in range(12):
        W[at + i] = cmd[0, i]
        W[at + 12 + i] = cmd[1, i]
        W[at + 24 + i] = W[T[W_KP] + i]
        W[at + 36 + i] = W[T[W_KD] + i]
        W[at + 48 + i] = cmd[2, i]


@_jit
def _tick(C, F, T, W, nbuf, cmd, reply, mode, qpos, qvel, fr, tau_a, site_xpos, ctrl, bias,
          foot_of, A, N, fastest, slips, prev, f6, warn, sample, active):
    """PhysicsBus.send as the fast evaluator calls it, in one call: the reply (the joint
    state now or ``reply_latency`` ticks old, with this tick's encoder noise, into
    ``reply``), ``Plant.command`` of ``cmd`` (its latency queue, the law in force as the
    actuators' gains and control) and the period. Returns (steps run, why): DONE (the tick
    complete), or what Python is to do first: the period through the bindings
    (BINDINGS; GUARD / WARNED: its remaining steps), or refill the noise (NEED_NOISE) or
    grow the sampling buffers (NEED_ROOM) and call again (nothing done yet)."""
    n = T[T_STEPS]
    if sample and (N[N_FASTEST] + n > fastest.shape[0] or
                   N[N_SLIPS] + 4 * n > slips.shape[0]):
        return 0, NEED_ROOM
    fresh = T[T_NOISE_ON] and T[T_NOISE_TICK] != T[T_TICKS]
    if fresh and T[T_NIDX] >= nbuf.shape[0]:
        return 0, NEED_NOISE
    # Plant.reply
    if fresh:
        k = T[T_NIDX]
        for i in range(12):
            W[T[W_NOISE] + i] = nbuf[k, i]
        T[T_NIDX] = k + 1
        T[T_NOISE_TICK] = T[T_TICKS]
    h = T[W_HIST] + 12 * T[T_HHEAD]
    for i in range(12):
        q = W[h + i] if T[T_RLAT] else qpos[C[C_QPOS + i]]
        reply[i] = q + W[T[W_NOISE] + i] if T[T_NOISE_ON] else q
    # Plant.command: the five columns, through the queue
    last = T[W_LAST]
    lat = T[T_LAT]
    if lat:
        cap = lat + 1
        _put_command(T, W, T[W_QUEUE] + CMD * ((T[T_QHEAD] + T[T_QLEN]) % cap), cmd)
        T[T_QLEN] += 1
        if T[T_QLEN] > lat:  # the oldest arrives; else the last one stays in force
            e = T[W_QUEUE] + CMD * T[T_QHEAD]
            for i in range(CMD):
                W[last + i] = W[e + i]
            T[T_QHEAD] = (T[T_QHEAD] + 1) % cap
            T[T_QLEN] -= 1
    else:
        _put_command(T, W, last, cmd)
    # Plant._apply: ctrl = kp q* + kd dq* + tau_ff, bias = -kp q - kd dq (real gains)
    for i in range(12):
        kp = W[last + 24 + i] * W[W_KP_SCALE] if mode[i] else 0.0
        kd = W[last + 36 + i] * W[W_KD_SCALE] if mode[i] else 0.0
        a = C[C_ACT + i]
        bias[a, 1] = -kp
        bias[a, 2] = -kd
        ctrl[a] = kp * W[last + i] + kd * W[last + 12 + i] + (W[last + 48 + i] if mode[i]
                                                              else 0.0)
    if not T[T_PRIMED]:
        d = C[C_D]
        T[T_PRIMED] = _ld_i64(d + C[C_MAXSTACK]) + _ld_i64(d + C[C_MAXARENA]) > 0
    if not (T[T_DIRECT] and T[T_PRIMED]):
        return 0, BINDINGS
    done, why = _period(C, F, n, qvel, fr, tau_a, site_xpos, foot_of, A, N, fastest, slips,
                        prev, f6, warn, sample, active)
    if why != DONE:
        T[T_DIRECT] = 0
        return done, why
    _finish_tick(C, T, W, qpos)
    return n, DONE


# ----------------------------------------------------------- the library and its layout
class _Native:
    """The library's entry points and the layout figures the kernel reads C with."""

    def __init__(self, step: int, force: int, layout: dict[str, int], path: str) -> None:
        self.step, self.force, self.layout, self.path = step, force, layout, path


_STATE: dict[str, Any] = {}
_LOCK = threading.Lock()

_TEST_MODEL = """<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <body pos="0 0 0.05"><freejoint/><geom type="sphere" size="0.05"/></body>
    <body pos="0.2 0 0.05"><freejoint/><geom type="box" size="0.04 0.04 0.04"/></body>
  </worldbody>
</mujoco>"""


def _library(mujoco: Any) -> Path:
    folder = Path(mujoco.__file__).parent
    for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        found = sorted(folder.glob(pattern))
        if found:
            return found[0]
    raise OSError(f"no MuJoCo shared library in {folder}")


def _raw(addr: int, size: int) -> bytes:
    return ctypes.string_at(addr, size)


def _i32(addr: int) -> int:
    return struct.unpack("<i", _raw(addr, 4))[0]


def _i64(addr: int) -> int:
    return struct.unpack("<q", _raw(addr, 8))[0]


def _find(addr: int, start: int, stop: int, fmt: str, value: object) -> int:
    """The first offset in [start, stop) of ``addr``'s struct holding ``value`` (aligned)."""
    size = struct.calcsize(fmt)
    for off in range(start, stop, size):
        if struct.unpack(fmt, _raw(addr + off, size))[0] == value:
            return off
    raise OSError(f"no {fmt} field {value!r} in the struct")


def _layout(mujoco: Any) -> dict[str, int]:
    """The offsets of the ``mjData`` and ``mjContact`` fields the kernel reads, found on a
    small model and checked against the bindings' views in several states."""
    m = mujoco.MjModel.from_xml_string(_TEST_MODEL)
    d = mujoco.MjData(m)
    a = d._address
    lay: dict[str, int] = {}
    # The header (mjdata.h): narena first; maxuse_stack, maxuse_arena after the pointers.
    lay["narena"] = 0
    warn = d.warning.lastinfo.ctypes.data - a  # the diagnostics (the bindings' view)
    if not 0 < warn < 1 << 24 or warn % 4 or d.warning.number.ctypes.data - a != warn + 4:
        raise OSError("mjData.warning is not where mjdata.h puts it")
    warn -= warn % 8
    lay["warning"] = warn
    for _ in range(200):
        mujoco.mj_step(m, d)
    if d.ncon < 2:
        raise OSError("the test model has no contacts")
    lay["maxuse_stack"] = _find(a, 8, 256, "<q", int(d.maxuse_stack))
    lay["maxuse_arena"] = _find(a, 8, 256, "<q", int(d.maxuse_arena))
    saved = d.time
    d.time = 1234.5678125
    t = _find(a, warn, warn + 4096, "<d", d.time)
    d.time = saved
    # ncon: the first of the variable sizes, between the diagnostics and time.
    lay["ncon"] = _find(a, warn + 8 * len(d.warning.number), t, "<i", int(d.ncon))
    qpos = _find(a, t, t + 1024, "<Q", d.qpos.ctypes.data)
    con = d.contact
    fields = {name: getattr(con, name).ctypes.data for name in ("dist", "pos", "frame",
                                                                 "geom1", "geom2", "dim",
                                                                 "efc_address")}
    base = min(fields.values())
    lay["contact"] = _find(a, qpos, qpos + 8 * 1024, "<Q", base)
    lay["stride"] = con.frame.strides[0]
    lay["frame"] = fields["frame"] - base
    lay["geom1"] = fields["geom1"] - base
    lay["geom2"] = fields["geom2"] - base
    if con.frame.strides[1] != 8 or lay["stride"] < 8 * 13:
        raise OSError("mjContact.frame is not 9 doubles")
    _check(mujoco, m, d, lay)
    # Other states: in the air (no contact), and moved on.
    d2 = mujoco.MjData(m)
    d2.qpos[2] = d2.qpos[9] = 1.0
    mujoco.mj_forward(m, d2)
    _check(mujoco, m, d2, lay)
    for _ in range(50):
        mujoco.mj_step(m, d)
    _check(mujoco, m, d, lay)
    return lay


def _check(mujoco: Any, m: Any, d: Any, lay: dict[str, int]) -> None:
    a = d._address
    got = {"narena": _i64(a + lay["narena"]), "maxuse_stack": _i64(a + lay["maxuse_stack"]),
           "maxuse_arena": _i64(a + lay["maxuse_arena"]), "ncon": _i32(a + lay["ncon"])}
    want = {"narena": d.narena, "maxuse_stack": d.maxuse_stack,
            "maxuse_arena": d.maxuse_arena, "ncon": d.ncon}
    if got != want:
        raise OSError(f"mjData layout: read {got}, the bindings say {want}")
    base = _i64(a + lay["contact"])
    f6 = np.zeros(6)
    for i in range(d.ncon):
        c = base + i * lay["stride"]
        frame = np.frombuffer(_raw(c + lay["frame"], 72))
        if not (np.array_equal(frame, d.contact.frame[i])
                and _i32(c + lay["geom1"]) == d.contact.geom1[i]
                and _i32(c + lay["geom2"]) == d.contact.geom2[i]):
            raise OSError(f"mjContact layout: contact {i} reads otherwise than the bindings")
        mujoco.mj_contactForce(m, d, i, f6)


def _load() -> _Native | None:
    """The library, or None (with the reason in ``_STATE['reason']``)."""
    if os.environ.get(ENV, "1").strip().lower() in ("0", "off", "no", "false"):
        _STATE["reason"] = f"{ENV}={os.environ[ENV]}"
        return None
    try:
        import mujoco

        path = _library(mujoco)
        lib = ctypes.CDLL(str(path))
        lib.mj_version.restype = ctypes.c_int
        if lib.mj_version() != mujoco.mj_version():
            raise OSError(f"{path.name} is MuJoCo {lib.mj_version()}, the bindings "
                          f"{mujoco.mj_version()}")
        step = ctypes.cast(lib.mj_step, ctypes.c_void_p).value
        force = ctypes.cast(lib.mj_contactForce, ctypes.c_void_p).value
        layout = _layout(mujoco)
        native = _Native(int(step), int(force), layout, str(path))
        _verify(native)
        return native
    except Exception as exc:  # noqa: BLE001 - any failure means: the Python path
        _STATE["reason"] = f"{type(exc).__name__}: {exc}"
        print(f"firmware-tools: the fast physics steps MuJoCo through its Python bindings "
              f"(slower): the direct C calls are unavailable ({_STATE['reason']})",
              file=sys.stderr)
        return None


def _verify(native: _Native) -> None:
    """A third of a second of the default robot dropped and kicked, both ways (the Plant's
    Python, and :func:`sender`'s compiled ticks): the same state, replies and feasibility
    figures to the bit, or the Python path."""
    from firmware_tools.model.robot import load_robot

    pm = PhysicsModel(load_robot())
    kp, kd = np.full(12, 20.0), np.full(12, 0.5)
    runs = []
    for direct in (False, True):
        d = pm.data()
        d.qpos[2] = 0.1
        feas = NativeFeasibility(pm, d) if direct else Feasibility(pm, d)
        feas.active = True
        plant = Plant(pm, d, 200.0, observer=feas.step, latency=1, reply_latency=1)
        plant.set_mode(list(range(12)), True)
        send = _Sender(_Advance(plant, feas, native), kp, kd) if direct else None
        replies = []
        cmd = np.zeros((3, 12))
        for tick in range(70):
            cmd[0] = 0.4 * np.sin(np.arange(12) + tick / 5.0)
            cmd[2] = 0.2 * np.cos(np.arange(12) + tick / 7.0)
            if send is not None:
                send(cmd)
                replies.append(send.reply.copy())
            else:
                replies.append(plant.reply()[0])
                plant.command(cmd[0].copy(), cmd[1].copy(), kp, kd, cmd[2].copy())
                plant.advance()
        runs.append((d.qpos.copy(), d.qvel.copy(), np.array(replies), d.ncon,
                     feas.figures().to_dict()))
    (q0, v0, r0, n0, f0), (q1, v1, r1, n1, f1) = runs
    if not (np.array_equal(q0, q1) and np.array_equal(v0, v1) and np.array_equal(r0, r1)
            and n0 == n1 and f0 == f1 and f0["samples"] == 350 and f0["impact"]
            and f0["slip_max"]):
        raise OSError("a direct mj_step loop does not reproduce the bindings' run")


def _native() -> _Native | None:
    with _LOCK:
        if "native" not in _STATE:
            _STATE["native"] = None  # (while loading: _verify runs the Python path)
            _STATE["native"] = _load()
        return _STATE["native"]


def status() -> str:
    """One line: whether the fast evaluator steps MuJoCo directly, or why not."""
    native = _native()
    if native is not None:
        return f"direct C calls into {native.path}"
    return f"through the Python bindings ({_STATE.get('reason', 'unavailable')})"


def reset() -> None:
    """Forget the library: the next run looks for it again (and reads ``ENV`` again), so
    a test or a benchmark can switch between the two paths in one process."""
    with _LOCK:
        _STATE.clear()


# ------------------------------------------------------------------ the plant's period
class NativeFeasibility(Feasibility):
    """:class:`Feasibility` whose accumulators live in arrays the kernel writes; the
    figures are computed by the parent from them, the same way."""

    def __init__(self, pm: PhysicsModel, data: object) -> None:
        super().__init__(pm, data)
        self.A = np.zeros(5)
        self.N = np.zeros(8, dtype=np.int64)
        self.fastest_buf = np.zeros(1024)
        self.slips_buf = np.zeros(4096)
        self.prev = np.zeros((4, 2))
        ngeom = int(pm.model.ngeom)
        self.foot_of = np.full(ngeom, -1, dtype=np.int64)
        for i, g in enumerate(pm.foot_geoms):
            self.foot_of[int(g)] = i
        self.native = False  # set by the period that samples here

    def reserve(self, steps: int) -> None:
        """Room for ``steps`` more samples in the buffers."""
        n = self.N
        while n[N_FASTEST] + steps > self.fastest_buf.shape[0]:
            self.fastest_buf = np.concatenate([self.fastest_buf, self.fastest_buf])
        while n[N_SLIPS] + 4 * steps > self.slips_buf.shape[0]:
            self.slips_buf = np.concatenate([self.slips_buf, self.slips_buf])

    def step(self) -> None:  # the Python path's observer: the same sampling, compiled
        self.reserve(1)
        _sample(self._C, self._F, self.d.qvel, self.pm.model.actuator_forcerange,
                self.d.actuator_force, self.d.site_xpos, self.foot_of, self.A, self.N,
                self.fastest_buf, self.slips_buf, self.prev, self._f6, self.active)

    def bind(self, C: np.ndarray, F: np.ndarray, f6: np.ndarray) -> None:
        self._C, self._F, self._f6 = C, F, f6

    def figures(self) -> Any:
        if getattr(self, "_C", None) is not None:
            a, n = self.A, self.N
            self.n = int(n[N_SAMPLES])
            self.airborne_steps = int(n[N_AIRBORNE])
            self.saturated_samples = int(n[N_SATURATED])
            self.peak_tau = float(a[A_PEAK_TAU])
            self.peak_ratio = float(a[A_PEAK_RATIO])
            self.peak_speed = float(a[A_PEAK_SPEED])
            self.peak_force = float(a[A_PEAK_FORCE])
            self.impulse = float(a[A_IMPULSE])
            self.fastest = self.fastest_buf[:int(n[N_FASTEST])].tolist()
            self.slips = self.slips_buf[:int(n[N_SLIPS])].tolist()
        return super().figures()


def _config(native: _Native, pm: PhysicsModel, d: Any, f6: np.ndarray) -> tuple:
    lay = native.layout
    C = np.zeros(C_SIZE, dtype=np.int64)
    C[[C_STEP, C_FORCE, C_M, C_D]] = native.step, native.force, pm.model._address, d._address
    C[[C_NCON, C_CONTACT, C_MAXSTACK, C_MAXARENA, C_NARENA, C_STRIDE, C_FRAME, C_GEOM1,
       C_GEOM2]] = (lay["ncon"], lay["contact"], lay["maxuse_stack"], lay["maxuse_arena"],
                    int(d.narena), lay["stride"], lay["frame"], lay["geom1"], lay["geom2"])
    C[C_FLOOR], C[C_NGEOM], C[C_F6] = pm.floor, pm.model.ngeom, f6.ctypes.data
    C[C_DOF:C_DOF + 12] = pm.dof_adr
    C[C_ACT:C_ACT + 12] = pm.act
    C[C_SITE:C_SITE + 4] = pm.foot_sites
    C[C_QPOS:C_QPOS + 12] = pm.qpos_adr
    s = pm.servo
    F = np.array([s.stall_torque, s.no_load_speed, s.torque_limit, float(pm.model.opt.timestep)])
    return C, F


class _Advance:
    """``Plant.advance`` with the period in one kernel call; after the memory guard or a
    MuJoCo warning, the Plant's own per-step Python path (the bindings' ``mj_step``) for
    the rest of the run."""

    def __init__(self, plant: Plant, feas: Feasibility | None, native: _Native) -> None:
        self.plant, self.feas = plant, feas
        pm, d = plant.pm, plant.d
        self.f6 = np.zeros(6)
        self.C, self.F = _config(native, pm, d, self.f6)
        if isinstance(feas, NativeFeasibility):
            feas.bind(self.C, self.F, self.f6)
            self.sink = feas
        else:  # no figures: scratch accumulators (the kernel does not sample)
            self.sink = NativeFeasibility(pm, d)
        self.args = (plant.d.qvel, pm.model.actuator_forcerange, d.actuator_force,
                     d.site_xpos, self.sink.foot_of)
        self.warn = d.warning.number
        self.sample = feas is not None
        self.direct = True
        self.primed = False
        #: Why the run left the direct calls (None while on them).
        self.left: str | None = None

    def __call__(self) -> None:
        plant, feas, sink = self.plant, self.feas, self.sink
        n = plant.steps_per_cycle
        done = 0
        if self.direct and not self.primed:  # a fresh or reset MjData: a period through
            d = plant.d  # the bindings first, so the guard has MuJoCo's high-water marks
            self.primed = d.maxuse_stack + d.maxuse_arena > 0
        if self.direct and self.primed:
            if self.sample:
                sink.reserve(n)
            done, why = _period(self.C, self.F, n, *self.args, sink.A, sink.N,
                                sink.fastest_buf, sink.slips_buf, sink.prev, self.f6,
                                self.warn, self.sample, bool(feas.active) if feas else False)
            if why != DONE:
                self.direct = False
                self.left = ("the memory guard" if why == GUARD else
                             f"MuJoCo warning(s) {self.warn.tolist()}")
        # The Plant's own steps for the rest (its observer is feas.step: compiled too).
        plant.run_steps(n - done)
        plant.end_period()


class _Sender:
    """One tick of the plant as PhysicsBus.send does it (the reply into :attr:`reply`, the
    command, the period) in one compiled call (:func:`_tick`), from the Plant's state
    when it is made; the Plant's own queues, history and noise are not used after."""

    NOISE_CHUNK = 256  # ticks of encoder noise drawn at a time (the same Generator calls)

    def __init__(self, period: _Advance, kp: np.ndarray, kd: np.ndarray) -> None:
        self.period = period
        plant = self.plant = period.plant
        lat, rlat = int(plant.latency), int(plant.reply_latency)
        size = 38 + CMD * (lat + 2) + 12 * (rlat + 1)
        W = self.W = np.zeros(size)
        T = self.T = np.zeros(T_SIZE, dtype=np.int64)
        T[W_NOISE], T[W_KP], T[W_KD], T[W_LAST] = 2, 14, 26, 38
        T[W_QUEUE] = 38 + CMD
        T[W_HIST] = T[W_QUEUE] + CMD * (lat + 1)
        W[W_KP_SCALE], W[W_KD_SCALE] = plant.kp_scale, plant.kd_scale
        W[14:26], W[26:38] = kp, kd
        T[T_TICKS], T[T_LAT], T[T_RLAT], T[T_STEPS] = plant.ticks, lat, rlat, \
            plant.steps_per_cycle
        last = T[W_LAST]
        W[last:last + CMD] = np.concatenate(plant._last)
        for j, cols in enumerate(plant._queue):
            W[T[W_QUEUE] + CMD * j:T[W_QUEUE] + CMD * (j + 1)] = np.concatenate(cols)
        T[T_QLEN] = len(plant._queue)
        for j, state in enumerate(plant._history):
            W[T[W_HIST] + 12 * j:T[W_HIST] + 12 * (j + 1)] = state[0]
        T[T_HLEN] = len(plant._history)
        T[T_NOISE_ON] = plant.encoder_noise > 0.0
        T[T_NOISE_TICK] = plant._noise_tick
        W[2:14] = plant._noise
        self.nbuf = np.zeros((0, 12))
        T[T_DIRECT], T[T_PRIMED] = period.direct, period.primed
        self.reply = np.zeros(12)
        d, m = plant.d, plant.model
        self.args = (plant.motor_mode, d.qpos, d.qvel, m.actuator_forcerange, d.actuator_force,
                     d.site_xpos, d.ctrl, m.actuator_biasprm, period.sink.foot_of)
        self._bind()

    def _bind(self) -> None:
        """The kernel's arguments before and after ``cmd`` (again after a refill)."""
        period, sink = self.period, self.period.sink
        self.head = (period.C, period.F, self.T, self.W, self.nbuf)
        self.tail = (self.reply, *self.args, sink.A, sink.N, sink.fastest_buf, sink.slips_buf,
                     sink.prev, period.f6, period.warn, period.sample)

    def __call__(self, cmd: np.ndarray) -> None:
        """Send ``cmd`` ((3, 12): positions, velocities and feed-forward torques; the gains
        given at the start)."""
        feas = self.period.feas
        while True:
            done, why = _tick(*self.head, cmd, *self.tail,
                              feas.active if feas is not None else False)
            if why == DONE:
                return
            if why == NEED_NOISE:
                self.T[T_NIDX] = 0
                self.nbuf = self.plant.rng.normal(0.0, self.plant.encoder_noise,
                                                  (self.NOISE_CHUNK, 12))
                self._bind()
            elif why == NEED_ROOM:
                self.period.sink.reserve(int(self.T[T_STEPS]))
                self._bind()
            else:
                break
        period = self.period
        if why in (GUARD, WARNED):
            period.direct = False
            period.left = ("the memory guard" if why == GUARD else
                           f"MuJoCo warning(s) {period.warn.tolist()}")
        plant = self.plant  # the period's other steps, as Plant.advance runs them
        plant.run_steps(int(self.T[T_STEPS]) - done)
        _finish_tick(self.period.C, self.T, self.W, plant.d.qpos)


class _PythonSender:
    """The same tick on the Plant's own Python (without the direct calls)."""

    def __init__(self, plant: Plant, advance: Any, kp: np.ndarray, kd: np.ndarray) -> None:
        self.plant, self.advance, self.kp, self.kd = plant, advance, kp, kd
        self.reply = np.zeros(12)

    def __call__(self, cmd: np.ndarray) -> None:
        self.reply[:] = self.plant.reply()[0]
        self.plant.command(cmd[0].copy(), cmd[1].copy(), self.kp, self.kd, cmd[2].copy())
        self.advance()


def sender(plant: Plant, advance: Any, kp: np.ndarray, kd: np.ndarray) -> Any:
    """``send(cmd)``: PhysicsBus.send's reply (into ``send.reply``), command of ``cmd``
    ((3, 12) positions, velocities and torques, the gains ``kp`` / ``kd``) and one period, for the
    fast evaluator's tick loop; one compiled call when ``advance`` is :func:`advancer`'s."""
    if isinstance(advance, _Advance):
        return _Sender(advance, np.asarray(kp, dtype=float), np.asarray(kd, dtype=float))
    return _PythonSender(plant, advance, kp, kd)


def feasibility(pm: PhysicsModel, data: object) -> Feasibility:
    """The feasibility observer for a fast run: the compiled one when the direct calls are
    available (:func:`advancer` then samples into it), else :class:`Feasibility`."""
    if _native() is None:
        return Feasibility(pm, data)
    feas = NativeFeasibility(pm, data)
    f6 = np.zeros(6)
    C, F = _config(_native(), pm, data, f6)
    feas.bind(C, F, f6)
    return feas


def advancer(plant: Plant, feas: Feasibility | None = None) -> Any:
    """What runs one control period of ``plant`` for the fast evaluator: a compiled call
    (sampling ``feas``, made by :func:`feasibility`), or ``plant.advance`` without the
    direct calls."""
    native = _native()
    if native is None:
        return plant.advance
    return _Advance(plant, feas, native)


def warm_up() -> None:
    """Load the library and compile (or load from the cache) the kernels."""
    _native()


nb.config.CACHE_DIR = _saved_cache_dir  # the kernels above are bound to their folder
