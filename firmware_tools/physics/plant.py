"""The simulated robot's servos and body, one control period at a time: the plant.

Both drivers of the physics go through this one class, so they apply the same servo
law, latency and stepping by construction:

- :class:`~firmware_tools.physics.bus.PhysicsBus` adapts it to the ``Servos``
  interface, so the whole Python runtime (engine, supervisor, recorder) can drive it
  (the reference physics check);
- the fast evaluator drives it directly, with the gait engine compiled.

One tick is :meth:`Plant.command` (the 12 commands as sent; they act after
``latency`` ticks) then :meth:`Plant.advance` (exactly one control period of
physics). :meth:`Plant.reply` is what the servos answer to a command: the joint
state when the command arrives, before the period runs.
"""

from __future__ import annotations

import math

import numpy as np

from firmware_tools.physics.model import PhysicsModel
from firmware_tools.servos.base import RateError


def steps_per_period(rate: float, timestep: float) -> int:
    """MuJoCo timesteps in one control period at ``rate`` Hz; :class:`RateError` unless the
    period is a whole number of them.

    The physics can only advance whole timesteps: rounding the count (as before) ran 2 ms
    of physics per 2.5 ms tick at 400 Hz, so the servo references moved 25 % too fast in
    simulated time. A usable rate is ``1 / (n * timestep)`` for a whole ``n``.
    """
    good = ", ".join(f"{1 / (n * timestep):g}" for n in (1, 2, 4, 5, 10))
    if not (math.isfinite(rate) and rate > 0):
        raise RateError(f"--rate {rate:g}: the control rate must be a positive number of Hz; "
                        f"use e.g. {good} Hz")
    steps = 1.0 / (rate * timestep)
    n = round(steps)
    if n < 1 or abs(steps - n) > 1e-9 * max(1.0, steps):
        raise RateError(f"--rate {rate:g} Hz: the physics steps {timestep * 1000:g} ms at a "
                        f"time and a control period must be a whole number of steps "
                        f"({steps:.3g} here); use e.g. {good} Hz")
    return n


class Plant:
    """The MuJoCo robot under the servos' law.

    ``kp_scale`` / ``kd_scale``: the servos' real gains against the commanded ones;
    ``latency``: ticks between a command's send and the servo acting on it.
    """

    def __init__(self, pm: PhysicsModel, data: object, rate: float, kp_scale: float = 1.0,
                 kd_scale: float = 1.0, latency: int = 0) -> None:
        self.pm = pm
        self.mj = pm.mujoco
        self.model = pm.model
        self.d = data
        self.steps_per_cycle = steps_per_period(rate, float(pm.model.opt.timestep))
        self.motor_mode = np.zeros(12, dtype=bool)
        self.kp_scale, self.kd_scale, self.latency = kp_scale, kd_scale, latency
        self.ticks = 0
        self._last_gains = (np.zeros(12), np.zeros(12))
        self._queue: list[list[np.ndarray]] = []  # commands on their way (latency)

    def state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint positions, velocities and the servos' torques now (copies, (12,) each)."""
        pm, d = self.pm, self.d
        q = d.qpos[pm.qpos_adr].copy()
        v = d.qvel[pm.dof_adr].copy()
        tau = d.actuator_force[pm.act_p] + d.actuator_force[pm.act_v]
        return q, v, tau

    def reply(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What the servos answer to a command sent now (the joint state as it arrives)."""
        return self.state()

    def set_mode(self, joints: list[int], on: bool) -> None:
        """Enter (``on``) or leave motor mode; a servo out of motor mode applies no torque."""
        self.motor_mode[joints] = on

    def _gains(self, kp: np.ndarray, kd: np.ndarray) -> None:
        m, pm = self.model, self.pm
        kp = np.where(self.motor_mode, kp, 0.0)
        kd = np.where(self.motor_mode, kd, 0.0)
        m.actuator_gainprm[pm.act_p, 0] = kp
        m.actuator_biasprm[pm.act_p, 1] = -kp
        m.actuator_gainprm[pm.act_v, 0] = kd
        m.actuator_biasprm[pm.act_v, 2] = -kd

    def command(self, position: np.ndarray, velocity: np.ndarray, kp: np.ndarray,
                kd: np.ndarray) -> None:
        """The 12 commands as sent this tick ((12,) arrays); they act ``latency`` ticks on."""
        cols = [position, velocity, kp, kd]
        pm, d = self.pm, self.d
        if self.latency:
            self._queue.append(cols)
            if len(self._queue) <= self.latency:  # nothing has arrived yet: run as before
                cols = [d.ctrl[pm.act_p].copy(), d.ctrl[pm.act_v].copy(),
                        self._last_gains[0], self._last_gains[1]]
            else:
                cols = self._queue.pop(0)
        self._last_gains = (cols[2], cols[3])
        self._gains(cols[2] * self.kp_scale, cols[3] * self.kd_scale)
        d.ctrl[pm.act_p] = cols[0]
        d.ctrl[pm.act_v] = cols[1]

    def advance(self) -> None:
        """Run exactly one control period of physics under the commands in force."""
        step, m, d = self.mj.mj_step, self.model, self.d
        for _ in range(self.steps_per_cycle):
            step(m, d)
        self.ticks += 1
