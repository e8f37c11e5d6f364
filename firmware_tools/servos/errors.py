"""What a CAN failure means and what to do about it, in one line (docs/HARDWARE.md §9).

python-can reports the same few failures in many shapes: an ``OSError`` with an errno from
the SocketCAN socket, a ``CanOperationError`` carrying the errno as ``error_code``, a
``CanInterfaceNotImplementedError`` for an interface that is unknown or not installed, a
``CanInitializationError`` from a vendor library, or error frames on the bus. Each maps
here to one line that names the robot channel (and the adapter channel behind it), says
what is wrong and what to do: the command line prints it without a traceback.
"""

from __future__ import annotations

import errno
import re
from collections.abc import Iterable, Mapping
from typing import Any

import can

from firmware_tools.model.hardware import ServoMap

#: Interfaces python-can knows, in the order the guide recommends them.
SUGGESTED = "socketcan (Linux), slcan, pcan, gs_usb"

#: What each interface needs besides python-can (its "not installed" fix).
NEEDS = {
    "slcan": "pyserial (pip install pyserial)",
    "serial": "pyserial (pip install pyserial)",
    "gs_usb": "pyusb and libusb (pip install \"python-can[gs_usb]\"; on Windows bind the "
              "device to WinUSB with Zadig)",
    "pcan": "PEAK's PCAN-Basic library (on Linux the kernel driver works as socketcan)",
    "kvaser": "Kvaser's CANlib",
    "vector": "Vector's XL driver library",
    "ixxat": "IXXAT's VCI driver",
}

# errno values python-can passes on (OSError.errno or CanError.error_code).
_DOWN = {errno.ENETDOWN}
_NO_DEVICE = {errno.ENODEV, errno.ENXIO, errno.ENOENT}
_PERMISSION = {errno.EPERM, errno.EACCES}
_NO_FAMILY = {errno.EAFNOSUPPORT, errno.EPROTONOSUPPORT}
_QUEUE_FULL = {errno.ENOBUFS}
#: errnos of a bare OSError that can only mean the bus failed (not a file: no ENOENT,
#: EACCES or EPERM here; python-can wraps its send and receive errors in CanError anyway).
BUS_ERRNOS = _DOWN | _NO_FAMILY | _QUEUE_FULL | {errno.ENODEV, errno.ENXIO, errno.ENETUNREACH}

_BUS_OFF = re.compile(r"bus[- _]?off|BUSOFF", re.IGNORECASE)
_PASSIVE = re.compile(r"error[- _]?passive|BUSHEAVY|BUS_HEAVY|bus heavy|error warning|BUSLIGHT",
                      re.IGNORECASE)


def error_number(exc: BaseException) -> int | None:
    """The errno behind ``exc`` (its own, its ``error_code`` or its cause's), or None."""
    seen = 0
    while exc is not None and seen < 5:
        code = getattr(exc, "errno", None)
        if code is None and isinstance(exc, can.CanError):
            code = exc.error_code
        if isinstance(code, int) and code > 0:
            return code
        match = re.search(r"\[Errno (\d+)\]", str(exc))
        if match:
            return int(match.group(1))
        exc = exc.__cause__ or exc.__context__
        seen += 1
    return None


def _ip_up(adapter: str, bitrate: int) -> str:
    return f"`sudo ip link set {adapter} up type can bitrate {bitrate}`"


def _where(name: str, adapter: Any) -> str:
    """``can0`` or ``can0 (adapter channel vcan3)``."""
    if adapter is None or str(adapter) == name:
        return f"CAN channel {name!r}"
    return f"CAN channel {name!r} (adapter channel {adapter!r})"


def _bitrate_fix(name: str, adapter: str, bitrate: int) -> str:
    return (f"almost always a bitrate other than the servos' (servos.channels.{name}.bitrate "
            f"{bitrate}: it must be the servos' own) or a missing 120 Ω termination; restart "
            f"the controller: `sudo ip link set {adapter} down`, then "
            f"{_ip_up(adapter, bitrate)[:-1]} restart-ms 100`")


def explain(exc: BaseException, name: str, adapter: Any = None, interface: Any = None,
            bitrate: int = 1_000_000, opening: bool = False) -> str:
    """One line: what ``exc`` (raised opening or using robot channel ``name``) means, and
    the fix. ``adapter``: the adapter channel; ``interface``: python-can's interface."""
    where = _where(name, adapter)
    dev = str(adapter if adapter is not None else name)
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    verb = "cannot open" if opening else "error on"
    code = error_number(exc)
    iface = f"python-can interface {interface!r}" if interface else "python-can"
    if isinstance(exc, can.CanInterfaceNotImplementedError) or isinstance(
            exc, (NotImplementedError, ImportError)):
        if re.search(r'Unknown interface type "None"|interface.*None', text) or (
                interface is None and "Unknown interface" in text):
            return (f"{verb} {where}: no python-can interface chosen: give --interface "
                    f"({SUGGESTED}; docs/HARDWARE.md §1), 'interface:' under "
                    f"servos.channels.{name} in the robot description, or $CAN_INTERFACE; "
                    "--bus virtual runs without hardware")
        if "Unknown interface" in text or "not supported" in text:
            return (f"{verb} {where}: python-can has no interface {interface!r}: use one of "
                    f"{SUGGESTED} (python-can's interface names; docs/HARDWARE.md §1)")
        return _not_installed(verb, where, iface, interface, text)
    if re.search(r"library not found|not installed|cannot load|could not be loaded|"
                 r"No module named", text, re.IGNORECASE):
        return _not_installed(verb, where, iface, interface, text)
    return _by_errno(exc, code, text, verb, where, dev, name, interface, bitrate)


def _not_installed(verb: str, where: str, iface: str, interface: Any, text: str) -> str:
    need = NEEDS.get(str(interface), "the adapter's driver library")
    return (f"{verb} {where}: {iface} is not installed or cannot load ({text}): install "
            f"{need}, or choose another --interface ({SUGGESTED})")


def _by_errno(exc: BaseException, code: int | None, text: str, verb: str, where: str,
              dev: str, name: str, interface: Any, bitrate: int) -> str:
    if code in _NO_FAMILY:
        return (f"{verb} {where}: this system has no SocketCAN ([Errno {code}] address family "
                "not supported: a container, WSL or a kernel without CAN): load it with `sudo "
                "modprobe can_raw` (and the adapter's driver), or use an adapter through another "
                f"--interface (slcan, pcan, gs_usb); --bus virtual runs without hardware")
    if code in _DOWN:
        return (f"{verb} {where}: the network interface {dev!r} is down: bring it up at the "
                f"servos' bitrate: {_ip_up(dev, bitrate)} (docs/HARDWARE.md §1)")
    if code in _NO_DEVICE:
        if interface in ("slcan", "serial", "robotell", "seeedstudio") or dev.startswith(
                ("/dev/", "COM")):
            return (f"{verb} {where}: no device {dev!r}: plug the adapter in and find its name "
                    "(`ls /dev/ttyACM* /dev/ttyUSB*`; COMn on Windows), then give it as "
                    f"'channel:' under servos.channels.{name} or --channel {name}=DEVICE")
        return (f"{verb} {where}: no network interface {dev!r} ([Errno {code}] no such device): "
                "plug the adapter in, find its name with `ip link show`, then "
                f"{_ip_up(dev, bitrate)}, or map the robot channel with --channel {name}=NAME")
    if code in _PERMISSION:
        return (f"{verb} {where}: permission denied ([Errno {code}]): for a serial adapter "
                "join the dialout group (`sudo usermod -aG dialout $USER`, then log in "
                "again); for a USB adapter (gs_usb, pcan) add a udev rule for it; `ip link` "
                "itself needs sudo (docs/HARDWARE.md §1)")
    if code in _QUEUE_FULL or "Transmit buffer full" in text or isinstance(
            exc, can.CanTimeoutError):  # a send that timed out: nobody took the frame
        return (f"{verb} {where}: the transmit queue is full: no node acknowledges the frames "
                "(servos without power or not connected, no 120 Ω termination, or a bitrate "
                f"other than the servos' {bitrate} bit/s): check the wiring and power, and "
                f"`ip -details -statistics link show {dev}` (state, bitrate, error counters)")
    if _BUS_OFF.search(text):
        return (f"{verb} {where}: the controller went bus-off (too many errors): "
                + _bitrate_fix(name, dev, bitrate))
    if _PASSIVE.search(text):
        return (f"{verb} {where}: the controller is error-passive (many errors): "
                + _bitrate_fix(name, dev, bitrate))
    if isinstance(exc, ValueError) and "channel" in text.lower():
        return (f"{verb} {where}: {text}: give the adapter channel as 'channel:' under "
                f"servos.channels.{name} or --channel {name}=CHANNEL")
    return (f"{verb} {where}: {text}: check the adapter and python-can's configuration "
            f"(--interface, 'interface:'/'channel:' under servos.channels.{name}; "
            "docs/HARDWARE.md §1)")


def explain_open_error(exc: BaseException, name: str, kwargs: Mapping[str, Any]) -> str:
    """The line for a failure of ``can.Bus(**kwargs)`` opening robot channel ``name``."""
    interface = kwargs.get("interface")
    if interface is None:
        try:
            interface = can.util.load_config(config=dict(kwargs)).get("interface")
        except Exception:  # noqa: BLE001 - the config is what failed: say so from exc
            interface = None
    return explain(exc, name, kwargs.get("channel"), interface,
                   int(kwargs.get("bitrate") or 1_000_000), opening=True)


def is_bus_error(exc: BaseException) -> bool:
    """An exception from the CAN bus (not a file or a closed stdout)."""
    if isinstance(exc, can.CanError):
        return True
    return (isinstance(exc, OSError) and not isinstance(exc, BrokenPipeError)
            and error_number(exc) in BUS_ERRNOS)


# -------------------------------------------------------------------- error frames

# SocketCAN error classes (linux/can/error.h), in the error frame's identifier.
_ERR_CLASSES = ((0x040, "bus-off"), (0x020, "no ACK"), (0x008, "protocol error"),
                (0x080, "bus error"), (0x001, "TX timeout"), (0x010, "transceiver error"),
                (0x002, "lost arbitration"), (0x100, "controller restarted"))
# data[1] of a controller-problem frame (class 0x004)
_CTRL = ((0x20, "TX error-passive"), (0x10, "RX error-passive"), (0x08, "TX error-warning"),
         (0x04, "RX error-warning"), (0x02, "TX overflow"), (0x01, "RX overflow"))


def describe_error_frame(msg: can.Message) -> str:
    """What a SocketCAN error frame says (bus-off, error-passive, no ACK, ...)."""
    cls = msg.arbitration_id & 0x1FFFFFFF
    names = [n for bit, n in _ERR_CLASSES if cls & bit]
    data = bytes(msg.data)
    if cls & 0x004:
        status = data[1] if len(data) > 1 else 0
        names += [n for bit, n in _CTRL if status & bit] or ["controller problem"]
    return ", ".join(names) or "error frame"


def error_frame_hint(name: str, bitrate: int, errors: Iterable[str]) -> str:
    """What error frames seen on a channel suggest."""
    seen = ", ".join(dict.fromkeys(e for line in errors for e in line.split(", ")))
    return (f"error frames on {name} ({seen}): the servos' bitrate probably differs from "
            f"{bitrate} bit/s (servos.channels.{name}.bitrate, `ip link ... bitrate`), or the "
            "bus lacks its 120 Ω termination")


def no_reply_checklist(servo_map: ServoMap, never: list[int], heard_from: Any,
                       bus_errors: Mapping[str, list[str]]) -> str:
    """What to check for servos never heard from: per channel, a silent channel (power,
    wiring, termination, bitrate) or single servos (their power, connector and id)."""
    parts = []
    for name, ch in servo_map.channels.items():
        on = servo_map.joints_on(name)
        silent = [j for j in never if j in on]
        if not silent:
            continue
        if bus_errors.get(name):
            parts.append(error_frame_hint(name, ch.bitrate, bus_errors[name]))
        elif all(heard_from[j] == 0 for j in on):
            parts.append(f"nothing on {name} answers: check the servos' power, CAN_H/CAN_L "
                         f"and ground to the adapter, 120 Ω at both ends of the bus (60 Ω "
                         f"between CAN_H and CAN_L, power off), that {name}'s bitrate "
                         f"{ch.bitrate} is the servos', and that the ids are set as in "
                         f"servos.joints (`candump {name}` shows what is on the bus)")
        else:
            parts.append(f"the others on {name} answer: check these servos' power and "
                         "connectors, and that each one's CAN id is set as in servos.joints "
                         "(docs/HARDWARE.md §3)")
    return "; ".join(parts)
