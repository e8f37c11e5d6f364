"""Static walking on the physics: which feet carry the robot, and is its CG over them?

The robot has no gyroscope or inertial unit (report §4), so it must walk statically: the
centre of gravity stays over the support of the feet that carry it at every instant. The
kinematic model enforces that (SPEC §6); this module measures it on MuJoCo, once per
control tick, for both physics evaluators (the runtime-driven check's observer and the
fast evaluator's tick loop call the same functions on the same MuJoCo state):

- a foot is **loaded** when its contacts with the floor carry a normal force (MuJoCo's
  ``mj_contactForce``) above :data:`LOAD_FRACTION` of a quarter of the robot's weight:
  MuJoCo's soft contacts give a foot a few tenths of a newton in the milliseconds it
  touches down or lifts off, and while a swinging foot brushes the floor (a foot's own
  leg weighs some 0.7 N), none of which holds the body up; a foot standing carries about
  a quarter of the weight (4 N on the default robot), and 5 % of that (0.2 N) separates
  the two (the figures barely move between 2 % and 20 %: docs/PHYSICS.md);
- the **CG** is the whole model's centre of mass (``subtree_com`` of the world body:
  body, motors, links), projected on the floor;
- its **signed distance to the support** of the loaded feet (the feet's centres on the
  floor plane): negative inside the convex hull of 3-4 feet (minus the distance to its
  boundary), else the distance to the hull, the segment of 2 feet, the one foot's point,
  and infinite with no foot loaded. The CG is **outside** when that distance exceeds the
  robot's ``contact.d_zs`` (the model's stability-zone half-width, SPEC §6).

Per run (the gait's ticks the distance is measured over): the fraction of ticks with
0-4 loaded feet, the flight fraction (no foot loaded), the fraction with the CG outside,
and the longest flight (s). A run whose flight fraction exceeds the robot's
``physics.max_flight`` or whose CG is outside for more than ``physics.max_outside_support``
of its ticks fails the static-walking rule (SPEC §6c): :func:`static_verdict`.
"""

from __future__ import annotations

import math

import numpy as np

from firmware_tools.model.jit import jitable

#: A foot is loaded above this fraction of its standing share (a quarter) of the weight.
LOAD_FRACTION = 0.05

# The run's counts ``s`` (float array): ticks with 0-4 loaded feet, ticks with the CG
# outside, the current flight run, the longest one (ticks), ticks sampled.
S_LOADED, S_OUTSIDE, S_RUN, S_LONGEST, S_N = 0, 5, 6, 7, 8
S_SIZE = 9
# A tick's values ``last``: loaded feet, signed distance (m), loaded flags (4).
L_COUNT, L_DIST, L_FOOT = 0, 1, 2
L_SIZE = 6

#: The PhysicsResult fields this module fills (NaN when not measured).
RESULT_FIELDS = ("loaded_0", "loaded_1", "loaded_2", "loaded_3", "loaded_4", "flight",
                 "outside_support", "longest_flight", "static_margin")
#: The static margin of a run: how far inside the loaded feet's support the CG stays on
#: all but this fraction of its ticks (the rule lets ``max_outside_support``, 5 %, out).
MARGIN_QUANTILE = 0.05


@jitable
def _segment_distance(px: float, py: float, ax: float, ay: float, bx: float,
                      by: float) -> float:
    """Distance from (px, py) to the segment a-b (a point when a == b)."""
    dx, dy = bx - ax, by - ay
    ll = dx * dx + dy * dy
    u = 0.0
    if ll > 0.0:
        u = ((px - ax) * dx + (py - ay) * dy) / ll
        if u < 0.0:
            u = 0.0
        elif u > 1.0:
            u = 1.0
    ex, ey = px - (ax + u * dx), py - (ay + u * dy)
    return math.sqrt(ex * ex + ey * ey)


@jitable
def _cross(ax: float, ay: float, bx: float, by: float, px: float, py: float) -> float:
    return (bx - ax) * (py - ay) - (by - ay) * (px - ax)


@jitable
def support_distance(px: float, py: float, x: np.ndarray, y: np.ndarray,
                     loaded: np.ndarray) -> float:
    """Signed distance (m) from the point (px, py) to the support of the ``loaded`` feet
    at (x, y) ((4,) each): negative inside the convex hull of 3-4 feet (minus the distance
    to its boundary), else the distance to the hull (the segment of 2 feet, the point of
    1); ``inf`` for none (compiled into the fast evaluator's tick loop).

    Why this form: outside a convex hull the nearest point lies on a segment between two
    of its points, and a segment between two of them never lies outside it, so the
    smallest distance over all pairs is the distance to the hull; the point is inside
    when it lies in one of the points' triangles of non-zero area (the hull is their
    union; on a triangle's edge counts, as the centre of four feet lies on two
    diagonals), and then its distance to the boundary is the smallest over the hull's
    edges (pairs with every other point on one side)."""
    idx = np.empty(4, np.int64)
    n = 0
    for leg in range(4):
        if loaded[leg]:
            idx[n] = leg
            n += 1
    if n == 0:
        return math.inf
    if n == 1:
        a = idx[0]
        return _segment_distance(px, py, x[a], y[a], x[a], y[a])
    best = math.inf
    for i in range(n):
        for j in range(i + 1, n):
            a, b = idx[i], idx[j]
            dd = _segment_distance(px, py, x[a], y[a], x[b], y[b])
            if dd < best:
                best = dd
    if n == 2:
        return best
    inside = False
    for i in range(n):
        for j in range(i + 1, n):
            for k in range(j + 1, n):
                a, b, c = idx[i], idx[j], idx[k]
                if _cross(x[a], y[a], x[b], y[b], x[c], y[c]) == 0.0:
                    continue  # collinear: no area
                c1 = _cross(x[a], y[a], x[b], y[b], px, py)
                c2 = _cross(x[b], y[b], x[c], y[c], px, py)
                c3 = _cross(x[c], y[c], x[a], y[a], px, py)
                if (c1 >= 0.0 and c2 >= 0.0 and c3 >= 0.0) or (c1 <= 0.0 and c2 <= 0.0
                                                               and c3 <= 0.0):
                    inside = True
    if not inside:
        return best
    edge = math.inf
    for i in range(n):
        for j in range(i + 1, n):
            a, b = idx[i], idx[j]
            pos = False
            neg = False
            for k in range(n):
                c = idx[k]
                if c == a or c == b:
                    continue
                s = _cross(x[a], y[a], x[b], y[b], x[c], y[c])
                if s > 0.0:
                    pos = True
                elif s < 0.0:
                    neg = True
            if not (pos and neg):  # every other foot on one side: a hull edge
                dd = _segment_distance(px, py, x[a], y[a], x[b], y[b])
                if dd < edge:
                    edge = dd
    return -edge


@jitable
def support_update(s: np.ndarray, last: np.ndarray, forces: np.ndarray,
                   site_xpos: np.ndarray, feet: np.ndarray, com: np.ndarray,
                   threshold: float, d_zs: float, count: bool) -> None:
    """One tick: the loaded feet (``forces`` (4,) N above ``threshold``), the CG's
    (``com`` (3,)) signed distance to their support (feet at ``site_xpos[feet]``) into
    ``last``; added to the run's counts ``s`` when ``count``."""
    x = np.empty(4)
    y = np.empty(4)
    loaded = np.empty(4, np.bool_)
    n = 0
    for leg in range(4):
        x[leg] = site_xpos[feet[leg], 0]
        y[leg] = site_xpos[feet[leg], 1]
        loaded[leg] = forces[leg] > threshold
        last[L_FOOT + leg] = 1.0 if loaded[leg] else 0.0
        if loaded[leg]:
            n += 1
    dist = support_distance(com[0], com[1], x, y, loaded)
    last[L_COUNT] = n
    last[L_DIST] = dist
    if not count:
        return
    s[S_LOADED + n] += 1.0
    if dist > d_zs:
        s[S_OUTSIDE] += 1.0
    if n == 0:
        s[S_RUN] += 1.0
        if s[S_RUN] > s[S_LONGEST]:
            s[S_LONGEST] = s[S_RUN]
    else:
        s[S_RUN] = 0.0
    s[S_N] += 1.0


def foot_forces(pm: object, d: object, out: np.ndarray,
                foot_of: dict[int, int] | None = None, f6: np.ndarray | None = None
                ) -> np.ndarray:
    """The floor's normal force on each foot now (N, into ``out`` (4,)), from MuJoCo's
    contacts between the foot geoms and the floor (``mj_contactForce``: the force in the
    contact frame, whose first component is the normal). ``foot_of``: foot geom id ->
    foot index; ``f6``: a scratch (6,) array (both made when not given)."""
    mj, model = pm.mujoco, pm.model
    out[:] = 0.0
    if f6 is None:
        f6 = np.zeros(6)
    if foot_of is None:
        foot_of = foot_index(pm)
    floor = pm.floor
    con = d.contact  # the geom ids as lists: cheaper per tick than a contact object each
    for i, (g1, g2) in enumerate(zip(con.geom1.tolist(), con.geom2.tolist(), strict=True)):
        if g1 == floor:
            foot = foot_of.get(g2)
        elif g2 == floor:
            foot = foot_of.get(g1)
        else:
            continue
        if foot is None:
            continue
        mj.mj_contactForce(model, d, i, f6)
        out[foot] += abs(f6[0])
    return out


def foot_index(pm: object) -> dict[int, int]:
    """The foot geoms' ids -> foot index (FL, FR, RL, RR)."""
    return {int(g): i for i, g in enumerate(pm.foot_geoms)}


def load_threshold(pm: object) -> float:
    """The normal force (N) above which a foot counts as loaded: :data:`LOAD_FRACTION` of
    a quarter of the model's weight (its perturbed masses included)."""
    weight = float(pm.model.body_mass.sum()) * float(np.linalg.norm(pm.model.opt.gravity))
    return LOAD_FRACTION * weight / 4.0


def new_support() -> tuple[np.ndarray, np.ndarray]:
    """A fresh run's counts ``s`` and a tick's values ``last``."""
    return np.zeros(S_SIZE), np.zeros(L_SIZE)


class SupportSampler:
    """The per-tick sampler of one run on ``pm`` / ``d`` (:func:`foot_forces` then
    :func:`support_update`); ``update`` is the compiled form in the fast evaluator."""

    def __init__(self, pm: object, data: object, update: object = None) -> None:
        self.pm, self.d = pm, data
        self.threshold = load_threshold(pm)
        self.d_zs = float(pm.robot.d_zs)
        self.s, self.last = new_support()
        self.forces = np.zeros(4)
        self._foot_of = foot_index(pm)
        self._f6 = np.zeros(6)
        self._update = update or support_update
        self._dist: list[float] = []

    def sample(self, count: bool = True) -> None:
        """This tick's loaded feet and CG distance (:attr:`last`, :attr:`forces`); added
        to the run's figures when ``count`` (the gait's measured ticks)."""
        d = self.d
        foot_forces(self.pm, d, self.forces, self._foot_of, self._f6)
        self._update(self.s, self.last, self.forces, d.site_xpos, self.pm.foot_sites,
                     d.subtree_com[0], self.threshold, self.d_zs, count)
        if count:
            self._dist.append(float(self.last[L_DIST]))

    @property
    def loaded(self) -> np.ndarray:
        """The feet loaded at the last sample, (4,) bool."""
        return self.last[L_FOOT:L_FOOT + 4] > 0.5

    def result_fields(self, period: float) -> dict[str, float]:
        out = support_fields(self.s, period)
        out["static_margin"] = static_margin(self._dist)
        return out


def support_fields(s: np.ndarray, period: float) -> dict[str, float]:
    """The run's figures (PhysicsResult fields, NaN when no tick was sampled); ``period``
    is the control period (s), the longest flight's unit."""
    n = float(s[S_N])
    if n <= 0:
        return dict.fromkeys(RESULT_FIELDS, math.nan)
    out = {f"loaded_{k}": float(s[S_LOADED + k]) / n for k in range(5)}
    out["flight"] = out["loaded_0"]
    out["outside_support"] = float(s[S_OUTSIDE]) / n
    out["longest_flight"] = float(s[S_LONGEST]) * period
    out["static_margin"] = math.nan  # from the ticks' distances (SupportSampler)
    return out


def static_margin(distances: list[float]) -> float:
    """How far (m) the CG stays inside the loaded feet's support on all but
    :data:`MARGIN_QUANTILE` of the ticks: minus the 95th percentile of the signed distance
    (negative when it is outside more often than that; -inf with no foot loaded that
    often; NaN with no tick)."""
    if not distances:
        return math.nan
    d = np.array(distances)
    k = int(math.ceil((1.0 - MARGIN_QUANTILE) * len(d))) - 1  # the order statistic
    return float(-np.partition(d, k)[k])


def static_verdict(flight: float, outside: float, max_flight: float,
                   max_outside: float) -> tuple[bool, str | None]:
    """The static-walking rule (SPEC §6c): ``(ok, why not)``; a run not measured (NaN
    figures: it never reached the gait) is not judged by it."""
    reasons = []
    if math.isfinite(flight) and flight > max_flight:
        reasons.append(f"no foot loaded {flight:.1%} of the gait's ticks, above "
                       f"physics.max_flight {max_flight:.1%}")
    if math.isfinite(outside) and outside > max_outside:
        reasons.append(f"CG outside the loaded feet's support (by more than contact.d_zs) "
                       f"{outside:.1%} of the ticks, above physics.max_outside_support "
                       f"{max_outside:.1%}")
    return (not reasons), ("; ".join(reasons) or None)
