"""Why no two-group gait walks statically on the held-out robots (issue 18 item 3).

Three measurements, on the fast evaluator, 20 cycles at 200 Hz, printed as markdown with
the machine, commit and date (docs/RESULTS.md quotes them):

1. the rotation trot (the one gait that passes the rule on the nominal robot) with its
   centre of mass moved 0-8 mm in four directions: the fraction of ticks with the CG
   more than ``d_zs`` outside the loaded feet's support;
2. the same gait on the first 8 held-out robots with one of their random figures at a
   time (the others nominal): which one breaks the rule;
3. sprint trots of other strides, lifts and stance moves (``firmware-tools trot``) on the
   nominal robot: flight, one-foot ticks, CG outside.

    python benchmarks/static_walking.py
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
import time
from pathlib import Path

import numpy as np
from _common import GAITS, HELD_OUT_SEED, commit, machine

from firmware_tools.model.gait import load_gait
from firmware_tools.model.robot import load_robot
from firmware_tools.physics.fast import fast_check
from firmware_tools.physics.perturb import NOMINAL, Perturbation, random_set

FIELDS = ("friction", "body_mass", "motor_mass", "cog", "kp", "kd", "torque", "latency",
          "calibration", "timestep", "armature", "joint_friction")


def run(gait, robot, pert=NOMINAL):
    return fast_check(gait, robot, cycles=20, perturbation=pert, feasibility=False)


def main() -> None:
    robot = load_robot()
    out = [f"Machine: {machine()}; commit {commit()}; {time.strftime('%Y-%m-%d')}.", ""]
    trot = load_gait(GAITS / "trot-rotation.yaml", robot)
    out += ["**1. The rotation trot with its CoG moved** (mean over 4 directions, max):", "",
            "| CoG offset | CG outside the loaded support | flight |", "|---|---|---|"]
    for c in (0.0, 0.002, 0.004, 0.006, 0.008):
        rs = [run(trot, robot, Perturbation(f"cog {c}", cog=(c * math.cos(a),
                                                             c * math.sin(a), 0.0)))
              for a in np.radians([0, 90, 180, 270])]
        o = [r.outside_support for r in rs]
        out.append(f"| {c * 1000:.0f} mm | {np.mean(o):.1%} (max {max(o):.1%}) | "
                   f"{np.mean([r.flight for r in rs]):.1%} |")
    held = random_set(robot, 8, HELD_OUT_SEED)
    out += ["", f"**2. One random figure at a time** (the first 8 held-out robots, seed "
            f"{HELD_OUT_SEED}; the rule allows 5 %):", "",
            "| figure | CG outside, median | max | robots breaking the rule |",
            "|---|---|---|---|"]
    for key in FIELDS:
        rs = [run(trot, robot, dataclasses.replace(Perturbation("one"),
                                                   **{key: getattr(p, key)})) for p in held]
        o = [r.outside_support for r in rs]
        out.append(f"| {key} | {np.median(o):.1%} | {max(o):.1%} | "
                   f"{sum(not r.static_ok for r in rs)} / {len(rs)} |")
    out += ["", "**3. Sprint trots on the nominal robot** (`firmware-tools trot --event "
            "sprint`):", "",
            "| stride | lift | stance moves | speed | flight | 1 foot loaded | CG outside |",
            "|---|---|---|---|---|---|---|"]
    from firmware_tools.cli import main as cli

    with tempfile.TemporaryDirectory() as tmp:
        for stride, lift, moves in ((0.006, 0.01, 4), (0.010, 0.02, 4), (0.018, 0.02, 4),
                                    (0.018, 0.01, 4), (0.018, 0.02, 2), (0.030, 0.02, 6)):
            path = Path(tmp) / f"t{stride}-{lift}-{moves}.yaml"
            rc = cli(["trot", "--event", "sprint", "--stride", str(stride), "--lift",
                      str(lift), "--stance", str(moves), "--out", str(path)])
            if rc != 0:
                raise SystemExit(f"trot {stride} {lift} {moves}: exit {rc}")
            r = run(load_gait(path, robot), robot)
            out.append(f"| {stride * 1000:.0f} mm | {lift * 1000:.0f} mm | {moves} | "
                       f"{r.speed:.4f} m/s | {r.flight:.1%} | {r.loaded_1:.1%} | "
                       f"{r.outside_support:.1%} |")
    print("\n".join(out))


if __name__ == "__main__":
    main()
