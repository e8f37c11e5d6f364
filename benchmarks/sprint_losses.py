"""Where the shipped sprint loses its speed on the held-out robots (issue 13 item 5).

Issue 13 asks the sprint to make at least 70 % of the model's speed on 90 % of 32
held-out robots; it does on 69 % (docs/RESULTS.md). Two measurements, on the fast
evaluator, 20 cycles at 200 Hz, the held-out robots of ``results_robust.py``, printed as
markdown with the machine, commit and date (docs/RESULTS.md quotes them):

1. **the ratio taken apart** for every held-out robot: ``ratio = time share x distance
   share``, with the time share the model's steady period over the measured period (the
   waits at the waypoints for servos that lag) and the distance share the distance per
   cycle over the model's (slip, hops, and a heading that turns away from the start
   heading the distance is measured along); and the yaw over the 20 cycles;
2. **one figure at a time back to nominal** on the worst robots: if the sprint's losses
   came from one or two figures, restoring them would lift the ratio every time; a
   restoration that lowers it, or makes a fault, says the gait's outcome is chaotic
   in the robot's figures (a search over a few robots then learns those robots);
3. **the runtime's reach tolerance** (``RuntimeSettings.reach_tol``: a leg moves on when
   its servos are this close to the waypoint) from 0.03 to 0.06 rad, for the packaged
   gaits: success, faults and median speed on the same robots.

Parts 1 and 2 run at ``--reach-tol`` (default: the runtime's own).

    python benchmarks/sprint_losses.py [--gait FILE] [--worst 6] [--reach-tol 0.03]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time

import numpy as np
from _common import BAR, GAITS, HELD_OUT_SEED, commit, machine

from firmware_tools.model.gait import load_gait
from firmware_tools.model.robot import load_robot
from firmware_tools.optimise.executors import make_executor
from firmware_tools.physics.fast import fast_check
from firmware_tools.physics.perturb import NOMINAL, Perturbation, random_set
from firmware_tools.physics.robustness import dynamic_speed, dynamically_succeeded
from firmware_tools.runtime.settings import RuntimeSettings

FIELDS = tuple(f.name for f in dataclasses.fields(Perturbation) if f.name != "label")


TOLERANCES = (0.03, 0.035, 0.04, 0.045, 0.05, 0.06)


def check(job: tuple) -> object:
    """One run ``(gait, robot, perturbation, reach_tol)``, 20 cycles at 200 Hz."""
    gait, robot, pert, tol = job
    return fast_check(gait, robot, cycles=20, perturbation=pert, feasibility=False,
                      reach_tol=tol)


def shares(r: object) -> tuple[float, float]:
    """(time share, distance share) of a run: their product is its ratio."""
    t = r.model_cycle_time / r.cycle_time
    return t, r.ratio / t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gait", default=str(GAITS / "sprint-dynamic.yaml"))
    ap.add_argument("--robots", type=int, default=32)
    ap.add_argument("--worst", type=int, default=6)
    ap.add_argument("--workers", type=int)
    ap.add_argument("--reach-tol", type=float, default=RuntimeSettings().reach_tol)
    ap.add_argument("--no-sweep", action="store_true", help="leave part 3 out")
    args = ap.parse_args()
    robot = load_robot()
    gait = load_gait(args.gait, robot)
    held = random_set(robot, args.robots, HELD_OUT_SEED)
    tol = args.reach_tol
    ex = make_executor(None, args.workers)
    t0 = time.perf_counter()
    res = ex.map(check, [(gait, robot, p, tol) for p in held])
    ok = [dynamically_succeeded(r, BAR) for r in res]
    ts, ds = zip(*(shares(r) for r in res), strict=True)
    yaw = [abs(math.degrees(r.yaw)) for r in res]
    out = [f"Machine: {machine()}; commit {commit()}; {time.strftime('%Y-%m-%d')}. Gait "
           f"{gait.name!r}, {args.robots} held-out robots (seed {HELD_OUT_SEED}), 20 cycles, "
           f"`reach_tol` {tol:g} rad.",
           "", "**1. The ratio taken apart** (ratio = time share × distance share):", "",
           "| runs | ratio p10 / median | time share p10 / median | distance share p10 / "
           "median | abs yaw median / max |", "|---|---|---|---|---|"]

    def pm(v: list[float] | tuple[float, ...], fmt: str = "{:.2f}") -> str:
        return f"{fmt.format(np.quantile(v, 0.1))} / {fmt.format(np.median(v))}"

    ratios = [r.ratio for r in res]
    miss = [i for i, o in enumerate(ok) if not o]
    for name, idx in (("all", range(len(res))), ("the misses", miss),
                      ("the successes", [i for i, o in enumerate(ok) if o])):
        idx = list(idx)
        if not idx:
            continue
        out.append(f"| {name} ({len(idx)}) | {pm([ratios[i] for i in idx])} | "
                   f"{pm([ts[i] for i in idx])} | {pm([ds[i] for i in idx])} | "
                   f"{np.median([yaw[i] for i in idx]):.0f}° / "
                   f"{max(yaw[i] for i in idx):.0f}° |")
    # what a miss would need: the time share of a nominal-like robot, or its distance share
    t_med, d_med = float(np.median(ts)), float(np.median(ds))
    by_time = sum(1 for i in miss if res[i].reason is None and t_med * ds[i] >= BAR)
    by_dist = sum(1 for i in miss if res[i].reason is None and ts[i] * d_med >= BAR)
    faults = sum(1 for i in miss if res[i].reason is not None)
    out += ["", f"Of the {len(miss)} misses, {faults} are faults (a fault is a miss whatever "
            f"its ratio); of the others, {by_time} would pass with the median time share "
            f"({t_med:.2f}) and their own distance share, {by_dist} with the median "
            f"distance share ({d_med:.2f}) and their own time share.", ""]

    worst = sorted(range(len(res)), key=lambda i: ratios[i])[:args.worst]
    jobs, labels = [], []
    for i in worst:
        for f in FIELDS:
            if getattr(held[i], f) != getattr(NOMINAL, f):
                jobs.append((gait, robot,
                             dataclasses.replace(held[i], **{f: getattr(NOMINAL, f)}), tol))
                labels.append((i, f))
    back = ex.map(check, jobs)
    out += [f"**2. One figure at a time back to nominal** on the {len(worst)} worst robots "
            "(the ratio after / before; `F` a fault):", "",
            "| robot | before | " + " | ".join(FIELDS) + " |",
            "|---|---|" + "---|" * len(FIELDS)]
    up = down = new_fault = 0
    cells: dict[tuple[int, str], str] = {}
    for (i, f), r in zip(labels, back, strict=True):
        was = res[i]
        if r.reason is not None and was.reason is None:
            new_fault += 1
        elif r.ratio > was.ratio:
            up += 1
        else:
            down += 1
        cells[(i, f)] = f"{r.ratio:.2f}" + (" F" if r.reason is not None else "")
    for i in worst:
        row = [cells.get((i, f), "=") for f in FIELDS]
        out.append(f"| {i} | {res[i].ratio:.2f}{' F' if res[i].reason else ''} | "
                   + " | ".join(row) + " |")
    n = up + down + new_fault
    out += ["", f"Of {n} restorations, {up} raised the ratio, {down} lowered it (or kept "
            f"it), and {new_fault} made a fault on a robot that had none. "
            f"({len(res) + len(jobs)} runs in {time.perf_counter() - t0:.0f} s.)"]
    if not args.no_sweep:
        out += ["", sweep(robot, held, ex, (args.gait, gait))]
    ex.close()
    print("\n".join(out))


def sweep(robot: object, held: list, ex: object, extra: tuple[str, object]) -> str:
    """Part 3: success / faults / median speed per reach tolerance, of the packaged gaits
    and of ``extra`` (label, gait) when it is not one of them."""
    names = ["trot-sprint", "sprint", "trot-rotation", "rotation"]
    gaits = [load_gait(GAITS / f"{n}.yaml", robot) for n in names]
    if all(extra[1].waypoints.tobytes() != g.waypoints.tobytes() for g in gaits):
        names.insert(0, f"`{extra[0]}`")
        gaits.insert(0, extra[1])
    jobs = [(g, robot, p, t) for g in gaits for t in TOLERANCES for p in held]
    res = ex.map(check, jobs)
    out = [f"**3. The reach tolerance** (`reach_tol`, rad; success at {BAR:.0%} of the "
           f"model's speed / faults / median speed, the {len(held)} robots):", "",
           "| gait | " + " | ".join(f"{t:g}" for t in TOLERANCES) + " |",
           "|---|" + "---|" * len(TOLERANCES)]
    k = 0
    for name in names:
        cells = []
        for _ in TOLERANCES:
            rs = res[k:k + len(held)]
            k += len(held)
            ok = np.mean([dynamically_succeeded(r, BAR) for r in rs])
            cells.append(f"{ok:.0%} / {sum(r.reason is not None for r in rs)} / "
                         f"{np.median([dynamic_speed(r) for r in rs]):.3f}")
        out.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(out)


if __name__ == "__main__":
    main()
