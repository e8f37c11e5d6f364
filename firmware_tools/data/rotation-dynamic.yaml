format: firmware-tools/gait@1
name: rotation-dynamic
event: rotation
rp: [true, true, true, true, true, false, false]
sync: pair
legs:
  FL:
  - [0.2677653159522123, 0.27798614664376536, 1.5687223004498416]
  - [0.08976454012571751, 0.29208889398489407, 1.6073264678317682]
  - [0.030438067237409796, 0.32030419066941557, 1.6011700971427567]
  - [-0.07021236739257884, 0.3116392931129898, 1.607371510228804]
  - [-0.3459704949881652, 0.3153195490603145, 1.6129482056905438]
  - [-0.10251010146816521, 0.1203025707596578, 1.8568378953857623]
  - [0.04733924815600071, 0.06730382190235143, 1.8071884326116516]
  FR:
  - [0.3267541829209949, 0.3019361590029425, 1.6390254227673096]
  - [0.11787407247256812, 0.337962341789118, 1.5944140271008882]
  - [-0.016796585383768135, 0.3167043555032004, 1.6094002887493781]
  - [-0.08794462735692933, 0.3046484207866939, 1.6169199214523127]
  - [-0.3025885708645182, 0.2993116279940402, 1.5453703349393677]
  - [-0.06293289928424835, 0.11246063442655456, 1.7826568050678957]
  - [0.11307587443206697, 0.10214797485607366, 1.7805448208466834]
  RL:
  - [0.3267541829209949, 0.3019361590029425, 1.6390254227673096]
  - [0.11787407247256812, 0.337962341789118, 1.5944140271008882]
  - [-0.016796585383768135, 0.3167043555032004, 1.6094002887493781]
  - [-0.08794462735692933, 0.3046484207866939, 1.6169199214523127]
  - [-0.3025885708645182, 0.2993116279940402, 1.5453703349393677]
  - [-0.06293289928424835, 0.11246063442655456, 1.7826568050678957]
  - [0.11307587443206697, 0.10214797485607366, 1.7805448208466834]
  RR:
  - [0.2677653159522123, 0.27798614664376536, 1.5687223004498416]
  - [0.08976454012571751, 0.29208889398489407, 1.6073264678317682]
  - [0.030438067237409796, 0.32030419066941557, 1.6011700971427567]
  - [-0.07021236739257884, 0.3116392931129898, 1.607371510228804]
  - [-0.3459704949881652, 0.3153195490603145, 1.6129482056905438]
  - [-0.10251010146816521, 0.1203025707596578, 1.8568378953857623]
  - [0.04733924815600071, 0.06730382190235143, 1.8071884326116516]
robot:
  name: default
  sha256: 869d94a2fc3afbf21064804a608f281c14696fbc77f0e4122538a65596a8cce3
  geometry_sha256: b9e0d24521d5619d802559f0cac102ba07c5b0ba6f29077faa10dc0df5e16e45
provenance:
  tool: firmware-tools optimise
  version: 0.1.0
  command: firmware-tools optimise --symmetric --seed 0 --quiet --event rotation --fitness robust --static
    ignore --robots 8 --physics-cycles 6 --budget 150 --sigma0 0.002 --recheck 32 --from gaits/stage3/rotation-physics20.yaml
    --out firmware_tools/data/rotation.yaml --name rotation --history gaits/rotation.history.csv --plot
    gaits/rotation.history.png
  optimiser: cmaes
  options:
    event: rotation
    fitness: robust
    symmetric: true
    sync: pair
    physics_cycles: 6
    robots: 8
    quantile: 0.2
    static: ignore
    success_bar: 0.0
    population: 15
    generations: null
    budget: 150
    sigma0: 0.002
    tau: null
    elite: null
    covariance: full
  seed: 0
  start:
    name: rotation
    file: rotation-physics20.yaml
  robot_sha256: 869d94a2fc3afbf21064804a608f281c14696fbc77f0e4122538a65596a8cce3
  evaluations: 150
  created: '2026-12-13T22:31:35+00:00'
evaluation:
  event: rotation
  fitness: grounded
  valid: true
  score: 1.4821647947722827
  speed: 1.4821647947722827
  penalty: 0.0
  stability_penalty: 0.0
  ground_penalty: 0.0
  cycle_time: 0.36
  reason: null
  max_level: 0.0014717764714253095
  max_slip: 0.002898197987881934
  steps: 72
  report_score: 1.4821647947722827
  grounded_score: 1.4821647947722827
  physics:
    gait: rotation-dynamic
    event: rotation
    cycles: 20
    time: 8.525000000000597
    cycle_time: 0.4262500000000299
    model_cycle_time: 0.43
    distance: 2.311531945640028e-05
    drift: 4.377127958241073e-05
    yaw: 11.120565384116318
    speed: 1.3044651476968374
    model_speed: 1.2408821537628412
    ratio: 1.0512401550309896
    max_roll: 0.0026813195530236574
    max_pitch: 0.002627937164293521
    max_slip: 0.0029617470546105212
    fell: false
    reason: null
    peak_torque: 1.4
    peak_torque_ratio: 1.0
    saturated: 0.10943304007820137
    peak_joint_speed: 4.574650200767594
    joint_speed_p95: 4.382806211442437
    airborne: 0.07120234604105571
    slip_median: 0.0034744488422414686
    slip_max: 0.41528443193800607
    impact: 6.8489458228659
    loaded_0: 0.05920281359906213
    loaded_1: 0.022274325908558032
    loaded_2: 0.9185228604923799
    loaded_3: 0.0
    loaded_4: 0.0
    flight: 0.05920281359906213
    outside_support: 0.08147713950762016
    longest_flight: 0.01
    static_ok: false
    static_reason: no foot loaded 5.9% of the gait's ticks, above physics.max_flight 2.0%; CG outside
      the loaded feet's support (by more than contact.d_zs) 8.1% of the ticks, above physics.max_outside_support
      5.0%
  robustness:
    cycles: 20
    seed: 1000003
    motion_sha256: 473ae3102f550d9af43ae536f594f923c448add67c0f3e4f4371ad885eca158e
    reach_tol: 0.05
    fixed:
      runs: 20
      success_50: 0.0
      success_70: 0.0
      dynamic_success_70: 1.0
      falls: 0
      faults: 0
      static_failures: 20
      flight_median: 0.070926143024619
      outside_support_median: 0.08264947245017586
      longest_flight: 0.035
      speed_quantiles:
        p10: 0.0
        p20: 0.0
        p50: 0.0
        p90: 0.0
      spread: null
      failed:
      - friction x0.5
      - friction x0.7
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
        peak_joint_speed: 5.022698648701364
        airborne: 0.07777126099706745
        slip_median: 0.0035354566769901317
        slip_max: 0.6170240513550322
        impact: 9.143093745239906
    random:
      runs: 32
      success_50: 0.0
      success_70: 0.0
      dynamic_success_70: 1.0
      falls: 0
      faults: 0
      static_failures: 32
      flight_median: 0.0838292628729572
      outside_support_median: 0.17813990281837327
      longest_flight: 0.035
      speed_quantiles:
        p10: 0.0
        p20: 0.0
        p50: 0.0
        p90: 0.0
      spread: null
      failed:
      - random 1000003/0
      - random 1000003/1
      - random 1000003/2
      - random 1000003/3
      - random 1000003/4
      - random 1000003/5
      - random 1000003/6
      - random 1000003/7
      - random 1000003/8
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
      - random 1000003/27
      - random 1000003/28
      - random 1000003/29
      - random 1000003/30
      - random 1000003/31
      feasibility:
        peak_torque_ratio: 1.0
        peak_joint_speed: 5.2121625971194145
        airborne: 0.0879360202665373
        slip_median: 0.004616575994029209
        slip_max: 0.7421360126282642
        impact: 10.028030513576644
    tiny:
      runs: 8
      success_50: 0.0
      success_70: 0.0
      dynamic_success_70: 1.0
      falls: 0
      faults: 0
      static_failures: 8
      flight_median: 0.05920281359906213
      outside_support_median: 0.06652989449003517
      longest_flight: 0.01
      speed_quantiles:
        p10: 0.0
        p20: 0.0
        p50: 0.0
        p90: 0.0
      spread: null
      failed: [tiny 0, tiny 1, tiny 2, tiny 3, tiny 4, tiny 5, tiny 6, tiny 7]
      feasibility:
        peak_torque_ratio: 1.0
        peak_joint_speed: 4.644117679482539
        airborne: 0.07390029325513196
        slip_median: 0.0034521501344082148
        slip_max: 0.45478568132588476
        impact: 6.866685596931612
    long:
      cycles: 60
      ratio: 1.0525923799591677
      fell: false
      yaw_deg: 1925.1686291105796
      reason: null
      static_ok: false
      static_reason: no foot loaded 5.8% of the gait's ticks, above physics.max_flight 2.0%; CG outside
        the loaded feet's support (by more than contact.d_zs) 8.1% of the ticks, above physics.max_outside_support
        5.0%
      flight: 0.058492032646715895
      outside_support: 0.08142246404974737
