"""Search the crawl template's parameters for static walking on plausible robots.

The crawl template (``firmware-tools crawl``) has a dozen parameters (stride, reach,
height, lift, the body shift's margin and bound, hover, the beats, the leg order). Which
of them make a crawl walk statically on the physics is not what the kinematic model
says (docs/RESULTS.md, "The crawl"): this searches them on the physics, on the nominal
robot and random plausible robots of a *training* seed (never the held-out seed 7919 of
``results_robust.py``), and writes the best crawl as a gait file whose provenance holds
the parameters and the search.

Score per candidate: the mean over the robots of a graded static success (1 for a run
with no fall or fault, within the static rule's bounds and at 70 % of the model's speed;
a run over a bound keeps ``(bound / figure)²`` per figure, so the search has a slope),
plus ``0.2 x`` the median physics speed over the event's target speed (SPEC issue 24:
0.10 m/s, 0.45 rad/s). A (1 + 4) evolution strategy on the parameters scaled to [0, 1],
step halved when a generation brings nothing, from the given start; every draw from
``--seed``.

    python benchmarks/crawl_template_search.py --event rotation --budget 60 --out X.yaml
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from firmware_tools.io.errors import IKError
from firmware_tools.model.robot import DEFAULT_ROBOT_PATH, load_robot
from firmware_tools.model.templates import CrawlShape, crawl_gait
from firmware_tools.physics.fast import fast_check
from firmware_tools.physics.perturb import NOMINAL, random_set
from firmware_tools.sim.reference import simulate

TARGET = {"sprint": 0.10, "rotation": 0.45}
#: name: (low, high); beats and order are searched as integers / choices.
BOX = {
    "sprint": {"stride": (0.02, 0.10), "reach": (0.065, 0.095), "height": (0.09, 0.125),
               "lift": (0.006, 0.022), "margin": (0.0, 0.04), "max_shift": (0.0, 0.03),
               "hover": (0.0, 0.006), "shift_beats": (1, 3), "swing_beats": (2, 6)},
    "rotation": {"stride": (0.25, 0.8), "reach": (0.065, 0.095), "height": (0.09, 0.125),
                 "lift": (0.006, 0.022), "margin": (0.0, 0.04), "max_shift": (0.0, 0.03),
                 "hover": (0.0, 0.006), "shift_beats": (1, 3), "swing_beats": (2, 6)},
}
ORDERS = {"sprint": (("FL", "RR", "FR", "RL"), ("FR", "RL", "FL", "RR"),
                     ("RL", "FL", "RR", "FR")),
          "rotation": (("RL", "FL", "FR", "RR"), ("FL", "RL", "RR", "FR"))}
INTS = ("shift_beats", "swing_beats")


def decode(event: str, x: np.ndarray, order: int) -> dict:
    out = {}
    for v, (name, (lo, hi)) in zip(x, BOX[event].items(), strict=True):
        val = lo + float(np.clip(v, 0.0, 1.0)) * (hi - lo)
        out[name] = int(round(val)) if name in INTS else val
    out["order"] = ORDERS[event][order]
    return out


def make(robot, event: str, p: dict):  # noqa: ANN201
    shape = CrawlShape(p["shift_beats"], p["swing_beats"])
    return crawl_gait(robot, event, stride=p["stride"], reach=p["reach"], height=p["height"],
                      lift=p["lift"], max_shift=p["max_shift"], margin=p["margin"],
                      order=p["order"], shape=shape, hover=p["hover"])


def evaluate(robot, event: str, p: dict, robots: list, cycles: int,
             tighten: float = 1.0) -> dict:
    try:
        gait = make(robot, event, p)
    except (IKError, ValueError):
        return {"score": -math.inf, "why": "out of reach"}
    ev = simulate(gait, robot)
    if not ev.valid or ev.penalty > 0:
        return {"score": -math.inf, "why": "invalid or penalised in the model"}
    b = robot.static_bounds
    soft, speeds, passed = [], [], 0
    for pert in robots:
        r = fast_check(gait, robot, cycles=cycles, perturbation=pert, feasibility=False)
        ok = not r.fell and r.reason is None and math.isfinite(r.ratio) and r.ratio >= 0.7
        g = 1.0 if ok else 0.0
        for fig, bound in ((r.flight, b.max_flight * tighten),
                           (r.outside_support, b.max_outside_support * tighten)):
            if math.isfinite(fig) and fig > bound:
                g *= (bound / fig) ** 2
        passed += int(ok and r.static_ok)
        soft.append(g)
        speeds.append(r.speed if math.isfinite(r.speed) else 0.0)
    score = float(np.mean(soft)) + 0.2 * float(np.median(speeds)) / TARGET[event]
    return {"score": score, "passed": passed, "robots": len(robots),
            "median_speed": float(np.median(speeds)), "model_speed": ev.speed}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--event", choices=tuple(BOX), required=True)
    ap.add_argument("--budget", type=int, default=60, help="candidates evaluated (60)")
    ap.add_argument("--robots", type=int, default=5, help="random robots besides nominal")
    ap.add_argument("--cycles", type=int, default=4)
    ap.add_argument("--seed", type=int, default=101, help="training seed (not 7919)")
    ap.add_argument("--start", help="JSON of a start point's parameters")
    ap.add_argument("--tighten", type=float, default=1.0,
                    help="score against the static bounds times this (0.5: half the rule's "
                    "flight and CG-outside fractions, a margin for robots not searched on)")
    ap.add_argument("--out", required=True)
    ap.add_argument("--name", help="the gait's name (default: the --out file's)")
    ap.add_argument("--log", help="JSON lines of every candidate")
    args = ap.parse_args()
    if args.seed == 7919:
        sys.exit("--seed 7919 is results_robust.py's held-out set: search on another")
    robot = load_robot(DEFAULT_ROBOT_PATH)
    robots = [NOMINAL, *random_set(robot, args.robots, args.seed)]
    rng = np.random.default_rng(args.seed)
    dims = len(BOX[args.event])
    if args.start:
        s = json.loads(args.start)
        x = np.array([(s[n] - lo) / (hi - lo) for n, (lo, hi) in BOX[args.event].items()])
        order = ORDERS[args.event].index(tuple(s["order"]))
    else:
        x, order = np.full(dims, 0.5), 0
    best = evaluate(robot, args.event, decode(args.event, x, order), robots, args.cycles,
                    args.tighten)
    log = open(args.log, "a") if args.log else None  # noqa: SIM115
    step, n, t0 = 0.15, 1, time.perf_counter()
    while n + 4 <= args.budget:
        improved = False
        for _ in range(4):
            y = np.clip(x + rng.normal(0, step, dims), 0, 1)
            o = order if rng.random() > 0.15 else int(rng.integers(len(ORDERS[args.event])))
            p = decode(args.event, y, o)
            res = evaluate(robot, args.event, p, robots, args.cycles, args.tighten)
            n += 1
            if log:
                log.write(json.dumps({**p, **res}) + "\n")
                log.flush()
            if res["score"] > best["score"]:
                x, order, best, improved = y, o, res, True
        if not improved:
            step = max(step / 2, 0.01)
        print(f"{n} candidates, {time.perf_counter() - t0:.0f} s: best {best}", flush=True)
    p = decode(args.event, x, order)
    gait = make(robot, args.event, p)
    prov = dict(gait.provenance)
    prov["search"] = {"tool": "benchmarks/crawl_template_search.py", "seed": args.seed,
                      "robots": args.robots, "cycles": args.cycles, "budget": args.budget,
                      "tighten": args.tighten,
                      "candidates": n, "best": best,
                      "command": " ".join(["python", *sys.argv])}
    gait = gait.with_waypoints(gait.waypoints, name=args.name or Path(args.out).stem,
                               provenance=prov)
    # What the file says it does, as the optimiser writes it: the model's evaluation and
    # the physics check on the nominal robot (20 cycles).
    from firmware_tools.cli.evaluate import evaluation_record
    from firmware_tools.physics.check import physics_check

    evaluation = evaluation_record(simulate(gait, robot))
    evaluation["physics"] = physics_check(gait, robot, cycles=20).to_dict()
    gait = gait.with_waypoints(gait.waypoints, evaluation=evaluation)
    gait.save(args.out)
    print(f"wrote {args.out}: {json.dumps(p)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
