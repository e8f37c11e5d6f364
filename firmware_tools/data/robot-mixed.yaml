# The default robot of SPEC §1 on two servo families: the front legs on MIT mini-cheetah
# servos (11-bit frames) on can0, the rear legs on Xiaomi CyberGear servos (29-bit frames)
# on can1. The same model section as robot.yaml, so the same sha256: gaits carry over.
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
  v_m: 3.0                     # constant motor speed (rad/s): what the XL430 holds under load (DECISIONS)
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
  protocol: mit                # the default; a channel or a joint may name its own
  master_id: 0                 # the host id (one byte: CyberGear's host id is one byte)
  channels:
    can0: {bitrate: 1000000}                       # mit (servos.protocol)
    can1: {bitrate: 1000000, protocol: cybergear}  # every joint on can1 speaks CyberGear
  joints:                      # per leg (q1, q2, q3): [channel, CAN id], or
                               # [channel, id, protocol] / {channel, id, protocol} per joint
    FL: [[can0, 1], [can0, 2], [can0, 3]]
    FR: [[can0, 4], [can0, 5], [can0, 6]]
    RL: [[can1, 7], [can1, 8], [can1, 9]]
    RR: [[can1, 10], [can1, 11], [can1, 12]]
actuator:
  model: mit                   # the ranges of the mit joints (servos.protocol's)
  families:                    # every other protocol's: its model, and ranges to override
    cybergear: {model: cybergear}   # position ±4π rad, velocity ±30, torque ±12 N·m
  run_kp: 20.0                 # position gain while running a gait (within every family's kp)
  run_kd: 0.5
  damping_kd: 1.0              # safe stop: kp = 0, this kd, then each family's own stop
                               # frame (MIT: exit motor mode; CyberGear: type 4 stop)
  reply_timeout: 0.005         # s, to collect one cycle's replies (can1: 1.92 ms on the
                               # wire, 6 x (160 + 160) bits at 1 Mbit/s; can0 1.5 ms)
