"""``firmware-tools servos``: model angles through the calibration, JSON, temperature."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys

import numpy as np
import pytest

from firmware_tools.calibration.file import random_mounting
from tests.conftest import GAITS, REPO_ROOT


def cli(*args):
    return subprocess.run([sys.executable, "-m", "firmware_tools", *args], capture_output=True,
                          text=True, cwd=REPO_ROOT, timeout=120)


def test_json_has_model_angles_through_the_calibration(tmp_path, robot):
    truth = random_mounting(np.random.default_rng(3), robot)
    truth.save(tmp_path / "truth.yaml")
    res = cli("servos", "--bus", "virtual", "--emulator-truth", str(tmp_path / "truth.yaml"),
              "--calibration", str(tmp_path / "truth.yaml"), "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["protocol"] == "mit" and not out["missing"] and len(out["joints"]) == 12
    raw = np.array([j["raw"] for j in out["joints"]]).reshape(4, 3)
    model = np.array([j["model"] for j in out["joints"]]).reshape(4, 3)
    # the emulated robot starts folded at (0, 0.6, 1.6) in model angles; the calibration is
    # its true mounting, so model angles come back to within the MIT encoding's step
    np.testing.assert_allclose(model, np.tile([0.0, 0.6, 1.6], (4, 1)), atol=1e-3)
    np.testing.assert_allclose(truth.to_model(raw), model, atol=1e-12)
    assert all(j["temperature"] is None for j in out["joints"])  # MIT replies carry none


def test_cybergear_servos_report_their_temperature():
    res = cli("servos", "--bus", "virtual", "--robot", str(GAITS / "robot-cybergear.yaml"),
              "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["protocol"] == "cybergear"
    assert all(j["temperature"] == 25.0 and j["faults"] == [] for j in out["joints"])
    assert out["channels"][0]["bits_per_cycle"] == 12 * 320


def test_table_names_each_joint_and_says_when_there_is_no_calibration():
    res = cli("servos", "--bus", "virtual")
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert lines[0].split()[:4] == ["joint", "servo", "raw", "rad"]
    assert lines[1].startswith("FL q1   id 1 can0")
    assert "model angles need a calibration" in res.stdout
    assert cli("servos", "--bus", "virtual", "--rate", "0").returncode == 2


# ---------------------------------------------------------------- watch, jog, zero

def trace_frames(path):
    """Frames the tool sent (servo id, kind) from a candump trace: MIT special frames by
    name, anything else of 8 bytes a command; the servos' replies (to id 0) left out."""
    import can

    from firmware_tools.servos.mit import special_kind

    out = []
    for msg in can.LogReader(str(path)):
        if msg.arbitration_id != 0:
            out.append((msg.arbitration_id, special_kind(bytes(msg.data)) or "command"))
    return out


def by_servo(frames):
    per = {}
    for sid, kind in frames:
        log = per.setdefault(sid, [])
        if not log or log[-1] != kind:
            log.append(kind)
    return per


@pytest.fixture
def truth_file(tmp_path, robot):
    path = tmp_path / "truth.yaml"
    random_mounting(np.random.default_rng(3), robot).save(path)
    return path


def virtual(truth, *args):
    return ("--bus", "virtual", "--emulator-truth", str(truth), "--calibration", str(truth),
            *args)


def test_watch_prints_one_table_per_refresh_and_leaves_the_servos_torque_off(tmp_path):
    res = cli("servos", "--watch", "--count", "3", "--interval", "0.05", "--bus", "virtual",
              "--can-log", str(tmp_path / "w.log"))
    assert res.returncode == 0, res.stderr
    heads = [ln for ln in res.stdout.splitlines() if ln.startswith("servos, read ")]
    assert [h.split()[2] for h in heads] == ["1", "2", "3"]
    assert res.stdout.count("joint   servo") == 3 and "\x1b[" not in res.stdout  # no terminal
    per = by_servo(trace_frames(tmp_path / "w.log"))
    assert sorted(per) == list(range(1, 13))
    assert all(log == ["command", "exit"] for log in per.values())  # reads, then torque off
    js = cli("servos", "--watch", "--count", "2", "--interval", "0.05", "--bus", "virtual",
             "--json")
    assert js.returncode == 0, js.stderr
    assert [len(json.loads(ln)["joints"]) for ln in js.stdout.splitlines()] == [12, 12]


def test_watch_ends_cleanly_on_ctrl_c(tmp_path):
    p = subprocess.Popen([sys.executable, "-m", "firmware_tools", "servos", "--watch",
                          "--interval", "0.1", "--bus", "virtual", "--can-log",
                          str(tmp_path / "w.log")], cwd=REPO_ROOT, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().startswith("servos, read 1")
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=60)
    finally:
        p.kill()
    assert p.returncode == 0, err
    assert "Traceback" not in err and "stopped after" in err and "torque off" in err
    per = by_servo(trace_frames(tmp_path / "w.log"))
    assert all(log[-1] == "exit" and "enter" not in log for log in per.values())


def test_jog_on_the_emulated_robot_moves_one_servo_and_exits_last(tmp_path, truth_file):
    res = cli("servos", "jog", "FL.q2", "--by", "0.05",
              *virtual(truth_file, "--can-log", str(tmp_path / "j.log")))
    assert res.returncode == 0, res.stdout + res.stderr
    assert "FL q2 (id 2 on can0): 0.6" in res.stdout and "arrived at 0.6" in res.stdout
    assert "released (damping, then motor mode off)" in res.stdout
    per = by_servo(trace_frames(tmp_path / "j.log"))
    assert per[2] == ["command", "enter", "command", "exit"]  # read, move + damping, exit
    assert all(log == ["command", "exit"] for sid, log in per.items() if sid != 2)


def test_jog_refuses_a_target_beyond_the_limits_and_a_missing_calibration(tmp_path,
                                                                          truth_file):
    res = cli("servos", "jog", "FL.q2", "--by", "1.0",
              *virtual(truth_file, "--can-log", str(tmp_path / "j.log")))
    assert res.returncode == 2
    line = res.stderr.strip()
    assert "\n" not in line and "Traceback" not in line
    assert "FL q2: target 1.6" in line and "outside its joint limits [-1.2, 1.5]" in line
    assert "nothing moved" in line
    assert all(kind == "command" for _, kind in trace_frames(tmp_path / "j.log"))  # reads
    bare = cli("servos", "jog", "FL.q2", "--by", "0.05", "--bus", "virtual")
    assert bare.returncode == 2 and "needs a calibration" in bare.stderr
    assert cli("servos", "jog", "FL.q2", "--by", "0.05", "--speed", "5",
               *virtual(truth_file)).returncode == 2


def test_ctrl_c_ends_a_held_jog_in_the_safe_stop(tmp_path, truth_file):
    p = subprocess.Popen([sys.executable, "-m", "firmware_tools", "servos", "jog", "RR.q3",
                          "--by", "-0.05", "--hold",
                          *virtual(truth_file, "--can-log", str(tmp_path / "j.log"))],
                         cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    try:
        for line in p.stdout:
            if "holding" in line:
                break
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=60)
    finally:
        p.kill()
    assert p.returncode == 0, err
    assert "Traceback" not in err and "released (damping, then motor mode off)" in out
    per = by_servo(trace_frames(tmp_path / "j.log"))
    assert per[12][-1] == "exit" and "enter" in per[12]
    assert all("enter" not in log and log[-1] == "exit" for sid, log in per.items()
               if sid != 12)


def test_zero_without_a_terminal_or_yes_is_refused_and_sends_nothing(tmp_path):
    res = cli("servos", "zero", "FL.q2", "--bus", "virtual", "--can-log",
              str(tmp_path / "z.log"))
    assert res.returncode == 2
    assert res.stderr.count("\n") == 1 and "no terminal to confirm on: nothing sent" in res.stderr
    assert "--yes" in res.stderr
    assert not (tmp_path / "z.log").exists()  # the bus was never opened


def test_zero_with_yes_zeroes_that_servo_and_says_to_recalibrate(tmp_path, truth_file):
    res = cli("servos", "zero", "5", "--yes",
              *virtual(truth_file, "--can-log", str(tmp_path / "z.log")))
    assert res.returncode == 0, res.stderr
    m = re.search(r"FR q2 \(id 5 on can0\): zero set .* now ([-+]\d\.\d{4}) rad", res.stdout)
    assert m and abs(float(m.group(1))) < 1e-3  # the MIT encoding's step
    assert "calibration" in res.stderr and "FR q2 is no longer valid" in res.stderr
    assert "recalibrate" in res.stderr
    zeros = [sid for sid, kind in trace_frames(tmp_path / "z.log") if kind == "zero"]
    assert zeros == [5]


def test_zero_asks_on_a_terminal(monkeypatch, capsys, tmp_path, truth_file):
    from firmware_tools.cli import main

    monkeypatch.setattr(sys.stdin, "isatty", lambda: True)
    answers = iter(["no", "yes"])
    monkeypatch.setattr("builtins.input", lambda prompt="": next(answers))
    log = tmp_path / "z.log"
    assert main(["servos", "zero", "FL.q2", *virtual(truth_file, "--can-log", str(log))]) == 1
    out = capsys.readouterr()
    assert "becomes invalid: recalibrate" in out.out and "not zeroed: nothing sent" in out.err
    assert not log.exists()
    assert main(["servos", "zero", "FL.q2", *virtual(truth_file, "--can-log", str(log))]) == 0
    # one zero to id 2 (sent again if its answer was missed: the same position, the same
    # zero), to no other servo
    zeros = [sid for sid, kind in trace_frames(log) if kind == "zero"]
    assert zeros and set(zeros) == {2} and len(zeros) <= 3


def test_json_on_a_mixed_robot_gives_each_joints_protocol():
    from firmware_tools.io.paths import packaged

    res = cli("servos", "--bus", "virtual", "--robot", str(packaged("robot-mixed.yaml")),
              "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    # can0 (FL, FR) speaks MIT, can1 (RL, RR) CyberGear: each joint says which
    assert [j["protocol"] for j in out["joints"]] == ["mit"] * 6 + ["cybergear"] * 6
    assert out["protocols"] == ["mit", "cybergear"] and out["protocol"] == "mit"
    temps = [j["temperature"] for j in out["joints"]]
    assert temps[:6] == [None] * 6 and all(t is not None for t in temps[6:])
    assert all(j["faults"] == [] for j in out["joints"])
