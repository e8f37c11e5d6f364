"""Ctrl-C, SIGTERM, SIGHUP and SIGKILL to the real command line (issue 26, item 3).

Each test starts ``python -m firmware_tools`` in a session of its own (its process group
holds the pool's workers), waits for a moment by reading the command's progress lines
(or, for start-up, for numpy in the process's memory map), sends the signals, and checks
the exit code, that the command ended (a generous bound: a hang detector, not a timing),
that no process of its group is left, that stderr holds no traceback, and that what it
kept is valid. A signal to the group is what a terminal's Ctrl-C does.
"""

from __future__ import annotations

import os
import queue
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from firmware_tools.model.gait import load_gait

REPO_ROOT = Path(__file__).resolve().parents[1]
HANG = 20.0  # s: a command still running this long after its signal is hung


class Cli:
    """One ``firmware-tools`` process, its output read line by line as it comes."""

    def __init__(self, args: list[str], cwd: Path) -> None:
        env = dict(os.environ, PYTHONPATH=str(REPO_ROOT), CI="1")
        self.proc = subprocess.Popen([sys.executable, "-m", "firmware_tools", *args],
                                     cwd=cwd, env=env, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True,
                                     start_new_session=True)
        self.out: list[str] = []
        self.err: list[str] = []
        self.lines: queue.Queue[str | None] = queue.Queue()
        self.readers = [threading.Thread(target=self._read, args=(s, keep), daemon=True)
                        for s, keep in ((self.proc.stdout, self.out),
                                        (self.proc.stderr, self.err))]
        for t in self.readers:
            t.start()

    def _read(self, stream: object, keep: list[str]) -> None:
        for line in stream:  # type: ignore[attr-defined]
            keep.append(line)
            self.lines.put(line)
        self.lines.put(None)

    def wait_for(self, text: str, timeout: float = 120.0) -> None:
        """Until a line holding ``text`` (stdout or stderr) is printed."""
        end = time.monotonic() + timeout
        ended = 0
        while True:
            try:
                line = self.lines.get(timeout=max(0.01, end - time.monotonic()))
            except queue.Empty:
                pytest.fail(f"no {text!r} within {timeout} s:\n{''.join(self.err)[-2000:]}")
            if line is None:
                ended += 1
                if ended == 2:
                    pytest.fail(f"ended before {text!r}: {self.proc.wait()}\n"
                                f"{''.join(self.out)[-1000:]}\n{''.join(self.err)[-2000:]}")
            elif text in line:
                return

    def send(self, sig: signal.Signals, group: bool = False) -> None:
        """``sig`` to the command (a pid not waited for stays ours, even once ended), or
        with ``group`` to its process group, as a terminal does."""
        if group:
            try:
                os.killpg(self.proc.pid, sig)
            except ProcessLookupError:  # the group is gone: the command had ended
                pass
        else:
            os.kill(self.proc.pid, sig)

    def finish(self) -> tuple[int, str, str]:
        """The exit code (negative: killed by that signal), stdout, stderr; fails on a
        hang or on a process of the group left behind."""
        try:
            code = self.proc.wait(timeout=HANG)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()
            pytest.fail(f"still running {HANG} s on:\n{''.join(self.err)[-3000:]}")
        for t in self.readers:  # the pipes close when the last process holding them ends
            t.join(HANG)
        assert not any(t.is_alive() for t in self.readers), "a child holds the output open"
        end = time.monotonic() + HANG  # a process may take a moment to end after its parent
        while (left := group_members(self.proc.pid)) and time.monotonic() < end:
            time.sleep(0.05)
        assert not left, f"left running: {left}"
        out, err = "".join(self.out), "".join(self.err)
        assert "Traceback" not in err and "Exception ignored" not in err, err
        return code, out, err


@pytest.fixture
def spawn():
    """``spawn(args, cwd)``: a :class:`Cli`; whatever a failed test left running is killed."""
    started: list[Cli] = []

    def start(args: list[str], cwd: Path) -> Cli:
        started.append(Cli(args, cwd))
        return started[-1]

    yield start
    for cli in started:
        if cli.proc.poll() is None or group_members(cli.proc.pid):
            try:
                os.killpg(cli.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            cli.proc.wait()


def group_members(pgid: int) -> list[str]:
    """The live processes (not zombies) of process group ``pgid``, from /proc."""
    found = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            stat = Path(f"/proc/{d}/stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()
        if int(fields[2]) == pgid and fields[0] != "Z":
            found.append(f"{d} {stat[:stat.rindex(')') + 1]}")
    return found


def press(cli: Cli, signals: list[str | float]) -> None:
    """Send the signals: a name to the process (``-NAME``: to its group), a number waits
    that many seconds between two."""
    for s in signals:
        if isinstance(s, float):
            time.sleep(s)
        else:
            cli.send(getattr(signal, s.lstrip("-")), group=s.startswith("-"))


def check_kept(path: Path, during: str, signal_name: str) -> None:
    gait = load_gait(path)
    prov = gait.provenance or {}
    assert prov.get("interrupted") is True, prov
    stopped = prov["stopped"]
    assert stopped["during"] == during and stopped["signal"] == signal_name
    assert stopped["generation"] >= 1 and stopped["evaluations"] >= 1
    assert path.with_suffix(".history.csv").exists()


PHYSICS = ["optimise", "--event", "sprint", "--out", "o/best.yaml", "--fitness", "physics",
           "--workers", "2", "--population", "10", "--budget", "2000", "--physics-cycles", "1"]


@pytest.mark.parametrize(("signals", "code"), [
    (["-SIGINT"], 130),
    (["-SIGINT", 0.3, "-SIGINT"], 130),
    (["SIGTERM"], 130),
    (["SIGHUP"], 130),
    (["SIGKILL"], -signal.SIGKILL),
])
def test_optimise_physics_on_two_processes(spawn, tmp_path, signals, code):
    """Once: the best so far written, marked interrupted, the pool shut, 130; twice: at
    once, 130; SIGTERM and SIGHUP as Ctrl-C; SIGKILL: the workers die with it."""
    cli = spawn(PHYSICS, tmp_path)
    cli.wait_for("generation 2/")
    press(cli, signals)
    got, _, err = cli.finish()
    assert got == code, err
    best = tmp_path / "o" / "best.yaml"
    if len(signals) == 1 and code == 130:
        assert "written to o/best.yaml" in err.strip().splitlines()[-1]
        check_kept(best, "the search", signals[0].lstrip("-"))
    elif best.exists():  # twice: kept if the first had the time to write it
        check_kept(best, "the search", "SIGINT")


@pytest.mark.parametrize("signals", [["-SIGINT"], ["-SIGINT", 0.2, "-SIGINT"]])
def test_optimise_robust_during_its_recheck(spawn, tmp_path, signals):
    cli = spawn(["optimise", "--event", "sprint", "--out", "o/best.yaml", "--fitness", "robust",
               "--robots", "2", "--workers", "2", "--population", "10", "--budget", "10",
               "--physics-cycles", "1", "--recheck", "2"], tmp_path)
    cli.wait_for("re-check: 8/")
    press(cli, signals)
    code, _, err = cli.finish()
    assert code == 130, err
    best = tmp_path / "o" / "best.yaml"
    if len(signals) == 1 or best.exists():
        check_kept(best, "the re-check", "SIGINT")
        assert "robustness" not in (load_gait(best).evaluation or {})


@pytest.mark.parametrize("signals", [["-SIGINT"], ["-SIGINT", 0.2, "-SIGINT"]])
def test_robustness(spawn, tmp_path, signals):
    cli = spawn(["robustness", "sprint-dynamic", "--cycles", "2", "--random", "8", "--tiny", "2",
               "--long", "4", "--workers", "2"], tmp_path)
    cli.wait_for("runs")
    press(cli, signals)
    code, out, err = cli.finish()
    assert code == 130 and out == "", err


def test_robustness_on_a_local_dask_cluster(spawn, tmp_path):
    """Ctrl-C twice 0.2 s apart: the cluster's workers print no traceback and are gone."""
    pytest.importorskip("distributed")
    cli = spawn(["robustness", "sprint-dynamic", "--cycles", "2", "--random", "8", "--tiny", "2",
                 "--long", "4", "--workers", "2", "--cluster", "local"], tmp_path)
    cli.wait_for("runs")
    press(cli, ["-SIGINT", 0.2, "-SIGINT"])
    code, out, err = cli.finish()
    assert code == 130 and out == "", err
    # (an exit at once can leave multiprocessing's resource tracker a warning to print
    # about the cluster's semaphores: it cleans them up)
    assert "firmware-tools" in err.strip().splitlines()[1], err


def _numpy_mapped(pid: int) -> bool:
    try:
        return "numpy" in Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return False


@pytest.mark.parametrize("signals", [["-SIGINT"], ["-SIGINT", 0.1, "-SIGINT"], ["SIGTERM"]])
def test_start_up(spawn, tmp_path, signals):
    """A signal while the command's modules are imported (numpy is: ``main`` runs): the
    command does not start, exit 130, one line."""
    cli = spawn(PHYSICS, tmp_path)
    end = time.monotonic() + 60
    while not _numpy_mapped(cli.proc.pid):  # polling the process's memory map
        assert cli.proc.poll() is None and time.monotonic() < end, "".join(cli.err)
        time.sleep(0.002)
    press(cli, signals)
    code, _, err = cli.finish()
    assert code == 130, err
    assert len(err.strip().splitlines()) == 1 and "interrupted" in err, err
    assert not (tmp_path / "o").exists()


# ------------------------------------------------------------------ run, virtual bus


@pytest.fixture(scope="module")
def robot_folder(tmp_path_factory):
    """A robot folder, calibrated on the emulated robot, with the sprint installed."""
    root = tmp_path_factory.mktemp("signals")
    env = dict(os.environ, PYTHONPATH=str(REPO_ROOT), CI="1")
    for args, cwd in ((["init", "bot"], root), (["calibrate", "--bus", "virtual"], root / "bot"),
                      (["upload", "sprint-dynamic", "--force"], root / "bot")):
        res = subprocess.run([sys.executable, "-m", "firmware_tools", *args], cwd=cwd, env=env,
                             capture_output=True, text=True, timeout=300)
        assert res.returncode == 0, res.stderr
    return root / "bot"


RUN = ["run", "sprint-dynamic", "--bus", "virtual", "--cycles", "30"]


@pytest.mark.parametrize(("signals", "outcomes"), [
    # the first Ctrl-C is the controlled stop: exit 0
    (["-SIGINT"], {(0, "controlled stop (Ctrl-C)")}),
    # a second, before that stop is done, the safe stop (3); after it, nothing changes
    (["-SIGINT", "wait", "-SIGINT"], {(3, "safe stop: second Ctrl-C"),
                                      (0, "controlled stop (Ctrl-C)")}),
    (["SIGTERM"], {(3, "safe stop: SIGTERM")}),
    (["SIGHUP"], {(3, "safe stop: SIGHUP")}),
])
def test_run_on_the_virtual_bus(spawn, robot_folder, signals, outcomes):
    """``run``'s exit code is its table's (docs/RUNTIME.md) whatever comes."""
    cli = spawn(RUN, robot_folder)
    cli.wait_for("running 'sprint-dynamic'")
    for s in signals:
        if s == "wait":
            cli.wait_for("stopping at the next point")
        else:
            press(cli, [s])
    code, out, err = cli.finish()
    assert any(code == c and why in out for c, why in outcomes), out + err


def test_run_ctrl_c_after_its_controlled_stop(spawn, robot_folder):
    """More Ctrl-C once the run has stopped (the summary printed): still exit 0."""
    cli = spawn(RUN, robot_folder)
    cli.wait_for("running 'sprint-dynamic'")
    cli.send(signal.SIGINT, group=True)
    cli.wait_for("controlled stop (Ctrl-C)")
    press(cli, ["-SIGINT", 0.05, "-SIGINT"])
    code, out, err = cli.finish()
    assert code == 0, out + err
