format: firmware-tools/gait@1
name: sprint-robust16
event: sprint
rp: [true, true, true, true, true, false, false]
sync: pair
legs:
  FL:
  - [-0.18127373649135475, 0.13976920765789935, 1.4555563607045197]
  - [-0.08030778602494851, 0.2697034340523311, 1.5985150366779082]
  - [0.049901995506207115, 0.38287109774823125, 1.554213995062077]
  - [0.03639249732586162, 0.31943449118229006, 1.628220272119324]
  - [0.2549529690795966, 0.45164044528655917, 1.811653050213412]
  - [0.15427898270993598, 0.1495745416436739, 1.8458832027925745]
  - [-0.008383853465571635, 0.0679745051438862, 1.7056100071477802]
  FR:
  - [0.18127373649135475, 0.13976920765789935, 1.4555563607045197]
  - [0.08030778602494851, 0.2697034340523311, 1.5985150366779082]
  - [-0.049901995506207115, 0.38287109774823125, 1.554213995062077]
  - [-0.03639249732586162, 0.31943449118229006, 1.628220272119324]
  - [-0.2549529690795966, 0.45164044528655917, 1.811653050213412]
  - [-0.15427898270993598, 0.1495745416436739, 1.8458832027925745]
  - [0.008383853465571635, 0.0679745051438862, 1.7056100071477802]
  RL:
  - [-0.1510041586361175, 0.4733346558721721, 1.8065008728624798]
  - [-0.08053785897450791, 0.34978573843335875, 1.6299592187508443]
  - [0.06243404124424078, 0.32907256877242014, 1.5643395344027422]
  - [0.05288164230677615, 0.2900268098914367, 1.5848654337314816]
  - [0.12767830794341767, 0.1430870486162791, 1.4742605353256633]
  - [0.18329858605768382, 0.032673555365776326, 1.7307151048353362]
  - [-0.017596434295316092, 0.2438446382480603, 1.9532362728125312]
  RR:
  - [0.1510041586361175, 0.4733346558721721, 1.8065008728624798]
  - [0.08053785897450791, 0.34978573843335875, 1.6299592187508443]
  - [-0.06243404124424078, 0.32907256877242014, 1.5643395344027422]
  - [-0.05288164230677615, 0.2900268098914367, 1.5848654337314816]
  - [-0.12767830794341767, 0.1430870486162791, 1.4742605353256633]
  - [-0.18329858605768382, 0.032673555365776326, 1.7307151048353362]
  - [0.017596434295316092, 0.2438446382480603, 1.9532362728125312]
robot:
  name: default
  sha256: 869d94a2fc3afbf21064804a608f281c14696fbc77f0e4122538a65596a8cce3
provenance:
  tool: firmware-tools optimise
  version: 0.1.0
  command: firmware-tools optimise --event sprint --fitness robust --static ignore --robots 16 --quantile
    0.1 --physics-cycles 10 --budget 480 --sigma0 0.0015 --symmetric --seed 1 --from /tmp/exp/opt2/sprint.yaml
    --out /tmp/exp/opt3/sprint.yaml --name sprint --recheck 32 --workers 2 --history /tmp/exp/opt3/sprint.history.csv
    --plot /tmp/exp/opt3/sprint.history.png
  optimiser: cmaes
  options:
    event: sprint
    fitness: robust
    symmetric: true
    sync: pair
    physics_cycles: 10
    robots: 16
    quantile: 0.1
    static: ignore
    population: 15
    generations: null
    budget: 480
    sigma0: 0.0015
    tau: null
    elite: null
    covariance: full
  seed: 1
  start:
    name: sprint
    file: sprint.yaml
  robot_sha256: 869d94a2fc3afbf21064804a608f281c14696fbc77f0e4122538a65596a8cce3
  evaluations: 480
  created: '2026-12-13T20:54:52+00:00'
evaluation:
  event: sprint
  fitness: grounded
  valid: true
  score: 0.32546000523516827
  speed: 0.32546000523516827
  penalty: 0.0
  stability_penalty: 0.0
  ground_penalty: 0.0
  cycle_time: 0.41500000000000004
  reason: null
  max_level: 0.0025589404815102856
  max_slip: 0.002848102245240014
  steps: 83
  report_score: 0.32546000523516827
  grounded_score: 0.32546000523516827
  physics:
    gait: sprint
    event: sprint
    cycles: 20
    time: 10.77499999999935
    cycle_time: 0.5387499999999675
    model_cycle_time: 0.49
    distance: 2.5983097399861337
    drift: -0.4224933136036797
    yaw: -0.039789407746729566
    speed: 0.241142435265549
    model_speed: 0.275644698311418
    ratio: 0.8748306669519577
    max_roll: 0.0877213107881439
    max_pitch: 0.05361473294905632
    max_slip: 0.024461730319336118
    fell: false
    reason: null
    peak_torque: 1.4
    peak_torque_ratio: 1.0
    saturated: 0.17623356535189483
    peak_joint_speed: 4.346437744504009
    joint_speed_p95: 4.002426452352039
    airborne: 0.11016241299303944
    slip_median: 0.03426751367365039
    slip_max: 1.0536768924264028
    impact: 10.769607945792353
    loaded_0: 0.1038961038961039
    loaded_1: 0.45222634508348797
    loaded_2: 0.436456400742115
    loaded_3: 0.006957328385899814
    loaded_4: 0.00046382189239332097
    flight: 0.1038961038961039
    outside_support: 0.6317254174397031
    longest_flight: 0.03
    static_ok: false
    static_reason: no foot loaded 10.4% of the gait's ticks, above physics.max_flight 2.0%; CG outside
      the loaded feet's support (by more than contact.d_zs) 63.2% of the ticks, above physics.max_outside_support
      5.0%
  robustness:
    cycles: 20
    seed: 1000004
    motion_sha256: 9e007fdb631728ddb871c5e5b26628c5e568edaa481504669986c65b60fbb03a
    fixed:
      runs: 20
      success_50: 0.0
      success_70: 0.0
      dynamic_success_70: 0.85
      falls: 0
      faults: 3
      static_failures: 20
      flight_median: 0.11830333346497303
      outside_support_median: 0.6555900329764116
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
        peak_joint_speed: 4.984054854241192
        airborne: 0.11966054073778971
        slip_median: 0.031742405971908916
        slip_max: 1.1543781757129883
        impact: 12.114384647134493
    random:
      runs: 32
      success_50: 0.0
      success_70: 0.0
      dynamic_success_70: 0.71875
      falls: 0
      faults: 5
      static_failures: 32
      flight_median: 0.11829759260996048
      outside_support_median: 0.6848541699408035
      longest_flight: 0.04
      speed_quantiles:
        p10: 0.0
        p20: 0.0
        p50: 0.0
        p90: 0.0
      spread: null
      failed:
      - random 1000004/0
      - random 1000004/1
      - random 1000004/2
      - random 1000004/3
      - random 1000004/4
      - random 1000004/5
      - random 1000004/6
      - random 1000004/7
      - random 1000004/8
      - random 1000004/9
      - random 1000004/10
      - random 1000004/11
      - random 1000004/12
      - random 1000004/13
      - random 1000004/14
      - random 1000004/15
      - random 1000004/16
      - random 1000004/17
      - random 1000004/18
      - random 1000004/19
      - random 1000004/20
      - random 1000004/21
      - random 1000004/22
      - random 1000004/23
      - random 1000004/24
      - random 1000004/25
      - random 1000004/26
      - random 1000004/27
      - random 1000004/28
      - random 1000004/29
      - random 1000004/30
      - random 1000004/31
      feasibility:
        peak_torque_ratio: 1.0
        peak_joint_speed: 5.10084576240893
        airborne: 0.12218098443798792
        slip_median: 0.03034871135229371
        slip_max: 1.1182787665840712
        impact: 12.8367917105104
    tiny:
      runs: 8
      success_50: 0.0
      success_70: 0.0
      dynamic_success_70: 1.0
      falls: 0
      faults: 0
      static_failures: 8
      flight_median: 0.10631045140427349
      outside_support_median: 0.6588544264678089
      longest_flight: 0.035
      speed_quantiles:
        p10: 0.0
        p20: 0.0
        p50: 0.0
        p90: 0.0
      spread: null
      failed: [tiny 0, tiny 1, tiny 2, tiny 3, tiny 4, tiny 5, tiny 6, tiny 7]
      feasibility:
        peak_torque_ratio: 1.0
        peak_joint_speed: 4.593577644131443
        airborne: 0.10763408309214989
        slip_median: 0.03362130650567191
        slip_max: 1.1031640862914707
        impact: 12.688308275901392
    long:
      cycles: 60
      ratio: 0.9009813166149646
      fell: false
      yaw_deg: 15.237512667250172
      reason: null
      static_ok: false
      static_reason: no foot loaded 12.0% of the gait's ticks, above physics.max_flight 2.0%; CG outside
        the loaded feet's support (by more than contact.d_zs) 62.7% of the ticks, above physics.max_outside_support
        5.0%
      flight: 0.1202135774218154
      outside_support: 0.6274599542334096
