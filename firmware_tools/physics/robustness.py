"""The robustness report: how a gait does on many plausible robots, not on one trajectory.

For one gait: the fixed single perturbations (physics/perturb.py), a seeded set of
random robots, the spread under tiny perturbations (gains ±5 %, friction ±2 %), and
one long nominal run. A run succeeds when the robot neither falls nor faults (a
livelock or any safety stop is a fault), walks statically (the static-walking rule of
SPEC §6c: little flight, the CG over the loaded feet; physics/support.py) and makes at
least 50 % (or 70 %) of the model's speed; a fall, a fault or a static failure counts
as zero speed in the scored quantiles (``speed_quantiles``, what a search and the report's
spread use). The speeds as measured, whatever the rule says of the run, are stored beside
them (``measured_speed_quantiles``, ``measured_ratio_quantiles``: the fraction of the
model's speed) and shown first: a report made before they were stored has the scored ones
only.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from firmware_tools.model.events import event_spec
from firmware_tools.model.gait import GaitTable
from firmware_tools.model.robot import RobotDescription
from firmware_tools.physics.check import PhysicsResult, check_function, physics_settings
from firmware_tools.physics.perturb import NOMINAL, Perturbation, fixed_set, random_set, tiny_set
from firmware_tools.runtime.store import format_speeds, motion_sha256

QUANTILES = (0.1, 0.2, 0.5, 0.9)


def real_speed(r: PhysicsResult) -> float:
    """The speed a run made: zero for a fall, a fault or a static failure (flight or the
    CG off its support beyond the robot's bounds, SPEC §6c)."""
    if r.fell or r.reason is not None or not r.static_ok or not math.isfinite(r.speed):
        return 0.0
    return r.speed


def graded_speed(r: PhysicsResult, max_flight: float, max_outside: float) -> float:
    """What a search scores a run with ``--static graded``: :func:`real_speed`, except that
    a run that only breaks the static-walking rule keeps its speed times
    ``(bound / figure)²`` for each figure over its bound. Counting it as zero leaves the
    search no slope while every candidate breaks it (the two-group trots do on every robot,
    docs/RESULTS.md); the report, the success figures and upload's gate still count it a
    failure."""
    if r.static_ok:
        return dynamic_speed(r)
    factor = 1.0
    for figure, bound in ((r.flight, max_flight), (r.outside_support, max_outside)):
        if math.isfinite(figure) and figure > bound:
            factor *= (bound / figure) ** 2 if figure > 0 else 1.0
    return dynamic_speed(r) * factor


def dynamic_speed(r: PhysicsResult) -> float:
    """Issue 13's speed of a run: zero for a fall or a fault, the static-walking rule left
    out (``optimise --static ignore``, and the dynamic columns of docs/RESULTS.md)."""
    if r.fell or r.reason is not None or not math.isfinite(r.speed):
        return 0.0
    return r.speed


#: ``optimise --success-bar``: a run below the bar keeps its speed times (ratio / bar) to
#: this power, so 10 % under the bar costs a third of its speed: steep enough that a
#: search stops trading the slow robots for the fast ones, graded so it has a slope.
BAR_POWER = 4


def bar_credited(speed: float, r: PhysicsResult, bar: float) -> float:
    """``speed`` (a run's scored speed), times ``(ratio / bar) ** BAR_POWER`` when the run
    made less than ``bar`` of the model's speed (at its steady period): the robust fitness
    with ``--success-bar``, which scores what issue 13's success counts (a run at 50 % of
    the model's speed is not a success however fast it is) rather than the speed alone."""
    if bar <= 0.0 or speed <= 0.0 or not math.isfinite(r.ratio) or r.ratio >= bar:
        return speed
    return speed * (max(r.ratio, 0.0) / bar) ** BAR_POWER


def _feasibility(res: list[PhysicsResult]) -> dict[str, float | None]:
    """The runs' feasibility figures (physics/feasibility.py): the worst over the runs of
    the peaks, the median of the typical ones."""
    def agg(fn: Any, key: str) -> float | None:
        vals = [getattr(r, key) for r in res if math.isfinite(getattr(r, key))]
        return float(fn(vals)) if vals else None
    return {"peak_torque_ratio": agg(max, "peak_torque_ratio"),
            "peak_joint_speed": agg(max, "peak_joint_speed"),
            "airborne": agg(np.median, "airborne"), "slip_median": agg(np.median, "slip_median"),
            "slip_max": agg(max, "slip_max"), "impact": agg(max, "impact")}


def succeeded(r: PhysicsResult, bar: float) -> bool:
    """No fall, no fault, static walking (SPEC §6c), and at least ``bar`` of the model's
    speed."""
    return (not r.fell and r.reason is None and r.static_ok and math.isfinite(r.ratio)
            and r.ratio >= bar)


def dynamically_succeeded(r: PhysicsResult, bar: float) -> bool:
    """Issue 13's success, without the static-walking rule: no fall, no fault, at least
    ``bar`` of the model's speed (shown beside :func:`succeeded`, which the gate uses)."""
    return not r.fell and r.reason is None and math.isfinite(r.ratio) and r.ratio >= bar


def _static(res: list[PhysicsResult]) -> dict[str, Any]:
    """The runs' static-walking figures: how many broke the rule, the median flight and
    CG-outside fractions, the longest flight of any run (s)."""
    def agg(fn: Any, key: str) -> float | None:
        vals = [getattr(r, key) for r in res if math.isfinite(getattr(r, key))]
        return float(fn(vals)) if vals else None
    return {"static_failures": int(sum(not r.static_ok for r in res)),
            "flight_median": agg(np.median, "flight"),
            "outside_support_median": agg(np.median, "outside_support"),
            "static_margin_median": agg(np.median, "static_margin"),
            "longest_flight": agg(max, "longest_flight")}


@dataclass
class RobustnessReport:
    gait: str
    event: str
    cycles: int
    seed: int
    motion_sha256: str | None = None
    runs: dict[str, list[tuple[str, PhysicsResult]]] = field(default_factory=dict)
    #: The runtime's reach tolerance the runs were made at (rad): the figures hold for it
    #: only, and upload's gate refuses a report made at another (runtime/store.py).
    reach_tol: float | None = None
    #: The robot the runs were made on (``{name, sha256}``, the full model fingerprint):
    #: upload's gate refuses a report made on another robot (runtime/store.py).
    robot: dict[str, str] | None = None

    def block(self, name: str) -> dict[str, Any]:
        rows = self.runs.get(name, [])
        res = [r for _, r in rows]
        speeds = np.array([real_speed(r) for r in res]) if res else np.zeros(0)
        out: dict[str, Any] = {
            "runs": len(res),
            "success_50": float(np.mean([succeeded(r, 0.5) for r in res])) if res else None,
            "success_70": float(np.mean([succeeded(r, 0.7) for r in res])) if res else None,
            "dynamic_success_70": (float(np.mean([dynamically_succeeded(r, 0.7) for r in res]))
                                   if res else None),
            "falls": int(sum(r.fell for r in res)),
            "faults": int(sum((r.reason is not None) and not r.fell for r in res)),
            **_static(res),
        }
        if res:
            out["speed_quantiles"] = {f"p{int(q * 100)}": float(np.quantile(speeds, q))
                                      for q in QUANTILES}
            for key, vals in (("measured_speed_quantiles", [r.speed for r in res]),
                              ("measured_ratio_quantiles", [r.ratio for r in res])):
                finite = np.array([v for v in vals if math.isfinite(v)])
                if finite.size:
                    out[key] = {f"p{int(q * 100)}": float(np.quantile(finite, q))
                                for q in QUANTILES}
            med = float(np.median(speeds))
            out["spread"] = (float((np.quantile(speeds, 0.9) - np.quantile(speeds, 0.1)) / med)
                             if med > 0 else None)
            out["failed"] = [label for label, r in rows if not succeeded(r, 0.7)]
            out["feasibility"] = _feasibility(res)
        return out

    def to_dict(self) -> dict[str, Any]:
        """What ``--json`` prints and what a gait file stores under evaluation.robustness."""
        out: dict[str, Any] = {"cycles": self.cycles, "seed": self.seed}
        if self.motion_sha256 is not None:
            out["motion_sha256"] = self.motion_sha256
        if self.reach_tol is not None:
            out["reach_tol"] = self.reach_tol
        if self.robot is not None:
            out["robot"] = dict(self.robot)
        for name in self.runs:
            out[name] = self.block(name)
        if "long" in self.runs and self.runs["long"]:
            r = self.runs["long"][0][1]
            out["long"] = {"cycles": r.cycles, "ratio": _finite(r.ratio), "fell": r.fell,
                           "yaw_deg": _finite(math.degrees(r.yaw)), "reason": r.reason,
                           "static_ok": r.static_ok, "static_reason": r.static_reason,
                           "flight": _finite(r.flight),
                           "outside_support": _finite(r.outside_support)}
        return out

    def format(self) -> str:
        d = self.to_dict()
        unit = event_spec(self.event).speed_unit
        lines = [f"robustness of {self.gait!r} ({self.event}), {self.cycles} cycles per run:"]
        for name in ("fixed", "random", "tiny"):
            if name not in d:
                continue
            b = d[name]
            lines.append(
                f"  {name:6s} {b['runs']:3d} runs: success {b['success_70']:.0%} at 70 % of the "
                f"model's speed ({b['success_50']:.0%} at 50 %), {b['falls']} falls, "
                f"{b['faults']} faults")
            lines.append("         " + format_speeds(b, unit)
                         + (f"; spread (p90-p10)/p50 {b['spread']:.0%}"
                            if b.get("spread") is not None else ""))
            lines.append(f"         static walking: {b['static_failures']} of {b['runs']} runs "
                         f"break the rule (without it, success "
                         f"{b['dynamic_success_70']:.0%} at 70 %); flight median "
                         f"{_pct(b['flight_median'])}, CG "
                         f"outside the loaded support median "
                         f"{_pct(b['outside_support_median'])}")
            if b.get("failed") and name == "fixed":
                lines.append("         failed (a fall, a fault, below 70 % or not static): "
                             + ", ".join(b["failed"]))
        if "long" in d:
            lo = d["long"]
            lines.append(f"  long   {lo['cycles']} cycles: "
                         + ("FELL" if lo["fell"] else f"{lo['ratio']:.0%} of the model's speed")
                         + f", yaw {lo['yaw_deg']:+.0f}°" + (f" [{lo['reason']}]"
                                                             if lo["reason"] else "")
                         + (f"; static walking FAILED: {lo['static_reason']}"
                            if not lo["static_ok"] else ""))
        return "\n".join(lines)


def _finite(v: float) -> float | None:
    return v if math.isfinite(v) else None


def _pct(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.1%}"


def robustness(gait: GaitTable, robot: RobotDescription, cycles: int = 20, random: int = 32,
               seed: int = 1, tiny: int = 8, long_cycles: int = 60, rate: float = 200.0,
               executor: Any = None,
               progress: Callable[[int, int], None] | None = None,
               evaluator: str = "fast") -> RobustnessReport:
    """The whole report for ``gait``; ``executor`` (``map``) spreads the runs; ``progress``
    is called with (runs done, runs in all); ``evaluator``: ``fast`` (physics/fast.py) or
    ``runtime`` (the reference, the Python runtime on a PhysicsBus: the same figures)."""
    check_one = check_function(evaluator)
    sets: dict[str, list[Perturbation]] = {"fixed": fixed_set()}
    if random:
        sets["random"] = random_set(robot, random, seed)
    if tiny:
        sets["tiny"] = tiny_set(tiny, seed)
    jobs: list[tuple[str, Perturbation, int]] = [(name, p, cycles) for name, ps in sets.items()
                                                 for p in ps]
    if long_cycles:
        jobs.append(("long", NOMINAL, long_cycles))
    report = RobustnessReport(gait.name, gait.event, cycles, seed, motion_sha256(gait),
                              reach_tol=physics_settings(rate, cycles).reach_tol,
                              robot={"name": robot.name, "sha256": robot.sha256})
    done = 0
    step = 8
    for i in range(0, len(jobs), step):
        chunk = jobs[i:i + step]
        args = [(gait, robot, c, rate, p) for _, p, c in chunk]
        results = executor.map(check_one, args) if executor is not None else \
            [check_one(a) for a in args]
        for (name, p, _), r in zip(chunk, results, strict=True):
            report.runs.setdefault(name, []).append((p.label, r))
        done += len(chunk)
        if progress is not None:
            progress(done, len(jobs))
    return report
