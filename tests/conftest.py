"""Shared fixtures. Tests never touch hardware and keep rerun's analytics off."""

from __future__ import annotations

import copy
import os
import tempfile  # noqa: E402

# The per-user robot folder (calibrations, gait store) of every test is a fresh temporary
# one: tests never write into the user's own data folder.
os.environ["XDG_DATA_HOME"] = tempfile.mkdtemp(prefix="ft-test-data-")
os.environ.pop("FIRMWARE_TOOLS_ROBOT", None)

from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import yaml  # noqa: E402

from firmware_tools.io.paths import packaged  # noqa: E402
from firmware_tools.model.gait import load_gait  # noqa: E402
from firmware_tools.model.robot import DEFAULT_ROBOT_PATH, load_robot, robot_from_dict  # noqa: E402,E501
from firmware_tools.recording.rerun import analytics_off_env, disable_analytics  # noqa: E402

# rerun's analytics: rerun 0.41 ignores RERUN_ANALYTICS and reads
# $XDG_CONFIG_HOME/rerun/analytics.json, so the session's config home is a fresh temporary
# one whose analytics.json says disabled, which every rerun process a test starts inherits
# (the user's own config home stays in XDG_CONFIG_DIRS for pip and the like). The user's
# ~/.config/rerun is never read or changed.
os.environ.pop("FORCE_RERUN_ANALYTICS", None)
os.environ.update(analytics_off_env(home=tempfile.mkdtemp(prefix="ft-test-config-")))

REPO_ROOT = Path(__file__).resolve().parent.parent
GAITS = packaged("robot.yaml").parent  # the shipped robot, jig, trots and gaits


def robot_with(**sections):
    """The default robot with ``sections`` merged into its YAML sections, read and checked
    as the file would be (e.g. ``robot_with(actuator={"stance_feedforward": 0.0})``)."""
    data = copy.deepcopy(yaml.safe_load(DEFAULT_ROBOT_PATH.read_text()))
    for name, values in sections.items():
        data.setdefault(name, {}).update(values)
    return robot_from_dict(data, DEFAULT_ROBOT_PATH)


@pytest.fixture(scope="session", autouse=True)
def rerun_analytics_off():
    """rerun's analytics off for the test session (and whatever viewer a test starts), in
    the session's own config home only."""
    return disable_analytics(os.environ["XDG_CONFIG_HOME"])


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
