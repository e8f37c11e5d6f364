"""A MuJoCo model generated from the robot description (MJCF, built in code).

The body is a box carrying ``m_body`` at O; each leg hangs from its hip mount
``M_L`` with the leg frame's yaw ``ψ_L``: joint 1 turns about z, joints 2 and 3
about the leg's y axis (so that ``z = -l2 sin q2 - l3 sin(q2+q3)``, SPEC §2), with
the joint limits; each motor is a point mass ``m_motor`` at its joint, and each
link carries its own mass (the ``links:`` section, default none) at its centre; the
foot is a sphere of radius ``r_e`` with ground friction. Each joint is one servo
(the ``actuator:`` section's physical figures): one MuJoCo ``general`` actuator for
the whole MIT law, whose force range the plant (physics/plant.py) sets every
timestep from the torque-speed line, the reflected inertia as joint armature,
Coulomb friction as frictionloss, viscous friction as damping. Contacts are stiff
enough that the feet sag under a millimetre standing still (tested). The body
floats free on a plane.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from firmware_tools import JOINTS, LEGS
from firmware_tools.model.hardware import ActuatorModel
from firmware_tools.model.robot import LinkMass, RobotDescription

TIMESTEP = 0.001  # s
FRICTION = 1.0
MOTOR_RADIUS = 0.008  # m: the motor masses' spheres (for an inertia; no collisions)
LINK_RADIUS = 0.006  # m: the links' rods (for their inertia about their own axis)
#: Foot-floor contact: a stiffer constraint than MuJoCo's default 0.02 s time constant, as
#: the MuJoCo Menagerie's Dynamixel robots use (robotis_op3, low_cost_robot_arm: 0.004 s,
#: critically damped), with MuJoCo's default impedance. Standing still on four feet the
#: feet sag 0.03 mm (0.49 mm with the default; tests/test_servo_model.py bounds it to
#: 1 mm). The time constant is at least twice either timestep the check uses (1 ms and
#: 0.5 ms), so MuJoCo does not stretch it and the contact is the same at both (the
#: convergence check).
SOLREF = (0.004, 1.0)
SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)


def _f(v: float) -> str:
    return repr(float(v))


def _v(*vals: float) -> str:
    return " ".join(_f(v) for v in vals)


def physical_servo(robot: RobotDescription, torque_scale: float = 1.0,
                   armature_scale: float = 1.0, joint_friction_scale: float = 1.0
                   ) -> ActuatorModel:
    """The actuator model the physics applies: the description's, with a perturbation's
    torque limit, reflected inertia and joint friction (Coulomb and viscous) scales."""
    a = robot.actuator
    return dataclasses.replace(a, torque_limit=a.torque_limit * torque_scale,
                               armature=a.armature * armature_scale,
                               friction=a.friction * joint_friction_scale,
                               damping=a.damping * joint_friction_scale)


def _inertial(m_motor: float, link: LinkMass, length: float, tip: float = 0.0) -> str:
    """One leg body's inertial: the motor's sphere at the joint, the link's rod (mass at
    ``link.com`` along x) and a tip mass (the foot, at ``length``), combined."""
    parts = [(m_motor, 0.0, 0.4 * m_motor * MOTOR_RADIUS**2, 0.4 * m_motor * MOTOR_RADIUS**2)]
    if link.mass > 0:
        parts.append((link.mass, link.com, 0.5 * link.mass * LINK_RADIUS**2,
                      link.mass * length**2 / 12))
    if tip > 0:
        parts.append((tip, length, 0.0, 0.0))
    mass = sum(p[0] for p in parts)
    x = sum(p[0] * p[1] for p in parts) / mass
    ixx = sum(p[2] for p in parts)
    iyy = sum(p[3] + p[0] * (p[1] - x) ** 2 for p in parts)
    ixx = max(ixx, 1e-9)
    return f'<inertial pos="{_f(x)} 0 0" mass="{_f(mass)}" diaginertia="{_v(ixx, iyy, iyy)}"/>'


def mjcf(robot: RobotDescription, kp: float | None = None, kd: float | None = None,
         friction: float = FRICTION, timestep: float = TIMESTEP,
         cog: tuple[float, float, float] = (0.0, 0.0, 0.0), torque_scale: float = 1.0,
         armature_scale: float = 1.0, joint_friction_scale: float = 1.0) -> str:
    """The MJCF text of ``robot`` (kp / kd default to the actuator model's running gains).

    ``cog`` offsets the body's centre of mass from O (m), ``torque_scale`` scales the
    servos' torque limit, ``armature_scale`` their reflected inertia and
    ``joint_friction_scale`` their joint friction: perturbations of a plausible robot
    (physics/perturb.py)."""
    kp = robot.actuator.run_kp if kp is None else kp
    kd = robot.actuator.run_kd if kd is None else kd
    servo = physical_servo(robot, torque_scale, armature_scale, joint_friction_scale)
    lim = servo.torque_limit
    links = robot.links
    half = (robot.r1, robot.r2, 0.015)
    box_inertia = [robot.m_body / 3 * (half[1] ** 2 + half[2] ** 2),
                   robot.m_body / 3 * (half[0] ** 2 + half[2] ** 2),
                   robot.m_body / 3 * (half[0] ** 2 + half[1] ** 2)]
    legs_xml = []
    acts = []
    hip = _inertial(robot.m_motor, links.coxa, robot.l1)
    coxa = _inertial(robot.m_motor, links.femur, robot.l2)
    knee = _inertial(robot.m_motor, links.tibia, robot.l3, tip=links.foot.mass)
    contact = f'solref="{_v(*SOLREF)}" solimp="{_v(*SOLIMP)}"'
    for i, leg in enumerate(LEGS):
        m = robot.mounts[i]
        yaw = robot.yaws[i]
        quat = _v(math.cos(yaw / 2), 0, 0, math.sin(yaw / 2))
        lo, hi = robot.q_min, robot.q_max
        names = [f"{leg}_{j}" for j in JOINTS]
        legs_xml.append(f'''
      <body name="{leg}_hip" pos="{_v(m[0], m[1], m[2])}" quat="{quat}">
        {hip}
        <joint name="{names[0]}" type="hinge" axis="0 0 1" range="{_v(lo[0], hi[0])}"/>
        <geom type="capsule" fromto="0 0 0 {_f(robot.l1)} 0 0" size="0.006" mass="0"
              contype="0" conaffinity="0" rgba="0.5 0.5 0.8 1"/>
        <body name="{leg}_coxa" pos="{_f(robot.l1)} 0 0">
          {coxa}
          <joint name="{names[1]}" type="hinge" axis="0 1 0" range="{_v(lo[1], hi[1])}"/>
          <geom type="capsule" fromto="0 0 0 {_f(robot.l2)} 0 0" size="0.006" mass="0"
                contype="0" conaffinity="0" rgba="0.5 0.8 0.5 1"/>
          <body name="{leg}_knee" pos="{_f(robot.l2)} 0 0">
            {knee}
            <joint name="{names[2]}" type="hinge" axis="0 1 0" range="{_v(lo[2], hi[2])}"/>
            <geom type="capsule" fromto="0 0 0 {_f(robot.l3)} 0 0" size="0.005" mass="0"
                  contype="0" conaffinity="0" rgba="0.8 0.5 0.5 1"/>
            <geom name="{leg}_foot" type="sphere" pos="{_f(robot.l3)} 0 0"
                  size="{_f(robot.r_e)}" mass="0" friction="{_f(friction)} 0.005 0.0001"
                  condim="3" {contact} rgba="0.2 0.2 0.2 1"/>
            <site name="{leg}_foot" pos="{_f(robot.l3)} 0 0" size="0.002"/>
          </body>
        </body>
      </body>''')
        # One actuator per joint for the whole MIT law: force = ctrl - kp q - kd dq with
        # ctrl = kp q* + kd dq* (the plant writes the gains into biasprm), so implicitfast
        # keeps the kd term implicit; forcerange is the torque-speed line, set each step.
        for name in names:
            acts.append(f'    <general name="{name}" joint="{name}" gainprm="1" '
                        f'biastype="affine" biasprm="0 {_f(-kp)} {_f(-kd)}" '
                        f'forcerange="{_v(-lim, lim)}" forcelimited="true" '
                        f'ctrllimited="false"/>')
    joint_default = (f'<joint damping="{_f(servo.damping)}" armature="{_f(servo.armature)}" '
                     f'frictionloss="{_f(servo.friction)}"/>')
    return f'''<mujoco model="firmware_tools {robot.name}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{_f(timestep)}" integrator="implicitfast" gravity="0 0 -9.81"
          cone="elliptic" impratio="100"/>
  <default>{joint_default}</default>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1" friction="{_f(friction)} 0.005 0.0001"
          {contact} rgba="0.8 0.8 0.8 1"/>
    <body name="torso" pos="0 0 0.3">
      <freejoint name="root"/>
      <inertial pos="{_v(*cog)}" mass="{_f(robot.m_body)}" diaginertia="{_v(*box_inertia)}"/>
      <geom name="torso" type="box" size="{_v(*half)}" mass="0" rgba="0.3 0.3 0.7 1"/>
      <site name="imu" pos="0 0 0" size="0.005"/>{''.join(legs_xml)}
    </body>
  </worldbody>
  <actuator>
{chr(10).join(acts)}
  </actuator>
</mujoco>
'''


_SERVO_OPTIONS = ("torque_scale", "armature_scale", "joint_friction_scale")


class PhysicsModel:
    """The compiled model, the physical servo it applies, and the indices the physics
    check needs."""

    def __init__(self, robot: RobotDescription, **kwargs: float) -> None:
        import mujoco

        self.mujoco = mujoco
        self.robot = robot
        self.xml = mjcf(robot, **kwargs)
        #: The servo figures the plant applies (the description's, perturbed).
        self.servo = physical_servo(robot, **{k: v for k, v in kwargs.items()
                                              if k in _SERVO_OPTIONS})
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        names = [f"{leg}_{j}" for leg in LEGS for j in JOINTS]
        self.qpos_adr = np.array([self.model.joint(n).qposadr[0] for n in names])
        self.dof_adr = np.array([self.model.joint(n).dofadr[0] for n in names])
        #: One actuator per joint (the whole MIT law), in the order FL q1 ... RR q3.
        self.act = np.array([self.model.actuator(n).id for n in names])
        self.act_p = self.act  # (the former position actuators' name; no velocity ones now)
        self.foot_sites = np.array([self.model.site(f"{leg}_foot").id for leg in LEGS])
        self.foot_geoms = np.array([self.model.geom(f"{leg}_foot").id for leg in LEGS])
        self.floor = self.model.geom("floor").id
        self.torso = self.model.body("torso").id

    def data(self):  # noqa: ANN201 - mujoco.MjData
        return self.mujoco.MjData(self.model)

    def feet_in_body(self, q: np.ndarray) -> np.ndarray:
        """Foot positions in the body (robot) frame for joints (4, 3): for the FK test."""
        d = self.data()
        d.qpos[:3] = 0.0
        d.qpos[3:7] = (1.0, 0.0, 0.0, 0.0)
        d.qpos[self.qpos_adr] = np.asarray(q, dtype=float).reshape(12)
        self.mujoco.mj_kinematics(self.model, d)
        return d.site_xpos[self.foot_sites].copy()
