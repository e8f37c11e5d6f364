format: firmware-tools/calibration@1
robot:
  name: default
  sha256: bbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbb
  calibration_sha256: bbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbb
legs:
  FL:
    offset: [0.0, 0.0, 0.0]
    sign: [1, 1, 1]
  FR:
    offset: [0.0, 0.0, 0.0]
    sign: [1, 1, 1]
  RL:
    offset: [0.0, 0.0, 0.0]
    sign: [1, 1, 1]
  RR:
    offset: [0.0, 0.0, 0.0]
    sign: [1, 1, 1]
