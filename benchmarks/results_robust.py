"""docs/RESULTS.md: the shipped gaits against the trots on robots they never met.

Issue 13 item 5 asks of the shipped gaits, on a held-out random set of at least 32
plausible robots (seeded, never used while optimising):

- both succeed (no fall, no fault, at least 70 % of the model's speed) on >= 90 % of them;
- their median real speed beats the previous shipped gaits and the trots on the same set;
- the sprint walks 60 cycles with less than 15 degrees of yaw;
- over a scan of ``run_kp`` 19-21 (0.1 steps) the 10th-90th percentile of the speed stays
  within +-15 % of its median.

This script measures all of it for any gaits given, on the same robots, and prints a
markdown table (``--write`` puts it in docs/RESULTS.md) with the machine, commit and
date. The held-out seed differs from every seed the optimiser's robust fitness uses
(``optimise --seed``, small integers; the re-check's seed + 1000).

    python benchmarks/results_robust.py --gait sprint=firmware_tools/data/sprint.yaml \
        --gait "sprint (before)=old-sprint.yaml" --write
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from pathlib import Path

import numpy as np
from _common import BAR, GAITS, HELD_OUT_SEED, REPO_ROOT, commit, machine

from firmware_tools.model.gait import GaitTable, load_gait
from firmware_tools.model.robot import RobotDescription, load_robot
from firmware_tools.optimise.executors import make_executor
from firmware_tools.physics.check import EVALUATORS, check_function
from firmware_tools.physics.perturb import NOMINAL, random_set
from firmware_tools.physics.robustness import (
    dynamic_speed,
    dynamically_succeeded,
    real_speed,
    succeeded,
)

MARKER = "<!-- the table above is written by benchmarks/results_robust.py -->"


def _kp_robot(robot: RobotDescription, kp: float) -> RobotDescription:
    extra = dict(robot.extra)
    extra["actuator"] = {**extra.get("actuator", {}), "run_kp": kp}
    return dataclasses.replace(robot, extra=extra)


def measure(name: str, gait: GaitTable, robot: RobotDescription, robots: int, cycles: int,
            executor: object, evaluator: str = "fast", seed: int = HELD_OUT_SEED,
            kp_scan: bool = True) -> dict:
    held = random_set(robot, robots, seed)
    jobs = [(gait, robot, cycles, 200.0, p) for p in held]
    kps = [round(19.0 + 0.1 * i, 1) for i in range(21)] if kp_scan else []
    jobs += [(gait, _kp_robot(robot, kp), cycles, 200.0, NOMINAL) for kp in kps]
    jobs.append((gait, robot, 60, 200.0, NOMINAL))
    t0 = time.perf_counter()
    res = executor.map(check_function(evaluator, feasibility=False), jobs)
    held_res, kp_res, long = res[:robots], res[robots:robots + len(kps)], res[-1]
    speeds = np.array([real_speed(r) for r in held_res])
    dyn = np.array([dynamic_speed(r) for r in held_res])
    kp_speeds = np.array([dynamic_speed(r) for r in kp_res]) if kps else np.full(1, math.nan)
    kp_med = float(np.median(kp_speeds))
    lo, hi = (float(np.quantile(kp_speeds, q)) for q in (0.1, 0.9))
    def med(key: str) -> float:
        vals = [getattr(r, key) for r in held_res if math.isfinite(getattr(r, key))]
        return float(np.median(vals)) if vals else math.nan

    return {
        "name": name, "event": gait.event,
        "success": float(np.mean([succeeded(r, BAR) for r in held_res])),
        "success_dynamic": float(np.mean([dynamically_succeeded(r, BAR) for r in held_res])),
        "static_failures": int(sum(not r.static_ok for r in held_res)),
        "loaded": [med(f"loaded_{i}") for i in range(5)],
        "flight": med("flight"), "outside": med("outside_support"),
        "margin": med("static_margin"),
        "median_measured": float(np.median([r.speed for r in held_res
                                            if math.isfinite(r.speed)] or [math.nan])),
        "longest_flight": max((r.longest_flight for r in held_res
                               if math.isfinite(r.longest_flight)), default=math.nan),
        "median_dynamic": float(np.median(dyn)), "p20_dynamic": float(np.quantile(dyn, 0.2)),
        "falls": int(sum(r.fell for r in held_res)),
        "faults": int(sum(r.reason is not None and not r.fell for r in held_res)),
        "median": float(np.median(speeds)), "p20": float(np.quantile(speeds, 0.2)),
        "model": float(held_res[0].model_speed),
        "kp_median": kp_med,
        "kp_spread": ((max(kp_med - lo, hi - kp_med) / kp_med) if kp_med > 0 else math.inf)
        if kps else math.nan,
        "long_yaw": math.degrees(long.yaw), "long_ratio": long.ratio, "long_fell": long.fell,
        "long_reason": long.reason, "seconds": time.perf_counter() - t0,
    }


def table(rows: list[dict], robots: int, cycles: int, seed: int = HELD_OUT_SEED) -> str:
    unit = {"sprint": "m/s", "rotation": "rad/s"}
    out = [f"Machine: {machine()}; commit {commit()}; {time.strftime('%Y-%m-%d')}.",
           "",
           f"Held-out robots: {robots} random plausible robots (`randomise:` ranges of the "
           f"default robot, seed {seed}, never used while optimising), {cycles} "
           f"cycles each at 200 Hz. Success: no fall, no fault, at least {BAR:.0%} of the "
           "model's speed. Speeds count a fall or a fault as 0. `run_kp` scan: 19.0 to 21.0 "
           "in 0.1 steps on the nominal robot; spread: the larger distance of the 10th and "
           "90th percentile from the median, over the median. Long run: 60 cycles, nominal "
           "robot.",
           "",
           "Issue 13's success (*dynamic*): no fall, no fault, at least 70 % of the model's "
           "speed at its steady period (docs/DECISIONS.md); its speeds count a fall or a fault "
           "as 0, the `run_kp` scan too. Issue 18 adds static walking (SPEC §6c: no foot "
           "loaded at most 2 % of the ticks, the CG more than `d_zs` outside the loaded "
           "feet's support at most 5 %): *with the static rule* counts a static failure as a "
           "failure too (what the robustness report and upload's gate count).",
           "",
           "| gait | event | dynamic success | falls / faults | median speed | p20 | model "
           "speed | kp scan median | kp spread | 60 cycles: yaw, ratio | success with the "
           "static rule (static failures) |",
           "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        u = unit.get(r["event"], "")
        long = ("fell" if r["long_fell"] else f"{r['long_yaw']:+.1f}°, {r['long_ratio']:.0%}")
        if r["long_reason"] and not r["long_fell"]:
            long += f" ({r['long_reason']})"
        out.append(f"| {r['name']} | {r['event']} | {r['success_dynamic']:.0%} | "
                   f"{r['falls']} / {r['faults']} | {r['median_dynamic']:.4f} {u} | "
                   f"{r['p20_dynamic']:.4f} | {r['model']:.4f} | {r['kp_median']:.4f} | "
                   f"±{r['kp_spread']:.0%} | {long} | {r['success']:.0%} "
                   f"({r['static_failures']} / {robots}) |")
    out += ["", "**How they meet the ground** (issue 18; medians over the same held-out "
            "robots, fractions of the gait's control ticks; a foot is loaded above 5 % of a "
            "quarter of the robot's weight):", "",
            "| gait | 0 feet loaded (flight) | 1 | 2 | 3 | 4 | CG outside the loaded support "
            "| static margin (mm) | longest flight (worst robot) | static failures |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        ld = r["loaded"]
        out.append(f"| {r['name']} | {ld[0]:.1%} | {ld[1]:.1%} | {ld[2]:.1%} | {ld[3]:.1%} | "
                   f"{ld[4]:.1%} | {r['outside']:.1%} | {r['margin'] * 1000:+.1f} | "
                   f"{r['longest_flight'] * 1000:.0f} ms | {r['static_failures']} / {robots} |")
    out += ["", "The static margin: how far inside the loaded feet's support the CG stays on "
            "95 % of a run's ticks (physics/support.py `static_margin`; negative: outside "
            "more often than that), median over the robots. Median speed as measured (not "
            "zeroed for a failure): "
            + "; ".join(f"{r['name']} {r['median_measured']:.4f} "
                        f"{unit.get(r['event'], '')}" for r in rows) + "."]
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--gait", action="append", default=[], metavar="NAME=FILE",
                    help="a gait to measure (default: the trots and the shipped gaits)")
    ap.add_argument("--robots", type=int, default=32)
    ap.add_argument("--cycles", type=int, default=20)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--evaluator", choices=EVALUATORS, default="fast",
                    help="physics evaluator (the same runs either way: test_fast_physics)")
    ap.add_argument("--seed", type=int, default=HELD_OUT_SEED,
                    help=f"seed of the held-out robots ({HELD_OUT_SEED}; another one checks "
                    "that the table is not one lucky set)")
    ap.add_argument("--write", action="store_true", help="write docs/RESULTS.md")
    ap.add_argument("--no-kp-scan", action="store_true",
                    help="leave out the run_kp scan (issue 13's; 21 runs per gait)")
    args = ap.parse_args()
    robot = load_robot()
    named = [g.split("=", 1) for g in args.gait] or [
        [n, str(GAITS / f"{n}.yaml")] for n in
        ("trot-sprint", "sprint", "trot-rotation", "rotation")]
    rows = []
    with make_executor(None, args.workers) as ex:
        for name, path in named:
            gait = load_gait(Path(path), robot)
            rows.append(measure(name, gait, robot, args.robots, args.cycles, ex, args.evaluator,
                                args.seed, not args.no_kp_scan))
            r = rows[-1]
            print(f"{name}: dynamic success {r['success_dynamic']:.0%} (with the static rule "
                  f"{r['success']:.0%}), median {r['median_dynamic']:.4f}, kp spread "
                  f"±{r['kp_spread']:.0%}, 60-cycle yaw {r['long_yaw']:+.1f}° "
                  f"({r['seconds']:.0f} s)", flush=True)
    text = table(rows, args.robots, args.cycles, args.seed)
    print(text)
    if args.write:
        doc = REPO_ROOT / "docs" / "RESULTS.md"
        keep = ""  # what follows the marker is written by hand: kept
        if doc.exists() and MARKER in doc.read_text():
            keep = doc.read_text().split(MARKER, 1)[1]
        doc.write_text("# Results: the shipped gaits on robots they never met\n\n"
                       "Made by `benchmarks/results_robust.py` (issue 13 item 5).\n\n"
                       + text + "\n\n" + MARKER + keep)
        print(f"wrote {doc}")


if __name__ == "__main__":
    main()
