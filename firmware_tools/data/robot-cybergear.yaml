# The default robot of SPEC §1 on Xiaomi CyberGear servos (the same model section as
# robot.yaml, so the same sha256: gaits carry over; other servos, so calibrate it).
# SI units; angles in radians.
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
  protocol: cybergear          # 29-bit identifiers, operation-control mode (also RobStride)
  master_id: 0                 # the host id (one byte)
  channels:
    can0: {bitrate: 1000000}   # other keys go to python-can (interface, channel, ...)
  joints:                      # per leg (q1, q2, q3): [channel, motor CAN id (1-255)]
    FL: [[can0, 1], [can0, 2], [can0, 3]]
    FR: [[can0, 4], [can0, 5], [can0, 6]]
    RL: [[can0, 7], [can0, 8], [can0, 9]]
    RR: [[can0, 10], [can0, 11], [can0, 12]]
actuator:
  model: cybergear             # ranges: position ±4π rad, velocity ±30 rad/s, kp 0-500,
                               # kd 0-5, torque ±12 N·m (robstride-00 ... -04 for RobStride)
  run_kp: 20.0                 # position gain while running a gait
  run_kd: 0.5
  damping_kd: 1.0              # safe stop: kp = 0, this kd, then stop (type 4)
  reply_timeout: 0.005         # s, to collect one cycle's replies (3.84 ms on the wire:
                               # 12 x (160 + 160) bits at 1 Mbit/s)
  # The physical servo (what the MuJoCo physics applies). Xiaomi CyberGear micromotor user
  # manual §1.3 (English: wiki.aifitlab.com/xiaomi-cybergear-docs): no load 296 rpm
  # (31.0 rad/s), rated 4 N·m at 240 rpm (25.1 rad/s), peak 12 N·m, 24 V. The line through
  # the rated point and the no-load speed meets zero speed at 21 N·m: capped by the 12 N·m
  # peak it gives the current-limited flat part and the voltage-limited fall. NB: the mass
  # section above keeps the default robot's 60 g motors (the same model, as the tests
  # check); a real CyberGear weighs 317 g.
  stall_torque: 21.0           # N·m: where that line meets zero speed
  no_load_speed: 31.0          # rad/s (manual)
  torque_limit: 12.0           # N·m peak (manual; limit_torque 0-12 N·m)
  armature: 0.002              # kg·m², estimate (not published; 7.75:1 planetary)
  friction: 0.05               # N·m, estimate
  damping: 0.02                # N·m·s/rad, estimate
  command_latency: 0           # ticks
  reply_latency: 0             # ticks
  encoder_noise: 0.00011       # rad: 14-bit magnetic encoder, 2π/16384/√12
# The links' own masses, for the physics only (as in robot.yaml).
links:
  coxa: {mass: 0.008, com: 0.020}
  femur: {mass: 0.012, com: 0.040}
  tibia: {mass: 0.010, com: 0.045}
  foot: {mass: 0.004}
