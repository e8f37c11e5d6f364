"""Every CAN failure the tool can meet is one line with the fix, on every command that opens
the bus (issue 15): `servos`, `run` and `calibrate --verify` through the real ``main()``,
with the failure injected where python-can raises it (``can.Bus`` itself, or a bus whose
send / receive fails, or that hears nothing but error frames, or nothing at all).

No hardware: ``can.Bus`` is replaced by the injected failure; nothing binds a socket.
"""

from __future__ import annotations

import errno
import sys
from pathlib import Path

import can
import numpy as np
import pytest

from firmware_tools.calibration.file import random_mounting
from firmware_tools.cli import main
from firmware_tools.io.paths import packaged
from firmware_tools.runtime.summary import EXIT_PREFLIGHT
from firmware_tools.servos.errors import describe_error_frame, explain

EXIT_USER_ERROR = 2
GAIT = str(packaged("trot-sprint.yaml"))


@pytest.fixture
def cal(tmp_path, robot) -> Path:
    path = tmp_path / "C.yaml"
    random_mounting(np.random.default_rng(3), robot).save(path)
    return path


@pytest.fixture(autouse=True)
def _a_gait_that_passes_the_gate(monkeypatch, tmp_path, robot):
    """`run FILE` applies upload's robustness gate: the runs here play a gait whose stored
    report passes it (tests/test_upload.py's), so nothing but the bus is said."""
    from tests.test_upload import with_report

    monkeypatch.setattr(sys.modules[__name__], "GAIT", str(with_report(tmp_path, robot)))


@pytest.fixture(autouse=True)
def _calibrate_without_a_terminal(monkeypatch):
    """`calibrate` on a real bus asks for a terminal before opening it; the tests have none."""
    import firmware_tools.cli.calibrate as calibrate_cli

    monkeypatch.setattr(calibrate_cli, "require_terminal", lambda *a, **k: None)


def commands(cal: Path) -> dict[str, list[str]]:
    return {
        "servos": ["servos", "--interface", "socketcan"],
        "run": ["run", GAIT, "--calibration", str(cal), "--cycles", "1", "--interface",
                "socketcan", "--yes"],
        "calibrate": ["calibrate", "--verify", str(cal), "--interface", "socketcan", "--yes"],
    }


def one_line(capsys, argv: list[str], code: int) -> str:
    """Run ``main(argv)``; the exit code is ``code`` and stderr is one line, no traceback."""
    got = main(argv)
    out, err = capsys.readouterr()
    assert got == code, (got, out, err)
    assert "Traceback" not in out + err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


def raising(exc: BaseException):
    def bus(*args, **kwargs):
        raise exc
    return bus


# --------------------------------------------------------------- opening the bus

OPEN_FAILURES = [
    # (what python-can raises, words of the line: what is wrong, then the fix)
    pytest.param(OSError(errno.EAFNOSUPPORT, "Address family not supported by protocol"),
                 ["no SocketCAN", "[Errno 97]", "sudo modprobe can_raw", "--interface"],
                 id="EAFNOSUPPORT"),
    pytest.param(OSError(errno.ENODEV, "No such device"),
                 ["no network interface 'can0'", "ip link show",
                  "sudo ip link set can0 up type can bitrate 1000000", "--channel can0="],
                 id="ENODEV"),
    pytest.param(OSError(errno.ENETDOWN, "Network is down"),
                 ["'can0' is down", "sudo ip link set can0 up type can bitrate 1000000"],
                 id="ENETDOWN"),
    pytest.param(OSError(errno.EPERM, "Operation not permitted"),
                 ["permission denied", "[Errno 1]", "dialout", "udev"], id="EPERM"),
    pytest.param(OSError(errno.EACCES, "Permission denied"),
                 ["permission denied", "[Errno 13]", "sudo usermod -aG dialout"], id="EACCES"),
    pytest.param(can.CanInterfaceNotImplementedError(
                 "Cannot import module can.interfaces.socketcan for CAN interface 'socketcan': "
                 "No module named 'fcntl'"),
                 ["'socketcan' is not installed or cannot load", "No module named 'fcntl'",
                  "choose another --interface"], id="interface-not-installed"),
    pytest.param(can.CanInitializationError("Bus error: the CAN controller is in bus-off state"),
                 ["went bus-off", "bitrate", "restart-ms 100"], id="bus-off"),
    pytest.param(can.CanOperationError("Failed to transmit: No buffer space available",
                                       error_code=errno.ENOBUFS),
                 ["transmit queue is full", "power", "termination", "ip -details -statistics"],
                 id="ENOBUFS"),
]


@pytest.mark.parametrize("command", ["servos", "run", "calibrate"])
@pytest.mark.parametrize(("exc", "words"), OPEN_FAILURES)
def test_a_failure_opening_the_bus_is_one_line_with_the_fix(monkeypatch, capsys, cal, command,
                                                             exc, words):
    monkeypatch.setattr(can, "Bus", raising(exc))
    line = one_line(capsys, commands(cal)[command], EXIT_USER_ERROR)
    assert line.startswith(f"firmware-tools {command}: error: cannot open CAN channel 'can0'")
    for w in words:
        assert w in line, (w, line)


def test_no_interface_configured_says_how_to_choose_one(monkeypatch, capsys, cal):
    """What python-can says with no interface anywhere (issue 15: `Unknown interface type
    "None"`), from python-can's own configuration code (not injected)."""
    from can import util

    for var in ("CAN_INTERFACE", "CAN_CHANNEL", "CAN_BITRATE", "CAN_CONFIG"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setattr(util, "CONFIG_FILES", [])  # the user's own config files unread
    for argv in (["servos"], ["calibrate", "--verify", str(cal), "--yes"],
                 ["run", GAIT, "--calibration", str(cal), "--cycles", "1", "--yes"]):
        line = one_line(capsys, argv, EXIT_USER_ERROR)
        assert "no python-can interface chosen: give --interface (socketcan (Linux)" in line
        assert "'interface:' under servos.channels.can0" in line and "$CAN_INTERFACE" in line


def test_an_unknown_interface_name_lists_the_known_ones(capsys, cal):
    """python-can's own refusal (not injected): `--interface nosuch`."""
    for argv in (["servos", "--interface", "nosuch"],
                 ["run", GAIT, "--calibration", str(cal), "--interface", "nosuch", "--yes"]):
        line = one_line(capsys, argv, EXIT_USER_ERROR)
        assert "python-can has no interface 'nosuch': use one of socketcan (Linux), slcan" in line


def test_the_adapter_channel_is_named_beside_the_robot_channel(monkeypatch, capsys):
    monkeypatch.setattr(can, "Bus", raising(OSError(errno.ENODEV, "No such device")))
    line = one_line(capsys, ["servos", "--interface", "socketcan", "--channel", "can0=can7"],
                    EXIT_USER_ERROR)
    assert "CAN channel 'can0' (adapter channel 'can7')" in line
    assert "sudo ip link set can7 up type can bitrate 1000000" in line


def test_python_cans_own_log_lines_do_not_add_to_the_one_line(monkeypatch, capsys):
    """python-can logs the failure it is about to raise (SocketCAN's "Could not access
    SocketCAN device can0"); with no logging set up that would be a second stderr line."""
    import logging

    def bus(*args, **kwargs):
        logging.getLogger("can.socketcan").error("Could not access SocketCAN device can0 "
                                                 "([Errno 19] No such device)")
        raise OSError(errno.ENODEV, "No such device")
    monkeypatch.setattr(can, "Bus", bus)
    line = one_line(capsys, ["servos", "--interface", "socketcan"], EXIT_USER_ERROR)
    assert "no network interface 'can0'" in line


def test_a_serial_adapter_that_is_not_there(monkeypatch, capsys):
    monkeypatch.setattr(can, "Bus", raising(can.CanInitializationError(
        "could not open port /dev/ttyACM0: [Errno 2] No such file or directory")))
    line = one_line(capsys, ["servos", "--interface", "slcan", "--channel",
                             "can0=/dev/ttyACM0"], EXIT_USER_ERROR)
    assert "no device '/dev/ttyACM0'" in line and "ls /dev/ttyACM*" in line


# --------------------------------------------------------------- a bus that opens

class FakeBus(can.BusABC):
    """A python-can bus that opens, then fails (``send_error``, ``recv_error``), hears only
    ``frames`` (then nothing), or hears nothing at all."""

    def __init__(self, channel=None, send_error=None, recv_error=None, frames=(), **kwargs):
        self.channel = channel
        self.channel_info = f"fake {channel}"
        self.send_error, self.recv_error = send_error, recv_error
        self.frames = list(frames)
        self.sent = 0
        super().__init__(channel=channel)

    def send(self, msg, timeout=None):
        if self.send_error is not None:
            raise self.send_error
        self.sent += 1

    def _recv_internal(self, timeout):
        if self.recv_error is not None and self.sent:
            raise self.recv_error
        return (self.frames.pop(0) if self.frames else None), False


def fake(**behaviour):
    def bus(channel=None, interface=None, bitrate=None, **kwargs):
        return FakeBus(channel, **behaviour)
    return bus


SEND_FAILURES = [
    pytest.param({"send_error": can.CanOperationError(
                  "Failed to transmit: No buffer space available", error_code=errno.ENOBUFS)},
                 ["error on CAN channel 'can0': the transmit queue is full: no node "
                  "acknowledges the frames", "120 Ω termination", "ip -details -statistics "
                  "link show can0"], id="ENOBUFS"),
    pytest.param({"send_error": can.CanOperationError("Transmit buffer full")},
                 ["transmit queue is full"], id="buffer-full"),
    pytest.param({"send_error": can.CanTimeoutError("Transmit timeout")},
                 ["transmit queue is full: no node acknowledges"], id="send-timeout"),
    pytest.param({"send_error": can.CanOperationError("Failed to transmit: Network is down",
                                                      error_code=errno.ENETDOWN)},
                 ["'can0' is down", "sudo ip link set can0 up type can bitrate 1000000"],
                 id="ENETDOWN"),
    pytest.param({"send_error": can.CanOperationError(
                  "Bus error: the CAN controller is in bus-off state")},
                 ["went bus-off", "a bitrate other than the servos'"], id="bus-off"),
    pytest.param({"send_error": can.CanOperationError("The CAN controller is error passive")},
                 ["error-passive", "servos.channels.can0.bitrate"], id="error-passive"),
    pytest.param({"recv_error": can.CanOperationError("Failed to receive: Network is down",
                                                      error_code=errno.ENETDOWN)},
                 ["'can0' is down"], id="recv-ENETDOWN"),
]


@pytest.mark.parametrize(("behaviour", "words"), SEND_FAILURES)
def test_a_bus_that_fails_in_use_is_one_line_with_the_fix(monkeypatch, capsys, cal, behaviour,
                                                          words):
    monkeypatch.setattr(can, "Bus", fake(**behaviour))
    argv = commands(cal)
    for command in ("servos", "calibrate"):
        line = one_line(capsys, argv[command], EXIT_USER_ERROR)
        assert line.startswith(f"firmware-tools {command}: error: error on CAN channel 'can0'")
        for w in words:
            assert w in line, (w, line)
    # run: the pre-flight refuses (nothing moved), its stop line carries the same fix
    assert main(argv["run"]) == EXIT_PREFLIGHT
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    stop = next(ln for ln in out.splitlines() if ln.startswith("run of"))
    assert "pre-flight failed: cannot read the servos: CanOperationError: error on CAN " \
           "channel 'can0'" in stop
    for w in words:
        assert w in stop, (w, stop)


def test_no_replies_come_with_the_checklist(monkeypatch, capsys, cal):
    monkeypatch.setattr(can, "Bus", fake())
    argv = commands(cal)
    for command in ("servos", "calibrate"):
        assert main(argv[command]) == 1
        out, err = capsys.readouterr()
        assert "Traceback" not in out + err
        (line,) = [ln for ln in out.splitlines() if ln.startswith("no reply from")]
        assert line.startswith("no reply from: FL q1 (id 1 on can0), FL q2 (id 2 on can0)")
        for w in ("nothing on can0 answers", "servos' power", "CAN_H/CAN_L", "120 Ω",
                  "bitrate 1000000 is the servos'", "ids are set as in servos.joints",
                  "candump can0"):
            assert w in line, (w, line)
    assert main(argv["run"]) == EXIT_PREFLIGHT
    out, _ = capsys.readouterr()
    stop = next(ln for ln in out.splitlines() if ln.startswith("run of"))
    assert "pre-flight failed: no reply from FL q1" in stop and "nothing on can0 answers" in stop


def _error_frame(cls: int, status: int = 0) -> can.Message:
    data = bytearray(8)
    data[1] = status
    return can.Message(arbitration_id=cls, data=bytes(data), is_error_frame=True,
                       is_extended_id=True)


def test_error_frames_point_at_the_bitrate(monkeypatch, capsys, cal):
    """A bitrate mismatch: the servos never answer and the controller reports bus errors
    (SocketCAN error frames: protocol violations, then error-passive, then bus-off)."""
    frames = [_error_frame(0x008), _error_frame(0x004, 0x20), _error_frame(0x040)]
    monkeypatch.setattr(can, "Bus", lambda channel=None, **kw: FakeBus(channel,
                                                                       frames=list(frames)))
    assert main(commands(cal)["servos"]) == 1
    out, err = capsys.readouterr()
    (line,) = [ln for ln in out.splitlines() if ln.startswith("no reply from")]
    assert "error frames on can0 (protocol error, TX error-passive, bus-off)" in line
    assert "the servos' bitrate probably differs from 1000000 bit/s" in line
    assert "Traceback" not in out + err


def test_only_the_silent_servos_are_checked_when_the_others_answer(robot):
    from firmware_tools.servos.errors import no_reply_checklist

    heard = np.ones(12, dtype=int)
    heard[4] = 0
    text = no_reply_checklist(robot.servo_map, [4], heard, {})
    assert text.startswith("the others on can0 answer: check these servos' power and "
                           "connectors") and "CAN id is set as in servos.joints" in text


def test_error_frames_are_named_by_their_class():
    assert describe_error_frame(_error_frame(0x040)) == "bus-off"
    assert describe_error_frame(_error_frame(0x020)) == "no ACK"
    assert describe_error_frame(_error_frame(0x004, 0x10)) == "RX error-passive"
    assert describe_error_frame(_error_frame(0x004, 0x08)) == "TX error-warning"


def test_a_file_error_is_not_taken_for_a_bus_error():
    """Only the bus's errnos are explained as bus failures; anything else keeps its text."""
    from firmware_tools.servos.errors import is_bus_error

    line = explain(OSError(errno.ENOSPC, "No space left on device"), "can0")
    assert "No space left on device" in line and "transmit" not in line
    for exc in (FileNotFoundError(errno.ENOENT, "No such file"), PermissionError(
            errno.EACCES, "Permission denied"), BrokenPipeError(errno.EPIPE, "Broken pipe")):
        assert not is_bus_error(exc)  # a file's error inside a bus session keeps its own
    assert is_bus_error(OSError(errno.ENOBUFS, "No buffer space available"))
    assert is_bus_error(can.CanOperationError("Failed to transmit", errno.EACCES))


def test_a_bare_oserror_from_a_bus_in_use_is_explained(monkeypatch, capsys):
    """hil/faults-style adapters raise OSError(ENOBUFS) themselves: explained as well."""
    monkeypatch.setattr(can, "Bus", fake(send_error=OSError(errno.ENOBUFS,
                                                             "No buffer space available")))
    line = one_line(capsys, ["servos", "--interface", "socketcan"], EXIT_USER_ERROR)
    assert "error on CAN channel 'can0': the transmit queue is full" in line
