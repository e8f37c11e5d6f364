# The default robot of SPEC §1. SI units; angles in radians.
# Every command takes --robot FILE for another one. Gait tables and
# calibrations record this description's sha256 (see `firmware-tools robot`).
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
# Hardware (not part of the sha256: wiring and gains do not change the model).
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
