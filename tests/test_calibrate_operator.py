"""``calibrate --operator prompt|emulated``: on ``--bus virtual`` the emulated operator
places the legs by default; ``--operator prompt`` asks the real prompts on stdin (a
rehearsal: each answer has the emulated legs placed as asked), fed here by a subprocess's
stdin; the emulated operator on a real bus is refused in one line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from firmware_tools.calibration.file import load_calibration, random_mounting
from firmware_tools.model.robot import DEFAULT_ROBOT_PATH, load_robot

ZERO_PROMPT = "Put leg(s) FL, FR, RL, RR in the zero-pose fixture"


def _calibrate(*args: str, cwd: Path, stdin: str = "") -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "firmware_tools", "calibrate", *args],
                          capture_output=True, text=True, cwd=cwd, timeout=300, input=stdin)


def test_prompt_operator_on_the_virtual_bus_reads_the_answers_on_stdin(tmp_path):
    robot = load_robot(DEFAULT_ROBOT_PATH)
    truth = tmp_path / "T.yaml"
    random_mounting(np.random.default_rng(21), robot).save(truth)
    out = tmp_path / "C.yaml"
    # one Enter for the zero pose, one per mark (3 marks x 4 legs)
    res = _calibrate("--bus", "virtual", "--operator", "prompt", "--emulator-truth",
                     str(truth), "--out", str(out), cwd=tmp_path, stdin="\n" * 13)
    assert res.returncode == 0, res.stdout + res.stderr
    assert res.stdout.count(ZERO_PROMPT) == 1
    assert res.stdout.count("Place the ") == 12
    for leg in ("FL", "FR", "RL", "RR"):
        for k in range(3):
            assert f"Place the {leg} foot on mark {leg} {k}" in res.stdout
    assert "rehearsal on the virtual bus" in res.stdout
    assert res.stdout.splitlines()[-1].startswith("verdict: PASS (exit 0)")
    t, c = load_calibration(truth), load_calibration(out, robot)
    assert np.array_equal(t.sign, c.sign) and np.abs(t.offset - c.offset).max() < 0.002


def test_prompt_operator_end_of_input_aborts_in_one_line_writing_nothing(tmp_path):
    out = tmp_path / "C.yaml"
    res = _calibrate("--bus", "virtual", "--operator", "prompt", "--out", str(out),
                     cwd=tmp_path, stdin="\n" * 2)  # the zero pose and one mark only
    assert res.returncode == 2
    assert res.stdout.count("Place the ") == 2  # the third prompt met the end of input
    assert res.stderr.strip().splitlines() == [
        "firmware-tools calibrate: error: calibration aborted: end of input at the operator "
        "prompt (servos left limp, nothing written); run it again in a terminal"]
    assert not out.exists()


def test_default_on_the_virtual_bus_is_the_emulated_operator(tmp_path):
    out = tmp_path / "C.yaml"
    for extra in ((), ("--operator", "emulated")):
        res = _calibrate("--bus", "virtual", "--legs", "FL,FR,RL,RR", "--out", str(out),
                         *extra, cwd=tmp_path, stdin="")  # nothing to read: nobody asked
        assert res.returncode == 0, res.stdout + res.stderr
        assert "Place the " not in res.stdout and "rehearsal" not in res.stdout


def test_emulated_operator_on_a_real_bus_is_refused_before_the_bus_opens(tmp_path):
    out = tmp_path / "C.yaml"
    res = _calibrate("--bus", "can", "--interface", "virtual", "--operator", "emulated",
                     "--out", str(out), "--yes", cwd=tmp_path)
    assert res.returncode == 2
    (line,) = res.stderr.strip().splitlines()
    assert line == ("firmware-tools calibrate: error: --operator emulated needs --bus virtual "
                    "(it places the emulated robot's legs); on a real bus a person answers "
                    "the prompts: --operator prompt (the default)")
    assert not out.exists()
