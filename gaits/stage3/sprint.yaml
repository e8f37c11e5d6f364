format: firmware-tools/gait@1
name: sprint
event: sprint
rp: [true, true, true, true, true, false, false]
sync: pair
legs:
  FL:
  - [-0.18095904518767675, 0.1377448813939952, 1.4594143577125178]
  - [-0.08761855519760867, 0.2685009166599092, 1.6030851818987757]
  - [0.04308529892636635, 0.3831360750416551, 1.5648516056374535]
  - [0.044320269528751566, 0.32584281198740145, 1.6288768795947086]
  - [0.2552683359533001, 0.4550618721934043, 1.8133232721507586]
  - [0.14766910948104447, 0.1429019889651762, 1.843685898662186]
  - [-0.008243032484811995, 0.059609203677405534, 1.7032555887958958]
  FR:
  - [0.18095904518767675, 0.1377448813939952, 1.4594143577125178]
  - [0.08761855519760867, 0.2685009166599092, 1.6030851818987757]
  - [-0.04308529892636635, 0.3831360750416551, 1.5648516056374535]
  - [-0.044320269528751566, 0.32584281198740145, 1.6288768795947086]
  - [-0.2552683359533001, 0.4550618721934043, 1.8133232721507586]
  - [-0.14766910948104447, 0.1429019889651762, 1.843685898662186]
  - [0.008243032484811995, 0.059609203677405534, 1.7032555887958958]
  RL:
  - [-0.14277890254684494, 0.4723311605016218, 1.8081910467036575]
  - [-0.08013477015396188, 0.34303258369286344, 1.6324893213392075]
  - [0.06321813704567485, 0.33848647741311716, 1.5566249947907065]
  - [0.056138129450526354, 0.30202740476602685, 1.5828069948061998]
  - [0.12882604711326975, 0.14195018110650698, 1.4673298010147076]
  - [0.18845243014780474, 0.03577450166525345, 1.7291697949115636]
  - [-0.026142476768759047, 0.23680358687737743, 1.9510679829878963]
  RR:
  - [0.14277890254684494, 0.4723311605016218, 1.8081910467036575]
  - [0.08013477015396188, 0.34303258369286344, 1.6324893213392075]
  - [-0.06321813704567485, 0.33848647741311716, 1.5566249947907065]
  - [-0.056138129450526354, 0.30202740476602685, 1.5828069948061998]
  - [-0.12882604711326975, 0.14195018110650698, 1.4673298010147076]
  - [-0.18845243014780474, 0.03577450166525345, 1.7291697949115636]
  - [0.026142476768759047, 0.23680358687737743, 1.9510679829878963]
robot:
  name: default
  sha256: 869d94a2fc3afbf21064804a608f281c14696fbc77f0e4122538a65596a8cce3
provenance:
  tool: firmware-tools optimise
  version: 0.1.0
  command: firmware-tools optimise --event sprint --fitness robust --symmetric --seed 0 --robots 8 --physics-cycles
    6 --budget 240 --sigma0 0.002 --workers 2 --recheck 32 --from sprint --out gaits/stage3/sprint.yaml
    --quiet
  optimiser: cmaes
  options:
    event: sprint
    fitness: robust
    symmetric: true
    sync: pair
    physics_cycles: 6
    robots: 8
    quantile: 0.2
    population: 15
    generations: null
    budget: 240
    sigma0: 0.002
    tau: null
    elite: null
    covariance: full
  seed: 0
  start:
    name: sprint
    file: sprint.yaml
  robot_sha256: 869d94a2fc3afbf21064804a608f281c14696fbc77f0e4122538a65596a8cce3
  evaluations: 240
  created: '2026-12-13T18:10:54+00:00'
evaluation:
  event: sprint
  fitness: grounded
  valid: true
  score: 0.3267901782027042
  speed: 0.3267901782027042
  penalty: 0.0
  stability_penalty: 0.0
  ground_penalty: 0.0
  cycle_time: 0.41500000000000004
  reason: null
  max_level: 0.0018430860853047432
  max_slip: 0.0023509852967949496
  steps: 83
  report_score: 0.3267901782027042
  grounded_score: 0.3267901782027042
  physics:
    gait: sprint
    event: sprint
    cycles: 20
    time: 10.839999999999314
    cycle_time: 0.5419999999999657
    model_cycle_time: 0.41500000000000004
    distance: 2.286920373082903
    drift: 0.40116829471892634
    yaw: 0.22979822345278755
    speed: 0.21097051412205237
    model_speed: 0.3267901782027042
    ratio: 0.6455840113749985
    max_roll: 0.10034824454104671
    max_pitch: 0.06228674268358818
    max_slip: 0.03265502052447042
    fell: false
    reason: null
    peak_torque: 1.4
    peak_torque_ratio: 1.0
    saturated: 0.16512915129151293
    peak_joint_speed: 4.336970253144417
    joint_speed_p95: 3.9653672727649663
    airborne: 0.10562730627306273
    slip_median: 0.03361426611695402
    slip_max: 1.0217018775816604
    impact: 9.829680264481272
  robustness:
    cycles: 20
    seed: 1000003
    motion_sha256: 9cb61fef27875e83fd15d4f8d9ec4a37a0f0e73482affab4272cb175433a85c3
    fixed:
      runs: 20
      success_50: 0.7
      success_70: 0.1
      falls: 0
      faults: 5
      speed_quantiles:
        p10: 0.0
        p20: 0.0
        p50: 0.1956408003704309
        p90: 0.22793033365980928
      spread: 1.1650449866706771
      failed:
      - friction x1.5
      - body mass +20 %
      - body mass -20 %
      - motor mass +30 %
      - motor mass -30 %
      - kp x0.5
      - kp x2
      - kd x0.5
      - kd x2
      - torque limit x0.7
      - 1 tick of command latency
      - CoG 1 cm forward
      - CoG 1 cm left
      - timestep 0.5 ms
      - calibration +1 deg on every joint
      - armature x2
      - joint friction x2
      - 1 tick of reply latency
      feasibility:
        peak_torque_ratio: 1.0
        peak_joint_speed: 4.983140912315935
        airborne: 0.09937997022180808
        slip_median: 0.031633119019724695
        slip_max: 1.1322904300189653
        impact: 12.388268439800715
    random:
      runs: 32
      success_50: 0.5
      success_70: 0.0625
      falls: 0
      faults: 8
      speed_quantiles:
        p10: 0.0
        p20: 0.0
        p50: 0.16853420530993424
        p90: 0.2142817691775598
      spread: 1.271443792573121
      failed:
      - random 1000003/0
      - random 1000003/1
      - random 1000003/2
      - random 1000003/3
      - random 1000003/4
      - random 1000003/5
      - random 1000003/6
      - random 1000003/7
      - random 1000003/9
      - random 1000003/10
      - random 1000003/11
      - random 1000003/12
      - random 1000003/13
      - random 1000003/14
      - random 1000003/15
      - random 1000003/16
      - random 1000003/17
      - random 1000003/18
      - random 1000003/19
      - random 1000003/20
      - random 1000003/21
      - random 1000003/22
      - random 1000003/23
      - random 1000003/24
      - random 1000003/25
      - random 1000003/26
      - random 1000003/28
      - random 1000003/29
      - random 1000003/30
      - random 1000003/31
      feasibility:
        peak_torque_ratio: 1.0
        peak_joint_speed: 5.148710060532317
        airborne: 0.09703779789192132
        slip_median: 0.02905180927678156
        slip_max: 1.1474453365446935
        impact: 13.997069037497779
    tiny:
      runs: 8
      success_50: 0.875
      success_70: 0.0
      falls: 0
      faults: 1
      speed_quantiles:
        p10: 0.15060669986099817
        p20: 0.21544712721892093
        p50: 0.21639262007240295
        p90: 0.218709996319972
      spread: 0.31472097540196664
      failed: [tiny 0, tiny 1, tiny 2, tiny 3, tiny 4, tiny 5, tiny 6, tiny 7]
      feasibility:
        peak_torque_ratio: 1.0
        peak_joint_speed: 4.527340860227714
        airborne: 0.10556926618510196
        slip_median: 0.03330090285258161
        slip_max: 1.1062471352910388
        impact: 11.04110632111424
    long:
      cycles: 60
      ratio: 0.6247609319232489
      fell: false
      yaw_deg: 21.76512835400944
      reason: null
