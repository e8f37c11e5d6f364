"""How fast a static crawl can go on this robot's servos (docs/RESULTS.md, "The cap").

A crawl lifts one leg at a time: per cycle four swings, each carrying a foot from the
back of its stroke to the front (``3/4`` of the stride relative to the body, which moves
on a quarter of the stride meanwhile) and up and down by the lift, with every motor at
most at ``v_m`` (SPEC §3; the beat motion moves the farthest motor at ``v_m``). So the
cycle is at least four swing times, and the speed at most ``stride / (4 * swing time)``
for the stride the joint limits allow. This sweeps the stride of the shipped crawl's
template (its other parameters as shipped) and prints, per stride, the model's cycle,
each swing's time, the model speed, and the physics on the nominal robot (speed, static
verdict); the cap is the largest model speed of a crawl that stays static on the physics.

    python benchmarks/crawl_speed_cap.py --event sprint
"""

from __future__ import annotations

import argparse
import math

import numpy as np
from _common import GAITS, commit, machine

from firmware_tools.io.errors import IKError
from firmware_tools.model.gait import load_gait
from firmware_tools.model.robot import load_robot
from firmware_tools.model.templates import CrawlShape, crawl_gait
from firmware_tools.physics.fast import fast_check
from firmware_tools.sim.reference import simulate


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--event", choices=("sprint", "rotation"), required=True)
    ap.add_argument("--cycles", type=int, default=6)
    args = ap.parse_args()
    robot = load_robot(GAITS / "robot.yaml")
    shipped = load_gait(GAITS / f"{args.event}.yaml", robot)
    template = load_gait(GAITS.parents[1] / "gaits" / "crawl" / f"{args.event}-template.yaml",
                         robot)
    p = template.provenance
    unit = "m/s" if args.event == "sprint" else "rad/s"
    base = p["stride"]
    print(f"# crawl speed cap, {args.event}: {machine()}, commit {commit()}")
    print(f"template: reach {p['reach']:.4f} m, height {p['height']:.4f} m, lift "
          f"{p['lift']:.4f} m, beats {p['shift_beats']}+{p['swing_beats']}, order "
          f"{' '.join(p['order'])}, v_m {robot.v_m} rad/s")
    print("| stride | model cycle (s) | per swing (s) | model speed | physics speed | static |")
    print("|---|---|---|---|---|---|")
    best = 0.0
    for scale in np.linspace(0.5, 3.0, 11):
        stride = base * float(scale)
        try:
            g = crawl_gait(robot, args.event, stride=stride, reach=p["reach"],
                           height=p["height"], lift=p["lift"], max_shift=p["max_shift"],
                           margin=p["margin"], order=tuple(p["order"]),
                           shape=CrawlShape(p["shift_beats"], p["swing_beats"]),
                           hover=p["hover"])
        except (IKError, ValueError):
            print(f"| {stride:.4f} | out of the joints' reach | | | | |")
            continue
        ev = simulate(g, robot)
        if not ev.valid:
            print(f"| {stride:.4f} | invalid: {ev.reason} | | | | |")
            continue
        r = fast_check(g, robot, cycles=args.cycles, feasibility=False)
        ok = r.static_ok and not r.fell and r.reason is None
        if ok:
            best = max(best, ev.speed)
        print(f"| {stride:.4f} | {ev.cycle_time:.3f} | {ev.cycle_time / 4:.3f} | "
              f"{ev.speed:.4f} {unit} | {r.speed:.4f} {unit} | "
              f"{'yes' if ok else 'no: ' + str(r.static_reason or r.reason)[:40]} |")
    ev = simulate(shipped, robot)
    print(f"\ncap (the fastest static crawl of this template family, model speed): "
          f"{best:.4f} {unit}; shipped {args.event}: {ev.speed:.4f} {unit} in the model "
          f"({ev.speed / best:.0%} of the cap)" if best > 0 and math.isfinite(best) else
          "\nno static crawl in the sweep")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
