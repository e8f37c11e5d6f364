"""Logging cost per tick at 500 Hz: the batched RunRecorder vs naive per-tick ``rr.log``.

Both log the same data every tick (24 joint scalars, the legs in 3D, 4 feet, the CG,
the support and the stability distance) for ``--seconds`` of a 500 Hz loop. The
loop thread's CPU per tick is what the runtime pays (target < 100 us); the process
CPU per tick adds the batched recorder's worker thread.

Usage: python benchmarks/bench_logging.py [--seconds 4]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from _common import GAITS, REPO_ROOT, machine  # noqa: F401

from firmware_tools import JOINTS, LEGS
from firmware_tools.model import kinematics
from firmware_tools.model.fitness import support_distance
from firmware_tools.model.gait import load_gait
from firmware_tools.model.robot import load_robot
from firmware_tools.recording.rerun import RunRecorder, _support_strip, open_stream, read_rrd

RATE = 500.0


def trajectory(robot, n):
    gait = load_gait(GAITS / "sprint-dynamic.yaml", robot)
    w = gait.waypoints
    t = np.linspace(0, 1, n)[:, None, None]
    q = w[None, :, 0] * (1 - t) + w[None, :, 1] * t
    grounded = np.tile([True, False, False, True], (n, 1))
    return gait, q, grounded


class NaiveRecorder:
    """Everything logged with rr.log on every tick, as a first version would."""

    def __init__(self, path, robot):
        import rerun as rr

        self.rr, self.robot = rr, robot
        self.rec = open_stream(path, "naive")

    def tick(self, tick, t, sp, fb, grounded, targets):
        rr, rec = self.rr, self.rec
        rec.set_time("tick", sequence=tick)
        rec.set_time("time", duration=t)
        for i, leg in enumerate(LEGS):
            for j, jn in enumerate(JOINTS):
                rec.log(f"joints/{leg}/{jn}/setpoint", rr.Scalars(sp[i, j]))
                rec.log(f"joints/{leg}/{jn}/feedback", rr.Scalars(fb[i, j]))
        pts = kinematics.leg_points(fb, self.robot)
        rec.log("robot/legs", rr.LineStrips3D(list(pts)))
        for i, leg in enumerate(LEGS):
            rec.log(f"feet/{leg}", rr.Points3D([pts[i, 3]]))
        cg = kinematics.cg(fb, self.robot)
        rec.log("cg", rr.Points3D([cg]))
        rec.log("support", rr.LineStrips3D([_support_strip(pts[:, 3], grounded)]))
        d = support_distance(cg[0], cg[1], pts[:, 3, 0], pts[:, 3, 1], grounded)
        rec.log("stability/distance", rr.Scalars(d if np.isfinite(d) else np.nan))

    def event(self, *a, **k):
        pass

    def close(self):
        self.rec.flush()
        self.rec.disconnect()


def measure(make, robot, seconds):
    n = int(seconds * RATE)
    gait, q, grounded = trajectory(robot, n)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "x.rrd"
        rec = make(path)
        period = 1.0 / RATE
        deadline = time.perf_counter()
        loop_cpu = 0.0
        p0 = time.process_time()
        for k in range(n):
            c0 = time.thread_time()
            rec.tick(k + 1, (k + 1) * period, q[k], q[k], grounded[k], None)
            loop_cpu += time.thread_time() - c0
            deadline += period
            while (left := deadline - time.perf_counter()) > 0:
                time.sleep(left if left > 0.002 else 0)
        rec.close()
        proc_cpu = time.process_time() - p0
        rows = sum(rb.num_rows for rb in read_rrd(path)["/joints/FL/q1/setpoint"])
    return loop_cpu / n, proc_cpu / n, rows, n


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=4.0)
    args = ap.parse_args()
    robot = load_robot()
    gait = load_gait(GAITS / "sprint-dynamic.yaml", robot)
    print(f"machine: {machine()}")
    results = {}
    for name, make in (("batched (RunRecorder)", lambda p: RunRecorder(p, robot, gait, RATE)),
                       ("naive per-tick rr.log", lambda p: NaiveRecorder(p, robot))):
        results[name] = measure(make, robot, args.seconds)
    print(f"{'recorder':24s} {'loop CPU/tick':>14s} {'process CPU/tick':>17s} {'rows':>6s}")
    for name, (loop, proc, rows, n) in results.items():
        print(f"{name:24s} {loop * 1e6:12.1f}us {proc * 1e6:15.1f}us {rows:6d}/{n}")
    b, nv = results["batched (RunRecorder)"], results["naive per-tick rr.log"]
    print(f"batched costs the loop {nv[0] / b[0]:.0f}x less than naive logging "
          f"(target < 100 us per tick at 500 Hz)")


if __name__ == "__main__":
    main()
