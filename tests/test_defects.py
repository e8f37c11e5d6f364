"""The small defects of issue 12 and rerun's analytics (issue 16, item 7), one test each.

No hardware: CAN is python-can's in-process ``virtual`` interface; no wall-clock timing.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import stat
import subprocess
import sys
import uuid
from pathlib import Path

import numpy as np
import pytest

from firmware_tools.cli import EXIT_BROKEN_PIPE, main, report
from firmware_tools.io.paths import packaged
from firmware_tools.model.robot import load_robot
from tests.conftest import GAITS, REPO_ROOT


def ft(*args: str, **kwargs: object) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "firmware_tools", *args], capture_output=True,
                          text=True, cwd=REPO_ROOT, timeout=300, **kwargs)


def one_line_error(stderr: str, *words: str) -> str:
    """The single stderr line of a user error (no traceback), containing ``words``."""
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, stderr
    assert "Traceback" not in stderr
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


# --------------------------------------------------------------- 1. calibrate, no terminal
class FakeStdin:
    """stdin as a test wants it: a terminal or not, and what each prompt reads."""

    def __init__(self, tty: bool, on_readline=None) -> None:
        self.tty = tty
        self.on_readline = on_readline
        self.prompts = 0

    def isatty(self) -> bool:
        return self.tty

    def readline(self, *args: object) -> str:
        self.prompts += 1
        if self.on_readline is not None:
            self.on_readline()
        return ""  # end of input

    def fileno(self) -> int:
        raise OSError("not a real stdin")


def test_calibrate_with_stdin_not_a_terminal_is_one_line_exit_2(tmp_path):
    out = tmp_path / "cal.yaml"
    res = ft("calibrate", "--bus", "can", "--interface", "virtual", "--channel",
             f"can0=ft-nobody-{uuid.uuid4().hex[:8]}", "--out", str(out),
             stdin=subprocess.DEVNULL)
    assert res.returncode == 2, (res.stdout, res.stderr)
    one_line_error(res.stderr, "calibration needs an operator at a terminal",
                   "--bus virtual")
    assert "no reply" not in res.stdout  # refused before the bus was even tried
    assert not out.exists()


class RecordingBus:
    """An ideal bus of 12 servos that answer at once; records what it was told."""

    def __init__(self) -> None:
        self.calls: list[str] = []

    def _result(self, name: str):
        from firmware_tools.servos.base import CycleResult

        self.calls.append(name)
        return CycleResult(np.zeros(12), np.zeros(12), np.zeros(12), [])

    def read_positions(self):
        return self._result("read")

    def exit_motor_mode(self, joints=range(12)):
        return self._result("exit")

    def enter_motor_mode(self, joints=range(12)):
        return self._result("enter")

    def cycle(self, *args, **kwargs):
        return self._result("cycle")


@pytest.fixture
def fake_bus(monkeypatch):
    """calibrate's servo bus replaced by a :class:`RecordingBus` (``opened`` counts)."""
    import contextlib

    import firmware_tools.cli.calibrate as mod
    from firmware_tools.cli._bus import BusSession

    bus = RecordingBus()
    bus.opened = 0

    @contextlib.contextmanager
    def open_bus(args, robot):
        bus.opened += 1
        yield BusSession(bus, None, None)
    monkeypatch.setattr(mod, "open_bus", open_bus)
    return bus


def test_calibrate_without_a_terminal_moves_nothing(tmp_path, monkeypatch, capsys, fake_bus):
    out = tmp_path / "cal.yaml"
    monkeypatch.setattr(sys, "stdin", FakeStdin(tty=False))
    assert main(["calibrate", "--out", str(out)]) == 2
    one_line_error(capsys.readouterr().err, "terminal")
    assert fake_bus.opened == 0 and fake_bus.calls == []  # the bus was never opened
    assert not out.exists()


def test_calibrate_eof_at_the_prompt_leaves_the_servos_limp(tmp_path, monkeypatch, capsys,
                                                            fake_bus):
    out = tmp_path / "cal.yaml"
    at_prompt = []
    stdin = FakeStdin(tty=True, on_readline=lambda: at_prompt.extend(fake_bus.calls))
    monkeypatch.setattr(sys, "stdin", stdin)
    assert main(["calibrate", "--out", str(out), "--yes"]) == 2  # armed: on to the operator
    line = one_line_error(capsys.readouterr().err, "end of input", "limp")
    assert line.startswith("firmware-tools calibrate: error:")
    assert stdin.prompts == 1
    assert at_prompt == ["read", "exit"]  # limp for the operator, then the prompt
    assert fake_bus.calls == ["read", "exit", "exit"]  # and exit motor mode again after EOF
    assert not out.exists()


# ----------------------------------------------------------------------- 2. CAN_CHANNEL
def _bus_args(*channels: str) -> argparse.Namespace:
    return argparse.Namespace(bus="can", interface="virtual", channel=list(channels),
                              can_log=None)


def _opened_channels(robot, *channels: str) -> dict[str, str]:
    from firmware_tools.cli._bus import open_bus

    with open_bus(_bus_args(*channels), robot) as s:
        return {name: b.channel_id for name, b in s.bus.buses.items()}


@pytest.fixture
def no_can_config(monkeypatch):
    """python-can's configuration empty (no env, no config file): only the test's."""
    import can

    for var in ("CAN_CHANNEL", "CAN_INTERFACE", "CAN_BITRATE", "CAN_CONFIG"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setattr(can.util, "CONFIG_FILES", [])
    monkeypatch.setattr(can, "rc", {})


def _robot_with_channels(tmp_path: Path, channels: str, second: bool = False):
    text = packaged("robot.yaml").read_text(encoding="utf-8")
    text = text.replace("    can0: {bitrate: 1000000}", channels)
    if second:
        text = text.replace("RR: [[can0, 10], [can0, 11], [can0, 12]]",
                            "RR: [[can1, 10], [can1, 11], [can1, 12]]")
    path = tmp_path / "robot.yaml"
    path.write_text(text, encoding="utf-8")
    return load_robot(path)


def test_can_channel_names_the_adapter_of_a_single_channel_robot(robot, monkeypatch,
                                                                  no_can_config):
    assert _opened_channels(robot) == {"can0": "can0"}  # nothing configured: the name
    monkeypatch.setenv("CAN_CHANNEL", "ft-env-chan")
    assert _opened_channels(robot) == {"can0": "ft-env-chan"}
    assert _opened_channels(robot, "can0=ft-option") == {"can0": "ft-option"}  # --channel first


def test_the_robot_description_channel_beats_can_channel(tmp_path, monkeypatch, no_can_config):
    robot = _robot_with_channels(tmp_path, "    can0: {bitrate: 1000000, channel: ft-robot}")
    monkeypatch.setenv("CAN_CHANNEL", "ft-env-chan")
    assert _opened_channels(robot) == {"can0": "ft-robot"}
    assert _opened_channels(robot, "can0=ft-option") == {"can0": "ft-option"}


def test_can_channel_is_not_used_for_a_robot_with_two_channels(tmp_path, monkeypatch,
                                                               no_can_config):
    robot = _robot_with_channels(tmp_path, "    can0: {bitrate: 1000000}\n"
                                           "    can1: {bitrate: 1000000}", second=True)
    monkeypatch.setenv("CAN_CHANNEL", "ft-env-chan")  # one variable cannot name two adapters
    assert _opened_channels(robot) == {"can0": "can0", "can1": "can1"}


def test_the_frames_go_out_on_the_channel_can_channel_names(robot, monkeypatch, no_can_config):
    import can

    from firmware_tools.cli._bus import open_bus

    chan = f"ft-env-{uuid.uuid4().hex[:8]}"
    monkeypatch.setenv("CAN_CHANNEL", chan)
    listener = can.Bus(interface="virtual", channel=chan)  # no servo answers: no timing
    try:
        with open_bus(_bus_args(), robot) as s:
            s.bus.read_positions()  # one torque-off command per servo
        frames = [listener.recv(5.0) for _ in range(12)]
    finally:
        listener.shutdown()
    assert all(f is not None for f in frames)
    assert sorted(f.arbitration_id for f in frames) == list(range(1, 13))


# ------------------------------------------------------------------- 3. a closed stdout
def _rrd(tmp_path: Path) -> Path:
    log = tmp_path / "sim.rrd"
    res = ft("simulate", "trot-sprint", "--log", str(log))
    assert res.returncode == 0, res.stderr
    return log


def _closed_stdout_run(*args: str) -> tuple[int, str]:
    """Run the CLI with stdout a pipe whose reading end is already closed (what
    ``| head -1`` leaves once head has exited), deterministically."""
    p = subprocess.Popen([sys.executable, "-m", "firmware_tools", *args], cwd=REPO_ROOT,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    p.stdout.close()
    err = p.stderr.read()
    return p.wait(timeout=300), err


def test_replay_summary_into_a_closed_pipe_ends_quietly(tmp_path):
    code, err = _closed_stdout_run("replay", str(_rrd(tmp_path)), "--summary")
    assert err == ""  # neither "not a readable rerun recording: Broken pipe" nor a traceback
    assert code == 0  # the summary was complete: a read-only command that succeeded


def test_help_into_a_closed_pipe_ends_quietly():
    code, err = _closed_stdout_run("--help")
    assert (code, err) == (0, "")


def test_replay_summary_piped_to_head(tmp_path):
    log = _rrd(tmp_path)
    res = subprocess.run(f"{sys.executable} -m firmware_tools replay {log} --summary | head -1",
                         shell=True, capture_output=True, text=True, cwd=REPO_ROOT, timeout=300)
    assert res.stdout == f"{log}:\n"
    assert res.stderr == ""


class ClosedStdout:
    """sys.stdout on a pipe nobody reads any more: writes are buffered, a flush fails."""

    def write(self, text: str) -> int:
        return len(text)

    def flush(self) -> None:
        raise BrokenPipeError(32, "Broken pipe")

    def fileno(self) -> int:
        raise OSError("no real file")


@pytest.fixture
def fake_command(monkeypatch):
    """``firmware-tools robot`` replaced by a test's function."""
    import firmware_tools.cli.robot as mod

    def install(fn) -> None:
        monkeypatch.setattr(mod, "run", fn)
    return install


def test_a_closed_stdout_keeps_a_failed_commands_code(monkeypatch, fake_command):
    def faulted(args):
        print("safety stop: FL q2 tracking error")
        return 1
    fake_command(faulted)
    monkeypatch.setattr(sys, "stdout", ClosedStdout())
    assert main(["robot"]) == 1  # the fault's code, not 0


def test_a_command_cut_short_by_a_closed_stdout_is_not_a_success(monkeypatch, fake_command):
    def cut_short(args):
        print("x" * 100)
        sys.stdout.flush()
        return 0
    fake_command(cut_short)
    monkeypatch.setattr(sys, "stdout", ClosedStdout())
    assert main(["robot"]) == EXIT_BROKEN_PIPE == 141


def test_report_keeps_the_code_it_was_given(monkeypatch, fake_command):
    fake_command(lambda args: report("controlled stop, 3 servos unacknowledged", 3))
    monkeypatch.setattr(sys, "stdout", ClosedStdout())
    assert main(["robot"]) == 3


# ------------------------------------------------------------------------ 4. the umask
@pytest.fixture
def umask():
    saved = os.umask(0o022)
    os.umask(saved)

    def set_mask(mask: int) -> None:
        os.umask(mask)
    yield set_mask
    os.umask(saved)


@pytest.mark.parametrize("mask", [0o022, 0o002, 0o077, 0o027])
def test_new_files_follow_the_umask(tmp_path, umask, mask):
    from firmware_tools.io.fileio import atomic_write_text, current_umask

    umask(mask)
    assert current_umask() == mask
    p = atomic_write_text(tmp_path / "sub" / "new.yaml", "a: 1\n")
    assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~mask
    assert p.read_text() == "a: 1\n"


def test_a_replaced_file_keeps_its_mode_and_its_backup_too(tmp_path, umask):
    from firmware_tools.io.fileio import atomic_write_text

    umask(0o022)
    p = tmp_path / "cal.yaml"
    p.write_text("old\n")
    p.chmod(0o640)
    atomic_write_text(p, "new\n", backup=True)
    assert stat.S_IMODE(p.stat().st_mode) == 0o640
    assert stat.S_IMODE(p.with_name("cal.yaml.bak").stat().st_mode) == 0o640
    assert p.read_text() == "new\n"
    assert [q.name for q in tmp_path.iterdir() if q.name.endswith(".tmp")] == []


def test_a_gait_written_by_the_cli_follows_the_umask(tmp_path):
    out = tmp_path / "trot.yaml"
    res = subprocess.run(["sh", "-c", 'umask 027 && exec "$@"', "sh", sys.executable, "-m",
                          "firmware_tools", "trot", "--event", "sprint", "--out", str(out)],
                         capture_output=True, text=True, cwd=REPO_ROOT, timeout=300)
    assert res.returncode == 0, res.stderr
    assert stat.S_IMODE(out.stat().st_mode) == 0o640


# ---------------------------------------------------------------------- 5. the budget
@pytest.mark.parametrize("optimiser, population, extra", [
    ("ga", 90, []),
    ("cmaes", 8, ["--population", "8"]),
])
def test_a_budget_below_one_generation_is_refused(tmp_path, optimiser, population, extra):
    out = tmp_path / "best.yaml"
    res = ft("optimise", "--event", "sprint", "--optimiser", optimiser, "--budget", "5",
             "--out", str(out), "--log", str(tmp_path / "opt.rrd"), *extra)
    assert res.returncode == 2, (res.stdout, res.stderr)
    one_line_error(res.stderr, "--budget 5", f"population is {population}",
                   f"--budget {population}")
    assert list(tmp_path.iterdir()) == []  # no gait, history, plot or recording


def test_a_budget_of_one_generation_runs_it(tmp_path):
    out = tmp_path / "best.yaml"
    res = ft("optimise", "--event", "sprint", "--optimiser", "ga", "--population", "6",
             "--elite", "1", "--budget", "6", "--workers", "1", "--quiet", "--out", str(out))
    assert res.returncode == 0, res.stderr
    history = (tmp_path / "best.history.csv").read_text().splitlines()
    assert len(history) == 2  # a header and the one generation


# ---------------------------------------------------------------------- 6. the physics
def test_physics_refuses_a_rate_that_is_not_whole_timesteps(capsys, tmp_path):
    log = tmp_path / "p.rrd"
    assert main(["physics", "sprint", "--rate", "400", "--cycles", "1", "--log", str(log)]) == 2
    line = one_line_error(capsys.readouterr().err, "--rate 400", "whole number", "500")
    assert "CAN" not in line and "bus" not in line  # MuJoCo has no bus
    assert not log.exists()


@pytest.mark.parametrize("rate", ["0", "nan", "-5", "inf"])
def test_physics_rejects_a_nonsense_rate_in_one_line(capsys, tmp_path, rate):
    log = tmp_path / "p.rrd"
    assert main(["physics", "sprint", "--rate", rate, "--cycles", "1", "--log", str(log)]) == 2
    one_line_error(capsys.readouterr().err, f"--rate {rate}", "positive")
    assert not log.exists()


def test_physics_runs_at_500_hz(capsys):
    assert main(["physics", "sprint-dynamic", "--rate", "500", "--cycles", "1", "--json"]) == 1
    res = json.loads(capsys.readouterr().out)
    assert res["cycles"] == 1 and not res["fell"]
    assert not res["verdict"]["passed"] and not res["static_ok"]  # the sprint hops


@pytest.mark.parametrize("rate, steps", [(200.0, 5), (500.0, 2), (250.0, 4), (1000.0, 1)])
def test_the_physics_advances_exactly_one_control_period_per_tick(robot, rate, steps):
    from firmware_tools.model.gait import load_gait
    from firmware_tools.physics.bus import PhysicsBus
    from firmware_tools.physics.check import start_state
    from firmware_tools.physics.model import PhysicsModel

    pm = PhysicsModel(robot)
    d, _ = start_state(pm, load_gait(GAITS / "sprint-dynamic.yaml", robot))
    bus = PhysicsBus(pm, d, rate)
    assert bus.steps_per_cycle == steps
    bus.enter_motor_mode()
    q = d.qpos[pm.qpos_adr].copy()
    t = [float(d.time)]
    for _ in range(10):
        bus.cycle(q, 0.0, 20.0, 0.5)
        t.append(float(d.time))
    # 1/rate to 1e-12 s (the sum of whole 1 ms timesteps, exact but for float rounding)
    np.testing.assert_allclose(np.diff(t), 1.0 / rate, rtol=0, atol=1e-12)


@pytest.mark.parametrize("rate", [400.0, 300.0, 1500.0])
def test_the_physics_bus_refuses_a_fractional_period(robot, rate):
    from firmware_tools.model.gait import load_gait
    from firmware_tools.physics.bus import PhysicsBus
    from firmware_tools.physics.check import start_state
    from firmware_tools.physics.model import PhysicsModel
    from firmware_tools.servos.base import RateError

    pm = PhysicsModel(robot)
    d, _ = start_state(pm, load_gait(GAITS / "sprint-dynamic.yaml", robot))
    with pytest.raises(RateError, match="whole number"):
        PhysicsBus(pm, d, rate)


# ----------------------------------------------------------------- 7. rerun's analytics
def _details(env: dict[str, str]) -> dict:
    """The configuration ``rerun analytics config`` reports under ``env`` (the JSON that
    ``rerun analytics details`` explains)."""
    from firmware_tools.recording.rerun import rerun_executable

    exe = rerun_executable()
    res = subprocess.run([exe, "analytics", "config"], env=env, capture_output=True,
                         text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    found = re.search(r"^\{.*?^\}", res.stdout + "\n" + res.stderr, re.S | re.M)
    assert found, res.stdout
    return json.loads(found.group(0))


@pytest.fixture
def user_home(tmp_path):
    """A user's home whose own rerun config has analytics on (as rerun's default)."""
    from firmware_tools.recording.rerun import rerun_executable

    if rerun_executable() is None:
        pytest.skip("no rerun binary")
    home = tmp_path / "home"
    config = home / ".config" / "rerun" / "analytics.json"
    config.parent.mkdir(parents=True)
    config.write_text(json.dumps({
        "analytics_enabled": True, "analytics_id": "user-own-id", "metadata": {},
        "config_file_path": str(config),
        "data_dir_path": str(home / ".local/share/rerun/analytics")}))
    env = {k: v for k, v in os.environ.items()
           if not k.startswith("XDG_") and k not in ("CI", "FORCE_RERUN_ANALYTICS")}
    env["HOME"] = str(home)
    before = (config.read_bytes(), config.stat().st_mtime_ns)
    yield env, config
    assert (config.read_bytes(), config.stat().st_mtime_ns) == before  # untouched
    assert sorted(p.name for p in config.parent.iterdir()) == ["analytics.json"]


def test_rerun_ignores_rerun_analytics_off(user_home):
    env, config = user_home
    got = _details(dict(env, RERUN_ANALYTICS="off"))
    assert got["analytics_enabled"] is True  # why the variable is not the mechanism
    assert got["config_file_path"] == str(config)


def test_our_config_home_makes_rerun_report_analytics_disabled(user_home, tmp_path):
    from firmware_tools.recording.rerun import analytics_off_env

    env, config = user_home
    private = tmp_path / "private"
    got = _details(analytics_off_env(env, home=private))
    assert got["analytics_enabled"] is False
    assert got["config_file_path"] == str(private / "rerun" / "analytics.json")
    assert got["analytics_id"] != "user-own-id"


def test_the_viewer_replay_starts_has_analytics_off(user_home, tmp_path, monkeypatch):
    import firmware_tools.cli.replay as replay

    env, config = user_home
    for k in [k for k in os.environ if k.startswith("XDG_")]:
        monkeypatch.delenv(k)
    cache = tmp_path / "cache"
    monkeypatch.setenv("XDG_CACHE_HOME", str(cache))
    monkeypatch.setenv("HOME", env["HOME"])
    started = {}

    def native_viewer(argv, child_env, path):  # the native viewer, started as a child
        started.update(path=argv[0], argv=argv, env=child_env)
        raise SystemExit(0)
    monkeypatch.setattr(replay, "native_viewer", native_viewer)
    monkeypatch.setenv("DISPLAY", ":0")  # without one, replay says to use --web
    log = tmp_path / "x.rrd"
    log.write_bytes(b"RRF2" + b"\x00" * 8)  # a recording's header (an empty file is refused)
    with pytest.raises(SystemExit):
        main(["replay", str(log)])
    assert started["argv"][-1] == str(log)
    home = Path(started["env"]["XDG_CONFIG_HOME"])
    assert cache in home.parents  # firmware-tools' own cache, not the user's config
    assert str(config.parent.parent) in started["env"]["XDG_CONFIG_DIRS"].split(os.pathsep)
    got = _details(started["env"])
    assert got["analytics_enabled"] is False
    assert Path(got["config_file_path"]).is_relative_to(home)


def test_the_test_session_has_analytics_off():
    from firmware_tools.recording.rerun import analytics_disabled, rerun_executable

    home = os.environ["XDG_CONFIG_HOME"]
    assert analytics_disabled(home)
    assert not Path(home).is_relative_to(Path.home() / ".config")
    if rerun_executable():
        assert _details(dict(os.environ))["analytics_enabled"] is False


def test_a_config_home_already_disabled_is_kept_as_it_is(tmp_path):
    from firmware_tools.recording.rerun import analytics_off_env

    env = analytics_off_env()  # the test session's, disabled by conftest
    assert env["XDG_CONFIG_HOME"] == os.environ["XDG_CONFIG_HOME"]
    assert env.get("XDG_CONFIG_DIRS") == os.environ.get("XDG_CONFIG_DIRS")
