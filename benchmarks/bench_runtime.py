"""The runtime loop at 200, 500 and 1000 Hz with the emulated robot in-process.

Per rate: achieved rate, overrun fraction, p50 / p99 period error, and the
runtime's own CPU time per tick (thread CPU of a tick minus what the bus
exchange itself costs). A 500 Hz loop needs two 1 Mbit/s channels and 1000 Hz
four (bench_bus), so each rate runs on a robot description with that many.
The machine's own timing noise is measured in the same run as a baseline: a
loop at the same rate doing nothing but sleeping to absolute deadlines, in
another process, alongside the run it is compared with.

Usage: python benchmarks/bench_runtime.py [--seconds 20]
"""

from __future__ import annotations

import argparse
import copy
import subprocess
import sys
import time

import numpy as np
import yaml
from _common import GAITS, REPO_ROOT, machine  # noqa: F401

from firmware_tools.calibration.file import random_mounting
from firmware_tools.model.gait import load_gait
from firmware_tools.model.robot import DEFAULT_ROBOT_PATH, robot_from_dict
from firmware_tools.runtime.loop import Runtime, RuntimeSettings
from firmware_tools.servos.canbus import ServoBus
from hil.emulator import EmulatedRobot
from hil.ideal import IdealServos

CHANNELS = {200: 1, 500: 2, 1000: 4}


def robot_with(n_channels: int):
    data = copy.deepcopy(yaml.safe_load(DEFAULT_ROBOT_PATH.read_text()))
    data["servos"]["channels"] = {f"can{i}": {"bitrate": 1000000} for i in range(n_channels)}
    for li, leg in enumerate(("FL", "FR", "RL", "RR")):
        data["servos"]["joints"][leg] = [[f"can{(3 * li + j) * n_channels // 12}", 3 * li + j + 1]
                                         for j in range(3)]
    return robot_from_dict(data, DEFAULT_ROBOT_PATH)


def baseline(rate: float, seconds: float) -> tuple[float, list[float]]:
    period = 1.0 / rate
    t = time.perf_counter()
    starts, overruns, n = [], 0, int(seconds * rate)
    deadline = t
    for _ in range(n):
        starts.append(time.perf_counter())
        deadline += period
        now = time.perf_counter()
        if now > deadline:
            overruns += 1
            deadline += np.floor((now - deadline) / period) * period
            continue
        while (left := deadline - time.perf_counter()) > 0:
            time.sleep(left if left > 0.002 else left / 2 if left > 0.0002 else 0)
    return overruns / n, list(np.diff(starts) - period)


def run_rate(rate: int, seconds: float):
    robot = robot_with(CHANNELS[rate])
    gait = load_gait(GAITS / "sprint-dynamic.yaml", robot)
    mounting = random_mounting(np.random.default_rng(3), robot)
    with EmulatedRobot(robot.servo_map, robot.actuator, mounting) as emu:
        with ServoBus.open(robot.servo_map, robot.actuator, interface="virtual",
                           channels=emu.bus_channels()) as bus:
            rt = Runtime(gait, robot, mounting, bus,
                         RuntimeSettings(rate=rate, duration=seconds, overrun_streak=10**9,
                                         missed_ticks=10**6, track_tol=10.0,
                                         reach_timeout=10**6))
            rt.tick_stats = []
            summary = rt.run()
    stats = np.array(rt.tick_stats)
    period_err = np.diff(stats[:, 0]) - 1.0 / rate
    own = stats[:, 1] - stats[:, 2]
    return summary, period_err, own, stats


def echo_tick_cost(robot, gait, ticks: int = 4000) -> np.ndarray:
    """The runtime's own cost per tick with nothing else in the process: the ideal servos
    of hil/ideal.py (exactly where they were told to be, answering at once, on simulated
    time), so no emulator thread competes for the interpreter."""
    from firmware_tools.calibration.file import Calibration
    start = gait.waypoints[np.arange(4), gait.phases.start_k]
    bus = IdealServos(robot, 200.0, initial=Calibration.identity().to_raw(start).reshape(12))
    rt = Runtime(gait, robot, Calibration.identity(robot), bus,
                 RuntimeSettings(rate=200, duration=ticks / 200), clock=bus.clock,
                 realtime=False)
    rt.tick_stats = []
    rt.run()
    stats = np.array(rt.tick_stats)
    return stats[:, 1] - stats[:, 2]


def start_baseline(rate: float, seconds: float) -> subprocess.Popen:
    """The do-nothing loop at ``rate`` in another process, over the same seconds as the run:
    the machine's own stalls, measured while they happen to the run."""
    return subprocess.Popen([sys.executable, __file__, "--baseline", str(rate),
                             "--seconds", str(seconds)], stdout=subprocess.PIPE, text=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--baseline", type=float, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.baseline:
        print(baseline(args.baseline, args.seconds)[0])
        return
    print(f"machine: {machine()}")
    print(f"{'rate':>6s} {'ch':>3s} {'achieved':>9s} {'overruns':>9s} {'baseline':>9s} "
          f"{'p50 err':>8s} {'p99 err':>8s} {'own CPU/tick':>12s} "
          f"{'p99 own':>8s} {'missed':>7s}  stop")
    for rate in (200, 500, 1000):
        base = start_baseline(rate, args.seconds + 0.5)
        summary, err, own, stats = run_rate(rate, args.seconds)
        base_over = float(base.communicate()[0])
        over = summary.overruns / max(1, summary.ticks)
        print(f"{rate:6d} {CHANNELS[rate]:3d} {summary.achieved_rate:8.1f}Hz {over:9.3%} "
              f"{base_over:9.3%} "
              f"{np.percentile(np.abs(err), 50) * 1e6:6.0f}us "
              f"{np.percentile(np.abs(err), 99) * 1e6:6.0f}us {np.median(own) * 1e6:10.0f}us "
              f"{np.percentile(own, 99) * 1e6:6.0f}us "
              f"{summary.missed_replies / max(1, 12 * summary.ticks):7.2%}  {summary.stop}")
    robot = robot_with(1)
    gait = load_gait(GAITS / "sprint-dynamic.yaml", robot)
    own = echo_tick_cost(robot, gait)
    print(f"runtime's own work per tick on ideal servos (no emulator in the process): "
          f"p50 {np.median(own) * 1e6:.0f} us, p99 {np.percentile(own, 99) * 1e6:.0f} us")
    print("overruns: ticks whose work ended past their deadline (a stall of many periods "
          "counts once). baseline: a do-nothing loop at the same rate in another process over "
          "the same seconds (this machine's own stalls). own CPU: the runtime's work per tick, bus "
          "send excluded (target < 150 us). missed: replies not in by the next release.")


if __name__ == "__main__":
    main()
