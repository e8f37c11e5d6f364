"""Shared set-up for the benchmark scripts: the same population for every contender."""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
os.environ.setdefault("RERUN_ANALYTICS", "off")

from firmware_tools.io.paths import packaged  # noqa: E402
from firmware_tools.model.gait import load_gait  # noqa: E402
from firmware_tools.model.robot import load_robot  # noqa: E402

REPO_ROOT = Path(__file__).resolve().parent.parent
#: The held-out robots of docs/RESULTS.md (``random_set(robot, n, HELD_OUT_SEED)``): never
#: an optimisation seed (``optimise --seed``, small integers; the re-check's seed + 1000003).
HELD_OUT_SEED = 7919
BAR = 0.7  # issue 13's success: at least this share of the model's speed
GAITS = packaged("robot.yaml").parent  # the shipped robot, jig, trots and gaits


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}"


def population(event: str = "sprint", n: int = 90, scale: float = 0.01, seed: int = 1):
    robot = load_robot()
    gait = load_gait(GAITS / f"trot-{event}.yaml", robot)
    rng = np.random.default_rng(seed)
    noise = rng.normal(0.0, scale, size=(n, *gait.waypoints.shape))
    noise[0] = 0.0
    pop = np.clip(gait.waypoints + noise, robot.q_min_array, robot.q_max_array)
    return robot, gait, pop


def commit() -> str:
    """The commit the benchmark ran on (with '+changes' when the work tree differs)."""
    import subprocess

    root = Path(__file__).resolve().parent.parent
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root,
                              capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=root, capture_output=True, text=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("+changes" if dirty else "")
