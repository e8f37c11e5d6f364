"""The transport factory: which protocol speaks to a robot's servos, chosen by its description.

A protocol is one module with a :class:`~firmware_tools.servos.protocol.ServoProtocol`
subclass and one row of :data:`PROTOCOLS` (name -> ``module:Class``, imported on
first use). The robot description names it in ``servos.protocol`` (default ``mit``), or
per channel (``servos.channels.NAME.protocol``) or per joint (a third element of its
``servos.joints`` entry): a mixed robot's bus speaks each joint's protocol, each family
encoded with its own actuator ranges (``actuator.families``).
"""

from __future__ import annotations

import importlib
from typing import Any

from firmware_tools.io.errors import FileFormatError
from firmware_tools.model.hardware import ServoMap
from firmware_tools.model.robot import RobotDescription
from firmware_tools.servos.base import RateError
from firmware_tools.servos.load import bus_load, rate_problem
from firmware_tools.servos.protocol import ServoProtocol

#: Protocol name -> "module:Class".
PROTOCOLS: dict[str, str] = {
    "mit": "firmware_tools.servos.mit:MitProtocol",
    "cybergear": "firmware_tools.servos.cybergear:CyberGearProtocol",  # and RobStride
}


def protocol_class(name: str, robot: RobotDescription | None = None,
                   field: str = "servos.protocol") -> type[ServoProtocol]:
    """The protocol class registered as ``name``; a one-line error naming the field
    (``field``: where the robot description chose it) if none."""
    if name not in PROTOCOLS:
        known = ", ".join(sorted(PROTOCOLS))
        raise FileFormatError(robot.source if robot else None, field,
                              f"unknown protocol {name!r} (known: {known})")
    module, _, cls = PROTOCOLS[name].partition(":")
    return getattr(importlib.import_module(module), cls)


def build_protocols(servo_map: ServoMap, actuator: Any, robot: RobotDescription | None = None
                    ) -> dict[str, ServoProtocol]:
    """One protocol object per protocol the map's joints speak (name -> protocol), each
    built for its family's actuator ranges and the master id; an unknown name or ids a
    protocol cannot carry are one-line errors naming the field."""
    out: dict[str, ServoProtocol] = {}
    for name in servo_map.protocols:
        first = next(j for j in range(len(servo_map.joints)) if servo_map.protocol_of(j) == name)
        cls = protocol_class(name, robot, servo_map.protocol_field(first))
        id_problem = getattr(cls, "id_problem", None)  # narrower ids than CAN's
        if id_problem is not None and (why := id_problem(servo_map)):
            raise FileFormatError(robot.source if robot else None, "servos", why)
        ranges = actuator.ranges_for(name) if hasattr(actuator, "ranges_for") else actuator.ranges
        out[name] = cls(ranges, servo_map.master_id)
    return out


def protocols_for(robot: RobotDescription) -> dict[str, ServoProtocol]:
    """The robot's protocols (name -> protocol), each for its family's actuator ranges."""
    return build_protocols(robot.servo_map, robot.actuator, robot)


def protocol_for(robot: RobotDescription) -> ServoProtocol:
    """The protocol of a one-protocol robot (of the first joint on a mixed robot: use
    :func:`protocols_for` there), built for its actuator ranges and master id."""
    return next(iter(protocols_for(robot).values()))


def joint_bits(servo_map: ServoMap, protocols: dict[str, ServoProtocol]) -> list[int]:
    """Worst-case bits of one command and its reply, per joint, in its own protocol."""
    return [protocols[servo_map.protocol_of(j)].bits_per_servo()
            for j in range(len(servo_map.joints))]


def check_rate(robot: RobotDescription, rate: float) -> None:
    """Refuse (:class:`RateError`) a rate the robot's CAN channels cannot carry, before
    opening anything: each channel's load from the frames its own joints use."""
    problem = rate_problem(bus_load(robot.servo_map,
                                    joint_bits(robot.servo_map, protocols_for(robot))), rate)
    if problem:
        raise RateError(problem)


def open_can(robot: RobotDescription, interface: str | None = None,
             channels: dict[str, Any] | None = None, trace: Any = None) -> Any:
    """The robot's servos on its CAN channels: a
    :class:`~firmware_tools.servos.canbus.ServoBus` speaking each joint's protocol."""
    from firmware_tools.servos.canbus import ServoBus

    return ServoBus.open(robot.servo_map, robot.actuator, interface=interface, channels=channels,
                         trace=trace, protocols=protocols_for(robot))
