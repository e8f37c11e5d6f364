# The default robot of SPEC §1. SI units; angles in radians.
# Every command takes --robot FILE for another one. Gait tables record this
# description's geometry fingerprint, calibrations its servo map's and geometry's
# (see `firmware-tools robot`; docs/DECISIONS.md "Fingerprints").
format: firmware-tools/robot@1
name: default
geometry:
  l1: 0.040        # coxa (m)
  l2: 0.080        # femur
  l3: 0.100        # tibia
  r1: 0.100        # hip mounts at (±r1, ±r2, 0)
  r2: 0.060
  alpha: 0.7853981633974483   # leg yaw, 45°
mass:
  m_body: 0.800    # at O
  m_motor: 0.060   # each of the 12 motors
motor:
  v_m: 3.0                     # constant motor speed (rad/s): what the servo holds under
                               # load (docs/DECISIONS.md; 6.0 before the physical servo)
  q_min: [-1.0, -1.2, 0.2]     # joint limits (q1, q2, q3)
  q_max: [1.0, 1.5, 2.6]
contact:
  r_e: 0.012       # foot radius
  d_zs: 0.006      # stability-zone half-width (< r_e)
  z_tol: 0.002     # touch-down tolerance for the validity rule
  level_tol: 0.003 # grounded fitness: largest height spread of the stance feet
  slip_tol: 0.003  # grounded fitness: largest change of stance-foot distances
simulation:
  dt: 0.005
  t_max: 10.0
# Hardware (not part of the sha256: wiring and gains do not change the model; the
# servo map, not the bitrates, is part of the calibration fingerprint).
servos:
  master_id: 0
  channels:
    can0: {bitrate: 1000000}   # other keys go to python-can (interface, channel, ...)
  joints:                      # per leg (q1, q2, q3): [channel, CAN id]
    FL: [[can0, 1], [can0, 2], [can0, 3]]
    FR: [[can0, 4], [can0, 5], [can0, 6]]
    RL: [[can0, 7], [can0, 8], [can0, 9]]
    RR: [[can0, 10], [can0, 11], [can0, 12]]
actuator:                      # MIT mini-cheetah protocol ranges
  position: [-12.5, 12.5]      # rad
  velocity: [-65.0, 65.0]      # rad/s
  kp: [0.0, 500.0]             # N·m/rad
  kd: [0.0, 5.0]               # N·m·s/rad
  torque: [-18.0, 18.0]        # N·m
  run_kp: 20.0                 # position gain while running a gait
  run_kd: 0.5
  damping_kd: 1.0              # safe stop: kp = 0, this kd, then exit motor mode
  reply_timeout: 0.004         # s, to collect one cycle's replies (3 ms on the wire at 1 Mbit/s)
  # The physical servo (what the MuJoCo physics applies; the ranges above are only what a
  # frame can carry). A Dynamixel XL430-W250, the servo class of the 60 g motor mass above.
  # ROBOTIS e-Manual, XL430-W250 (emanual.robotis.com/docs/en/dxl/x/xl430-w250/): 57.2 g,
  # gear ratio 258.5:1, stall torque 1.4 N·m (11.1 V, 1.3 A), no-load speed 57 rpm
  # (11.1 V), contactless absolute encoder, 4096 steps per turn.
  stall_torque: 1.4            # N·m at rest (datasheet, 11.1 V)
  no_load_speed: 5.97          # rad/s: 57 rpm (datasheet, 11.1 V); the torque-speed line
  torque_limit: 1.4            # N·m for the whole law (kp and kd terms together): the stall
  # Reflected rotor inertia: ROBOTIS does not publish the rotor's. A 20 mm class cored DC
  # motor has 0.3-1 g·cm² (3e-8 - 1e-7 kg·m²), times 258.5² = 66,822: 0.002-0.007 kg·m².
  # The MuJoCo Menagerie's Robotis OP3 (XM430-W350, 353.5:1; robotis_op3/op3.xml) uses
  # armature 0.045, damping 1.084, frictionloss 0.03, forcerange ±5 N·m: a fitted lumped
  # figure (0.024 at 258.5:1) whose damping is about the XM430's back-EMF slope
  # (4.1 N·m / 4.8 rad/s = 0.85), which the torque-speed line above models here instead.
  armature: 0.003              # kg·m²
  friction: 0.03               # N·m Coulomb (the OP3 model's frictionloss)
  damping: 0.02                # N·m·s/rad viscous, gears only (the back-EMF is in the line)
  command_latency: 0           # ticks: a cycle's 12 commands are on the wire within 3 ms
  reply_latency: 0             # ticks: a servo answers a command at once with its state
  encoder_noise: 0.00044       # rad std: one step 2π/4096 = 1.53e-3 rad, uniform: step/√12
# The links' own masses, for the physics only (the kinematic CoG of SPEC §3 keeps its point
# masses at the motors; docs/DECISIONS.md). Estimates for 3D-printed links of these lengths
# (PLA, about 20 % infill) and a rubber foot: mass in kg, com in m from the link's joint.
links:
  coxa: {mass: 0.008, com: 0.020}
  femur: {mass: 0.012, com: 0.040}
  tibia: {mass: 0.010, com: 0.045}
  foot: {mass: 0.004}
