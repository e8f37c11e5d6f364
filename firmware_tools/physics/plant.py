"""The simulated robot's servos and body, one control period at a time: the plant.

Both drivers of the physics go through this one class, so they apply the same servo
law, latency and stepping by construction:

- :class:`~firmware_tools.physics.bus.PhysicsBus` adapts it to the ``Servos``
  interface, so the whole Python runtime (engine, supervisor, recorder) can drive it
  (the reference physics check);
- the fast evaluator drives it directly, with the gait engine compiled.

One tick is :meth:`Plant.command` (the 12 commands as sent; they act after the
command latency) then :meth:`Plant.advance` (exactly one control period of
physics). :meth:`Plant.reply` is what the servos answer to a command: the joint
state when the command arrives (or ``reply_latency`` ticks older), before the period
runs, its position with the encoder's noise.

The servo (the robot description's ``actuator:`` physical figures, through
:attr:`PhysicsModel.servo <firmware_tools.physics.model.PhysicsModel.servo>`): the MIT
law ``tau = kp (q* - q) + kd (dq* - dq) + tau_ff`` as one MuJoCo actuator per joint, its force
range set before every MuJoCo step from the joint's speed by the DC motor's
torque-speed line (stall torque at rest, none at the no-load speed) and capped by one
torque limit for the whole law; reflected inertia, Coulomb and viscous friction are
the joints' armature, frictionloss and damping (physics/model.py).
"""

from __future__ import annotations

import math
from collections import deque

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
    ``latency``: ticks of command latency on top of the servo's own ``command_latency``
    (a perturbation's); ``reply_latency``: ticks of reply latency (how old the reply's
    joint state is) on top of the servo's own; ``encoder_noise``: std of the reported
    position (rad; default the servo's), drawn from a numpy Generator seeded ``seed``
    once per tick, so a run is deterministic however often :meth:`reply` is called
    within a tick; ``observer``: a callable run after every MuJoCo step (the
    feasibility figures watch each step).
    """

    def __init__(self, pm: PhysicsModel, data: object, rate: float, kp_scale: float = 1.0,
                 kd_scale: float = 1.0, latency: int = 0, *, reply_latency: int = 0,
                 encoder_noise: float | None = None, seed: int = 0,
                 observer: object = None) -> None:
        self.pm = pm
        self.mj = pm.mujoco
        self.model = pm.model
        self.d = data
        self.servo = pm.servo
        self.steps_per_cycle = steps_per_period(rate, float(pm.model.opt.timestep))
        self.motor_mode = np.zeros(12, dtype=bool)
        self.kp_scale, self.kd_scale = kp_scale, kd_scale
        self.latency = int(latency) + int(self.servo.command_latency)
        self.reply_latency = int(reply_latency) + int(self.servo.reply_latency)
        self.encoder_noise = float(self.servo.encoder_noise if encoder_noise is None
                                   else encoder_noise)
        self.rng = np.random.default_rng(seed)
        self.observer = observer
        self.ticks = 0
        self._last = [np.zeros(12) for _ in range(5)]
        self._queue: list[list[np.ndarray]] = []  # commands on their way (latency)
        self._noise_tick = -1
        self._noise = np.zeros(12)
        # Joint states of the last ticks, newest last, for a late reply.
        self._history: deque = deque(maxlen=self.reply_latency + 1)
        if self.reply_latency:
            self._history.append(self.state())

    def state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint positions, velocities and the servos' torques now (copies, (12,) each);
        the true state, without encoder noise or reply latency."""
        pm, d = self.pm, self.d
        q = d.qpos[pm.qpos_adr].copy()
        v = d.qvel[pm.dof_adr].copy()
        tau = d.actuator_force[pm.act].copy()
        return q, v, tau

    def _noise_now(self) -> np.ndarray:
        if self.encoder_noise <= 0.0:
            return self._noise
        if self._noise_tick != self.ticks:
            self._noise = self.rng.normal(0.0, self.encoder_noise, 12)
            self._noise_tick = self.ticks
        return self._noise

    def reply(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What the servos answer to a command sent now: the joint state as it arrives
        (``reply_latency`` ticks old), its position with this tick's encoder noise."""
        if self.reply_latency:
            q, v, tau = (a.copy() for a in self._history[0])
        else:
            q, v, tau = self.state()
        if self.encoder_noise > 0.0:
            q = q + self._noise_now()
        return q, v, tau

    def set_mode(self, joints: list[int], on: bool) -> None:
        """Enter (``on``) or leave motor mode; a servo out of motor mode applies no torque."""
        self.motor_mode[joints] = on

    def command(self, position: np.ndarray, velocity: np.ndarray, kp: np.ndarray,
                kd: np.ndarray, torque: np.ndarray | None = None) -> None:
        """The 12 commands as sent this tick ((12,) arrays; ``torque`` the law's
        feed-forward, zero when None); they act ``latency`` ticks on."""
        cols = [np.asarray(c, dtype=float) for c in (position, velocity, kp, kd)]
        cols.append(np.zeros(12) if torque is None else np.asarray(torque, dtype=float))
        if self.latency:
            self._queue.append(cols)
            if len(self._queue) <= self.latency:  # nothing has arrived yet: run as before
                cols = self._last
            else:
                cols = self._queue.pop(0)
        self._last = cols
        self._apply(*cols)

    def _apply(self, position: np.ndarray, velocity: np.ndarray, kp: np.ndarray,
               kd: np.ndarray, torque: np.ndarray) -> None:
        """The law in force: ctrl = kp q* + kd dq* + tau_ff, bias = -kp q - kd dq (real
        gains); a servo out of motor mode applies nothing."""
        pm, m, d = self.pm, self.model, self.d
        kp = np.where(self.motor_mode, kp * self.kp_scale, 0.0)
        kd = np.where(self.motor_mode, kd * self.kd_scale, 0.0)
        m.actuator_biasprm[pm.act, 1] = -kp
        m.actuator_biasprm[pm.act, 2] = -kd
        d.ctrl[pm.act] = kp * position + kd * velocity + np.where(self.motor_mode, torque, 0.0)

    def _limit_torque(self) -> None:
        """The torque-speed line at the joints' speed now, as the actuators' force range."""
        lo, hi = self.servo.available_torque(self.d.qvel[self.pm.dof_adr])
        fr = self.model.actuator_forcerange
        fr[self.pm.act, 0] = lo
        fr[self.pm.act, 1] = hi

    def advance(self) -> None:
        """Run exactly one control period of physics under the commands in force."""
        self.run_steps(self.steps_per_cycle)
        self.end_period()

    def run_steps(self, n: int) -> None:
        """``n`` MuJoCo steps, each under the torque-speed line at its start speed and
        watched by the observer (the compiled tick hands its leftover steps here)."""
        step, m, d = self.mj.mj_step, self.model, self.d
        obs = self.observer
        for _ in range(n):
            self._limit_torque()
            step(m, d)
            if obs is not None:
                obs()

    def end_period(self) -> None:
        """A period's end: the tick counted, the joint state kept for a late reply."""
        self.ticks += 1
        if self.reply_latency:
            self._history.append(self.state())
