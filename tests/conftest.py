"""Shared fixtures. Tests never touch hardware and keep rerun's analytics off."""

from __future__ import annotations

import os

os.environ.setdefault("RERUN_ANALYTICS", "off")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from firmware_tools.gait import load_gait  # noqa: E402
from firmware_tools.robot import REPO_ROOT, load_robot  # noqa: E402

GAITS = REPO_ROOT / "gaits"


@pytest.fixture(scope="session", autouse=True)
def rerun_analytics_off():
    """rerun's analytics off for the test session (and whatever viewer a test starts)."""
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    exe = Path(sys.executable).with_name("rerun")
    exe = str(exe) if exe.exists() else shutil.which("rerun")
    if exe:
        subprocess.run([exe, "analytics", "disable"], capture_output=True, timeout=60)


@pytest.fixture(scope="session")
def robot():
    return load_robot(GAITS / "robot.yaml")


@pytest.fixture(scope="session")
def trot_sprint(robot):
    return load_gait(GAITS / "trot-sprint.yaml", robot)


@pytest.fixture(scope="session")
def trot_rotation(robot):
    return load_gait(GAITS / "trot-rotation.yaml", robot)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
