"""The fitness rules of SPEC §6 and §6b: validity, stability, level, slip, speed.

The per-step rules are written once, in plain loops over the four feet that
numba also compiles, so the reference simulator and the batched evaluator
apply literally the same rules. Speeds come from the waypoints (numpy,
batched over any leading shape).
"""

from __future__ import annotations

import math

import numpy as np

from firmware_tools.model.events import TRAVEL_YAW
from firmware_tools.model.jit import jitable
from firmware_tools.model.phases import Phases, default_phases, per_cycle_travel

FITNESSES = ("grounded", "report")  # the simulator's; optimise also takes "physics"

# ------------------------------------------------------------------ per step


@jitable
def swing_foot_below(z: np.ndarray, grounded: np.ndarray, z_tol: float) -> int:
    """Validity (§6): index of a swing foot lower than the highest grounded foot by
    more than ``z_tol``, or -1 when the state is valid."""
    z_hi = -math.inf
    for leg in range(4):
        if grounded[leg] and z[leg] > z_hi:
            z_hi = z[leg]
    if z_hi == -math.inf:
        return -1
    for leg in range(4):
        if not grounded[leg] and z[leg] < z_hi - z_tol:
            return leg
    return -1


@jitable
def grounded_pair(grounded: np.ndarray) -> tuple[int, int]:
    """The first two legs set in ``grounded`` (in leg order), -1 for each one missing:
    the two feet of a two-foot support."""
    a = -1
    b = -1
    for leg in range(4):
        if grounded[leg]:
            if a < 0:
                a = leg
            elif b < 0:
                b = leg
    return a, b


@jitable
def _segment_distance(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    dx, dy = bx - ax, by - ay
    len2 = dx * dx + dy * dy
    t = 0.0
    if len2 > 0.0:
        t = ((px - ax) * dx + (py - ay) * dy) / len2
        t = min(1.0, max(0.0, t))
    ex, ey = ax + t * dx - px, ay + t * dy - py
    return math.sqrt(ex * ex + ey * ey)


@jitable
def _in_triangle(px: float, py: float, ax: float, ay: float, bx: float, by: float,
                 cx: float, cy: float) -> bool:
    d1 = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
    d2 = (cx - bx) * (py - by) - (cy - by) * (px - bx)
    d3 = (ax - cx) * (py - cy) - (ay - cy) * (px - cx)
    area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    if area == 0.0:
        return False  # degenerate: the segments handle it
    has_neg = d1 < 0.0 or d2 < 0.0 or d3 < 0.0
    has_pos = d1 > 0.0 or d2 > 0.0 or d3 > 0.0
    return not (has_neg and has_pos)


@jitable
def support_distance(cx: float, cy: float, x: np.ndarray, y: np.ndarray,
                     grounded: np.ndarray) -> float:
    """``d_CG`` of §6 on the xy plane: distance from the CG to the support.

    Fewer than 2 grounded feet: infinite. Two: distance to the *line* through
    them (the report's stability line). Three or four: 0 inside their convex
    hull, else the distance to it. (The hull of a point set is the union of its
    triangles, and its boundary lies on segments between its points.)
    Allocation-free, so compiled copies running on several cores do not contend.
    """
    n = 0
    for leg in range(4):
        if grounded[leg]:
            n += 1
    if n < 2:
        return math.inf
    if n == 2:
        a, b = grounded_pair(grounded)
        dx, dy = x[b] - x[a], y[b] - y[a]
        norm = math.sqrt(dx * dx + dy * dy)
        if norm == 0.0:
            return math.sqrt((cx - x[a]) ** 2 + (cy - y[a]) ** 2)
        return abs(dx * (cy - y[a]) - dy * (cx - x[a])) / norm
    for a in range(4):
        for b in range(a + 1, 4):
            for c in range(b + 1, 4):
                if grounded[a] and grounded[b] and grounded[c] and _in_triangle(
                        cx, cy, x[a], y[a], x[b], y[b], x[c], y[c]):
                    return 0.0
    best = math.inf
    for a in range(4):
        for b in range(a + 1, 4):
            if grounded[a] and grounded[b]:
                d = _segment_distance(cx, cy, x[a], y[a], x[b], y[b])
                if d < best:
                    best = d
    return best


@jitable
def stability_penalty(d: float, d_zs: float, r_e: float, dt: float) -> float:
    """§6: 0 inside the stability zone, ``10·dt`` within the foot radius, ``20·dt`` beyond."""
    if d < d_zs:
        return 0.0
    if d < r_e:
        return 10.0 * dt
    return 20.0 * dt


@jitable
def ground_level(z: np.ndarray, grounded: np.ndarray) -> float:
    """§6b ``level``: highest minus lowest grounded foot (0 with fewer than 2)."""
    lo, hi, n = math.inf, -math.inf, 0
    for leg in range(4):
        if grounded[leg]:
            n += 1
            lo = min(lo, z[leg])
            hi = max(hi, z[leg])
    return hi - lo if n >= 2 else 0.0


@jitable
def ground_slip(x: np.ndarray, y: np.ndarray, grounded: np.ndarray, ref: np.ndarray,
                together: np.ndarray) -> float:
    """§6b ``slip``, updating the pair state in place.

    ``together[a, b]``: feet a and b have been grounded together without a break
    since the checked step where ``ref[a, b]`` (their horizontal distance) was
    taken. Returns the largest change of a pair's distance since then.
    """
    worst = 0.0
    for a in range(4):
        for b in range(a + 1, 4):
            if grounded[a] and grounded[b]:
                d = math.sqrt((x[a] - x[b]) ** 2 + (y[a] - y[b]) ** 2)
                if together[a, b]:
                    s = abs(d - ref[a, b])
                    if s > worst:
                        worst = s
                else:
                    together[a, b] = True
                    ref[a, b] = d
            else:
                together[a, b] = False
    return worst


# ------------------------------------------------------------------- speeds


@jitable
def wrap_angle(a: float) -> float:
    """Wrap an angle to (-π, π]."""
    return math.pi - (math.pi - a) % (2.0 * math.pi)


@jitable
def stance_travel(x: np.ndarray, y: np.ndarray, rp: np.ndarray, travel: int) -> float:
    """One leg's stance travel (§6) from its waypoint feet ``x``, ``y`` (K,), robot frame.

    Sprint: the sum over stance moves ``i -> i+1`` of ``-(x[i+1] - x[i])`` (metres).
    Rotation: the same with the foot's yaw about O, each difference wrapped to
    (-π, π] (radians).
    """
    n = rp.shape[0]
    total = 0.0
    for i in range(n):
        j = (i + 1) % n
        if rp[i] and rp[j]:
            if travel == TRAVEL_YAW:
                total -= wrap_angle(math.atan2(y[j], x[j]) - math.atan2(y[i], x[i]))
            else:
                total -= x[j] - x[i]
    return total


@jitable
def group_speed(ph: np.ndarray, travel: np.ndarray, cycle_time: float) -> float:
    """The body's travel per cycle over ``T`` (SPEC §6): ``sum_g D_g / (G - 1) / T`` with
    ``D_g`` the mean stance travel of group ``g``'s legs (model/phases.py,
    ``per_cycle_travel``); the report's ``(D_A + D_B) / T`` with its two groups."""
    return per_cycle_travel(ph, travel) / cycle_time


def cycle_travel(feet_wp: np.ndarray, rp: np.ndarray, travel: int,
                 phases: Phases | None = None) -> float:
    """The distance (m) or angle (rad) the body covers per cycle, from the robot-frame
    waypoint feet (4, K, 3) and the phase structure (None: the report's two groups, where
    it is ``D_A + D_B``); the speed is this over ``T``."""
    rp = np.asarray(rp, dtype=np.bool_)
    rp_t = tuple(bool(v) for v in rp)
    ph = (phases if phases is not None else default_phases(rp_t)).packed(rp_t)
    per_leg = np.array([stance_travel(feet_wp[leg, :, 0], feet_wp[leg, :, 1], rp, travel)
                        for leg in range(4)])
    return float(group_speed(ph, per_leg, 1.0))
