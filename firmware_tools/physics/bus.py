"""Servos that are a MuJoCo simulation: the :class:`~firmware_tools.physics.plant.Plant`
behind the ``Servos`` interface, so the Python runtime can drive it. Each cycle applies
the 12 commands and steps the physics exactly one control period (a rate whose period
is not a whole number of timesteps is refused).

The reply to a command is the joint state when it arrives (as a servo answers at
once), then the physics runs the period under it. Raw servo angles are model
angles here (the simulated robot is mounted as the model says).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np

from firmware_tools.physics.model import PhysicsModel
from firmware_tools.physics.plant import Plant, steps_per_period
from firmware_tools.servos.base import BusCounters, CycleResult, Servos

__all__ = ["PhysicsBus", "steps_per_period"]


class PhysicsBus(Servos):
    def __init__(self, pm: PhysicsModel, data: object, rate: float,
                 after_step: Callable[[], None] | None = None, kp_scale: float = 1.0,
                 kd_scale: float = 1.0, latency: int = 0, **plant_options: object) -> None:
        """``kp_scale`` / ``kd_scale``: the servos' real gains against the commanded ones;
        ``latency``: ticks of command latency on top of the servo's own; ``plant_options``
        go to :class:`~firmware_tools.physics.plant.Plant` (reply latency, encoder noise,
        its seed, a per-step observer)."""
        self.plant = Plant(pm, data, rate, kp_scale=kp_scale, kd_scale=kd_scale,
                           latency=latency, **plant_options)
        self.pm = pm
        self.d = data
        self.robot = pm.robot
        self.map = pm.robot.servo_map
        self.actuator = pm.robot.actuator
        self.counters = BusCounters()
        self.timeout = 0.0
        self.steps_per_cycle = self.plant.steps_per_cycle
        self.after_step = after_step
        self._reply = self._state()

    @property
    def motor_mode(self) -> np.ndarray:
        return self.plant.motor_mode

    @property
    def ticks(self) -> int:
        return self.plant.ticks

    def check_rate(self, rate: float) -> None:
        """The physics steps whole timesteps: a period must be a whole number of them."""
        steps_per_period(rate, float(self.pm.model.opt.timestep))

    def _state(self) -> CycleResult:
        q, v, tau = self.plant.reply()
        return CycleResult(q, v, tau, [], 0.0)

    def send(self, position: Iterable[float], velocity: Iterable[float] | float = 0.0,
             kp: Iterable[float] | float = 0.0, kd: Iterable[float] | float = 0.0,
             torque: Iterable[float] | float = 0.0) -> None:
        """Apply the 12 commands and run the physics one control period under them."""
        cols = [np.broadcast_to(np.asarray(v, dtype=float), (12,)).copy() for v in
                (position, velocity, kp, kd, torque)]
        self._reply = self._state()
        self.plant.command(*cols)
        self.plant.advance()
        if self.after_step is not None:
            self.after_step()
        self.counters.sent += 12
        self.counters.received += 12

    def collect(self, deadline: float | None = None) -> CycleResult:
        """The replies to the last :meth:`send` (the joint state as it arrived)."""
        return self._reply

    def read_positions(self) -> CycleResult:
        return self.cycle(self.plant.reply()[0], 0.0, 0.0, 0.0)

    def _mode(self, joints: Iterable[int], on: bool) -> CycleResult:
        self.plant.set_mode(list(joints), on)
        return self._state()

    def enter_motor_mode(self, joints: Iterable[int] = range(12)) -> CycleResult:
        return self._mode(joints, True)

    def exit_motor_mode(self, joints: Iterable[int] = range(12)) -> CycleResult:
        return self._mode(joints, False)

    def close(self) -> None:
        pass
