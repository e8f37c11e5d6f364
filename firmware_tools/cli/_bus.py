"""Options and set-up shared by the commands that talk to the servos.

``--bus virtual`` starts the emulated robot (``hil/``) in-process, with a hidden
mounting from ``--emulator-truth FILE`` or ``--emulator-seed N``; ``--bus can``
(the default) opens real adapters through python-can's configuration.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from firmware_tools.calibration.file import Calibration, load_calibration, random_mounting
from firmware_tools.io.errors import UserError
from firmware_tools.model.robot import RobotDescription
from firmware_tools.servos.canbus import CanTrace, ServoBus
from firmware_tools.servos.errors import explain, is_bus_error
from firmware_tools.servos.factory import open_can

# python-can logs what it is about to raise (e.g. "Could not access SocketCAN device") and
# warns at import about optional modules; with no handler, Python prints those on stderr
# beside the tool's own one-line explanation of the same failure. A null handler on its
# logger keeps them out (a user who configures logging still gets them).
logging.getLogger("can").addHandler(logging.NullHandler())


def add_bus_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("servo bus")
    g.add_argument("--bus", choices=("can", "virtual"), default="can",
                   help="can: real adapters via python-can (default); virtual: the emulated "
                   "robot in-process")
    g.add_argument("--interface", help="python-can interface for every channel (socketcan, "
                   "pcan, slcan, gs_usb, ...; default: robot description, then python-can's "
                   "config file / $CAN_INTERFACE)")
    g.add_argument("--channel", action="append", default=[], metavar="NAME=CHANNEL",
                   help="adapter channel of a robot channel, e.g. can0=can1 (repeatable; "
                   "default: the robot description's channel:, then $CAN_CHANNEL (or "
                   "python-can's config file) for a one-channel robot, then the name)")
    g.add_argument("--can-log", metavar="FILE",
                   help="record every frame, both directions (.log candump, .asc, .blf, .csv)")
    g.add_argument("--emulator-truth", metavar="FILE",
                   help="virtual bus: the emulated robot's hidden mounting (calibration shape)")
    g.add_argument("--emulator-seed", type=_seed, default=1,
                   help="virtual bus: seed of a random hidden mounting (default 1)")


def real_bus(args: argparse.Namespace) -> bool:
    """Whether the command drives a real robot: anything but ``--bus virtual`` (the
    emulated robot in this process). ``run``, ``calibrate`` and ``servos jog`` ask for a
    typed ``yes`` there (:mod:`firmware_tools.cli._confirm`)."""
    return args.bus != "virtual"


def describe_bus(args: argparse.Namespace) -> str:
    """The bus as the arming shows it: the interface and any channel overrides."""
    chans = f", channels {' '.join(args.channel)}" if args.channel else ""
    return (f"bus can, interface {args.interface or 'from the robot description / python-can'}"
            f"{chans}")


def add_yes_option(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--yes", action="store_true",
                   help=f"on a real bus, {what} without the typed `yes` (needed when stdin is "
                   "not a terminal); --bus virtual never asks")


def _seed(text: str) -> int:
    """A random seed as numpy takes it: an integer >= 0 (argparse reports anything else)."""
    value = int(text)
    if value < 0:
        raise ValueError(text)
    return value


_seed.__name__ = "non-negative integer"  # what argparse's one-line error calls it


@dataclass
class BusSession:
    bus: ServoBus
    emulator: Any | None  # hil.emulator.EmulatedRobot on the virtual bus
    trace: CanTrace | None


def emulator_mounting(args: argparse.Namespace, robot: RobotDescription) -> Calibration:
    if args.emulator_truth:
        return load_calibration(args.emulator_truth)
    return random_mounting(np.random.default_rng(args.emulator_seed), robot)


def _channel_overrides(values: list[str]) -> dict[str, str]:
    out = {}
    for v in values:
        name, sep, chan = v.partition("=")
        if not sep or not name or not chan:
            raise UserError(f"--channel must look like NAME=CHANNEL, got {v!r}")
        out[name] = chan
    return out


@contextlib.contextmanager
def open_bus(args: argparse.Namespace, robot: RobotDescription,
             emulator_options: dict[str, Any] | None = None) -> Iterator[BusSession]:
    """The servo bus (and, on ``--bus virtual``, the emulated robot); always closed after,
    with the CAN trace flushed, whatever happens inside.

    A CAN failure escaping the session (a send or receive error while a command talks to
    the servos) becomes one line saying what it means and the fix
    (:mod:`firmware_tools.servos.errors`), never a traceback."""
    emulator = None
    trace = None
    bus = None
    try:
        overrides = _channel_overrides(args.channel)
        unknown = set(overrides) - set(robot.servo_map.channels)
        if unknown:
            raise UserError(f"--channel names unknown robot channel(s): {', '.join(unknown)}")
        if args.bus == "virtual":
            from hil.emulator import EmulatedRobot

            emulator = EmulatedRobot(robot.servo_map, robot.actuator,
                                     emulator_mounting(args, robot),
                                     **(emulator_options or {})).start()
            overrides = emulator.bus_channels()
            interface = "virtual"
        else:
            interface = args.interface
        if args.can_log:
            trace = CanTrace(args.can_log)
        bus = open_can(robot, interface=interface, channels=overrides, trace=trace)
        yield BusSession(bus, emulator, trace)
    except Exception as exc:
        if not is_bus_error(exc):
            raise
        if getattr(exc, "explained", False):
            raise UserError(str(exc)) from None
        channel = getattr(exc, "robot_channel", None) or next(iter(robot.servo_map.channels))
        raise UserError(explain(exc, channel, bitrate=robot.servo_map.channels[channel].bitrate)
                        ) from None
    finally:
        if bus is not None:
            bus.close()
        if trace is not None:
            trace.close()
        if emulator is not None:
            emulator.stop()
