"""Start-up of the command line: `--help`, a command's own `--help`, and a warm optimise.

Each figure is the median of several runs, beside a baseline measured in the same run:
`python -c pass` (the interpreter's own start-up). The kernels are warmed first (the
first optimisation after an install compiles them: `make setup` does it once).

`--busy` keeps the other core busy (one `yes > /dev/null` beside the runs, started here
and killed by its PID at the end), as on CI and users' laptops. `--against DIR` also
times another checkout of the project (e.g. `git archive COMMIT | tar -x -C DIR`) with
the same interpreter and libraries, its runs interleaved with this one's, so that both see
the same machine (other people's jobs come and go): the ratio is the change's.

Usage: python benchmarks/bench_startup.py [--repeats 5] [--busy] [--against DIR]
                                          [--only optimise-ga]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import REPO_ROOT, commit, machine


def once(cmd: list[str], cwd: str) -> tuple[float, float]:
    """(wall, CPU) seconds of one run; CPU (user + system of the child) depends less on
    what else the machine runs than wall time does."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, cwd=cwd, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def rows(tmp: str) -> list[tuple[str, str, list[str], str]]:
    ft = [sys.executable, "-m", "firmware_tools"]
    return [
        ("pass", "python -c pass (baseline)", [sys.executable, "-c", "pass"], "—"),
        ("help", "firmware-tools --help", [*ft, "--help"], "< 0.3 s"),
        ("run-help", "firmware-tools run --help", [*ft, "run", "--help"], ""),
        ("optimise-ga", "optimise GA 90 x 200 (warm)",
         [*ft, "optimise", "--event", "sprint", "--optimiser", "ga", "--population", "90",
          "--generations", "200", "--out", str(Path(tmp) / "g.yaml"), "--quiet"], "< 1.5 s"),
        ("optimise-cmaes", "optimise CMA-ES 18,000 evaluations (warm)",
         [*ft, "optimise", "--event", "sprint", "--optimiser", "cmaes", "--budget", "18000",
          "--out", str(Path(tmp) / "c.yaml"), "--quiet"], ""),
    ]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--busy", action="store_true", help="one `yes > /dev/null` beside the runs")
    ap.add_argument("--against", metavar="DIR", help="another checkout, timed interleaved")
    ap.add_argument("--only", action="append", help="row keys: pass help run-help optimise-ga "
                    "optimise-cmaes (the baseline `pass` is always measured)")
    args = ap.parse_args()
    print(f"machine: {machine()}; commit {commit()}; {time.strftime('%Y-%m-%d %H:%M')}"
          + ("; the other core busy (yes > /dev/null)" if args.busy else ""))
    trees = {"this": str(REPO_ROOT)}
    if args.against:
        trees["against"] = str(Path(args.against).resolve())
    busy = None
    with tempfile.TemporaryDirectory() as tmp:
        for name, tree in trees.items():  # each checkout's kernels cached before timing
            warm = subprocess.run([sys.executable, "-m", "firmware_tools.sim.batch"],
                                  check=True, capture_output=True, text=True, cwd=tree)
            print(f"{name} ({tree}): {warm.stdout.strip()}")
        todo = [r for r in rows(tmp) if r[0] == "pass" or not args.only or r[0] in args.only]
        try:
            if args.busy:
                busy = subprocess.Popen(["yes"], stdout=subprocess.DEVNULL)
                time.sleep(0.5)
            times: dict[tuple[str, str], list[float]] = {}
            cpu: dict[tuple[str, str], list[float]] = {}
            for key, _, cmd, _ in todo:
                for _ in range(args.repeats):  # interleaved: this, against, this, ...
                    for name, tree in trees.items():
                        w, c = once(cmd, tree)
                        times.setdefault((key, name), []).append(w)
                        cpu.setdefault((key, name), []).append(c)
        finally:
            if busy is not None:
                busy.kill()  # by its PID: only the process started here
                busy.wait()
    base = statistics.median(times[("pass", "this")])
    head = (f"{'what':44s} {'median':>8s} {'min':>8s} {'max':>8s} {'x baseline':>10s} "
            f"{'CPU':>7s}")
    print(head + ("  against: median  min  max    CPU  this/against (wall, CPU)"
                  if args.against else "") + "  target")
    for key, label, _, target in todo:
        t, c = times[(key, "this")], statistics.median(cpu[(key, "this")])
        med = statistics.median(t)
        line = (f"{label:44s} {med:7.3f}s {min(t):7.3f}s {max(t):7.3f}s {med / base:10.1f} "
                f"{c:6.3f}s")
        if args.against:
            a, ac = times[(key, "against")], statistics.median(cpu[(key, "against")])
            am = statistics.median(a)
            line += (f"  {am:7.3f}s {min(a):6.3f}s {max(a):6.3f}s {ac:6.3f}s "
                     f"{med / am:5.2f} {c / ac:5.2f}")
        print(f"{line}  {target}")
    if os.environ.get("BENCH_RAW"):
        for (key, name), t in times.items():
            print(key, name, "wall", " ".join(f"{v:.3f}" for v in t), "cpu",
                  " ".join(f"{v:.3f}" for v in cpu[(key, name)]))


if __name__ == "__main__":
    main()
