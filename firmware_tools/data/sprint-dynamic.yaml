format: firmware-tools/gait@1
name: sprint-dynamic
event: sprint
rp: [true, true, true, true, true, false, false]
sync: pair
legs:
  FL:
  - [-0.18536475275690253, 0.1368128774626274, 1.460213272448072]
  - [-0.09404513212808877, 0.2673433657205309, 1.6027856283766613]
  - [0.052226158554201374, 0.3865141753299656, 1.5619761279478626]
  - [0.041291812897310785, 0.32127814977324576, 1.6338098976432467]
  - [0.25811661545319997, 0.45789675611523106, 1.8072757905460894]
  - [0.15028936774567064, 0.14497184561099932, 1.8412530316420601]
  - [-0.00668029907203803, 0.06757940570252817, 1.7039130995845166]
  FR:
  - [0.18536475275690253, 0.1368128774626274, 1.460213272448072]
  - [0.09404513212808877, 0.2673433657205309, 1.6027856283766613]
  - [-0.052226158554201374, 0.3865141753299656, 1.5619761279478626]
  - [-0.041291812897310785, 0.32127814977324576, 1.6338098976432467]
  - [-0.25811661545319997, 0.45789675611523106, 1.8072757905460894]
  - [-0.15028936774567064, 0.14497184561099932, 1.8412530316420601]
  - [0.00668029907203803, 0.06757940570252817, 1.7039130995845166]
  RL:
  - [-0.14409046408696077, 0.47217191892372207, 1.8057937907599664]
  - [-0.08292760040881691, 0.3478885548567997, 1.634272293840261]
  - [0.06458370695663086, 0.34211243825732085, 1.5573560204618189]
  - [0.05284605354985082, 0.3050793957645238, 1.5761950150891642]
  - [0.13001878286755209, 0.14884167752536479, 1.470744574707921]
  - [0.1849378679355687, 0.03222089348332212, 1.7302427398940066]
  - [-0.024174315476352112, 0.23901412015802928, 1.954615912422707]
  RR:
  - [0.14409046408696077, 0.47217191892372207, 1.8057937907599664]
  - [0.08292760040881691, 0.3478885548567997, 1.634272293840261]
  - [-0.06458370695663086, 0.34211243825732085, 1.5573560204618189]
  - [-0.05284605354985082, 0.3050793957645238, 1.5761950150891642]
  - [-0.13001878286755209, 0.14884167752536479, 1.470744574707921]
  - [-0.1849378679355687, 0.03222089348332212, 1.7302427398940066]
  - [0.024174315476352112, 0.23901412015802928, 1.954615912422707]
robot:
  name: default
  sha256: 869d94a2fc3afbf21064804a608f281c14696fbc77f0e4122538a65596a8cce3
  geometry_sha256: b9e0d24521d5619d802559f0cac102ba07c5b0ba6f29077faa10dc0df5e16e45
provenance:
  tool: firmware-tools optimise
  version: 0.1.0
  command: firmware-tools optimise --symmetric --seed 0 --quiet --event sprint --fitness robust --static
    ignore --robots 8 --physics-cycles 10 --budget 300 --sigma0 0.002 --recheck 32 --from gaits/stage3/sprint-physics20.yaml
    --out firmware_tools/data/sprint.yaml --name sprint --history gaits/sprint.history.csv --plot gaits/sprint.history.png
  optimiser: cmaes
  options:
    event: sprint
    fitness: robust
    symmetric: true
    sync: pair
    physics_cycles: 10
    robots: 8
    quantile: 0.2
    static: ignore
    success_bar: 0.0
    population: 15
    generations: null
    budget: 300
    sigma0: 0.002
    tau: null
    elite: null
    covariance: full
  seed: 0
  start:
    name: sprint
    file: sprint-physics20.yaml
  robot_sha256: 869d94a2fc3afbf21064804a608f281c14696fbc77f0e4122538a65596a8cce3
  evaluations: 300
  created: '2026-12-13T22:36:42+00:00'
evaluation:
  event: sprint
  fitness: grounded
  valid: true
  score: 0.32555368507645166
  speed: 0.32555368507645166
  penalty: 0.0
  stability_penalty: 0.0
  ground_penalty: 0.0
  cycle_time: 0.41500000000000004
  reason: null
  max_level: 0.0016233067916236743
  max_slip: 0.002844825671882767
  steps: 83
  report_score: 0.32555368507645166
  grounded_score: 0.32555368507645166
  physics:
    gait: sprint-dynamic
    event: sprint
    cycles: 20
    time: 9.779999999999902
    cycle_time: 0.4889999999999951
    model_cycle_time: 0.49
    distance: 2.5287967581712065
    drift: -0.2186724983071058
    yaw: -0.02420657805219051
    speed: 0.25856817568213003
    model_speed: 0.2757240394014846
    ratio: 0.9377788612244515
    max_roll: 0.08344354379236625
    max_pitch: 0.06641823334781637
    max_slip: 0.03199045262120193
    fell: false
    reason: null
    peak_torque: 1.4
    peak_torque_ratio: 1.0
    saturated: 0.19476823449216088
    peak_joint_speed: 4.76844758243704
    joint_speed_p95: 4.366290553650334
    airborne: 0.16022494887525562
    slip_median: 0.03128863156151963
    slip_max: 1.00906245519536
    impact: 10.481448718482763
    loaded_0: 0.15278487480838018
    loaded_1: 0.4067450178845171
    loaded_2: 0.42054164537557487
    loaded_3: 0.01992846193152785
    loaded_4: 0.0
    flight: 0.15278487480838018
    outside_support: 0.7301992846193153
    longest_flight: 0.035
    static_ok: false
    static_reason: no foot loaded 15.3% of the gait's ticks, above physics.max_flight 2.0%; CG outside
      the loaded feet's support (by more than contact.d_zs) 73.0% of the ticks, above physics.max_outside_support
      5.0%
  robustness:
    cycles: 20
    seed: 1000003
    motion_sha256: 2461311479bca2865b588cf6fd7590008125d7e896dbbffbc884c2eeda42b374
    reach_tol: 0.05
    fixed:
      runs: 20
      success_50: 0.0
      success_70: 0.0
      dynamic_success_70: 0.95
      falls: 0
      faults: 1
      static_failures: 20
      flight_median: 0.13550061673347946
      outside_support_median: 0.7371313235019601
      longest_flight: 0.04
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
        peak_joint_speed: 5.22376610146853
        airborne: 0.13594306761913116
        slip_median: 0.03133546937939253
        slip_max: 1.162832515622375
        impact: 13.013114714889555
    random:
      runs: 32
      success_50: 0.0
      success_70: 0.0
      dynamic_success_70: 1.0
      falls: 0
      faults: 0
      static_failures: 32
      flight_median: 0.1203978523636904
      outside_support_median: 0.747026920287758
      longest_flight: 0.065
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
        peak_joint_speed: 5.091987744057441
        airborne: 0.12023127008550204
        slip_median: 0.03110514846010736
        slip_max: 1.1780399287489265
        impact: 12.38681217483053
    tiny:
      runs: 8
      success_50: 0.0
      success_70: 0.0
      dynamic_success_70: 1.0
      falls: 0
      faults: 0
      static_failures: 8
      flight_median: 0.15017917192097519
      outside_support_median: 0.745962491293091
      longest_flight: 0.04
      speed_quantiles:
        p10: 0.0
        p20: 0.0
        p50: 0.0
        p90: 0.0
      spread: null
      failed: [tiny 0, tiny 1, tiny 2, tiny 3, tiny 4, tiny 5, tiny 6, tiny 7]
      feasibility:
        peak_torque_ratio: 1.0
        peak_joint_speed: 4.785957300371204
        airborne: 0.15046278776141692
        slip_median: 0.031169207145726505
        slip_max: 1.012331469853078
        impact: 10.654028146739817
    long:
      cycles: 60
      ratio: 0.9336355620850962
      fell: false
      yaw_deg: -2.0630321135646343
      reason: null
      static_ok: false
      static_reason: no foot loaded 15.1% of the gait's ticks, above physics.max_flight 2.0%; CG outside
        the loaded feet's support (by more than contact.d_zs) 74.2% of the ticks, above physics.max_outside_support
        5.0%
      flight: 0.15128335883052865
      outside_support: 0.742308346081931
