format: firmware-tools/gait@1
name: rotation
event: rotation
rp: [true, true, true, true, true, false, false]
sync: pair
legs:
  FL:
  - [0.2668794735339278, 0.2795716477484775, 1.5685193648591842]
  - [0.08631247339483794, 0.29415274896501975, 1.6074322052586063]
  - [0.027187981103864445, 0.3168589143243718, 1.5979844226691053]
  - [-0.0729926026202846, 0.3113124911152951, 1.6060341359471493]
  - [-0.34818909275337073, 0.32076788031397535, 1.6157947613851855]
  - [-0.1029789666589711, 0.12387982007781356, 1.859876861007462]
  - [0.05104479274988479, 0.06677077597398837, 1.8044478616079478]
  FR:
  - [0.3246976476087319, 0.3020848688478904, 1.640618415025328]
  - [0.1231518879042192, 0.3391504523736641, 1.5986246725896562]
  - [-0.014489976848395548, 0.3204901068148259, 1.6091475560018051]
  - [-0.08901979169768626, 0.3041821073892353, 1.61745079410686]
  - [-0.298858652603537, 0.3027875921164426, 1.5438644698010942]
  - [-0.06568273037804762, 0.1121032381427262, 1.7830244543671168]
  - [0.11390451464410846, 0.10182155531191077, 1.773755288186043]
  RL:
  - [0.3246976476087319, 0.3020848688478904, 1.640618415025328]
  - [0.1231518879042192, 0.3391504523736641, 1.5986246725896562]
  - [-0.014489976848395548, 0.3204901068148259, 1.6091475560018051]
  - [-0.08901979169768626, 0.3041821073892353, 1.61745079410686]
  - [-0.298858652603537, 0.3027875921164426, 1.5438644698010942]
  - [-0.06568273037804762, 0.1121032381427262, 1.7830244543671168]
  - [0.11390451464410846, 0.10182155531191077, 1.773755288186043]
  RR:
  - [0.2668794735339278, 0.2795716477484775, 1.5685193648591842]
  - [0.08631247339483794, 0.29415274896501975, 1.6074322052586063]
  - [0.027187981103864445, 0.3168589143243718, 1.5979844226691053]
  - [-0.0729926026202846, 0.3113124911152951, 1.6060341359471493]
  - [-0.34818909275337073, 0.32076788031397535, 1.6157947613851855]
  - [-0.1029789666589711, 0.12387982007781356, 1.859876861007462]
  - [0.05104479274988479, 0.06677077597398837, 1.8044478616079478]
robot:
  name: default
  sha256: 869d94a2fc3afbf21064804a608f281c14696fbc77f0e4122538a65596a8cce3
provenance:
  tool: firmware-tools optimise
  version: 0.1.0
  command: firmware-tools optimise --event rotation --fitness robust --static ignore --robots 8 --physics-cycles
    6 --budget 150 --sigma0 0.002 --symmetric --seed 0 --from firmware_tools/data/rotation.yaml --out
    /tmp/exp/opt2/rotation.yaml --name rotation --recheck 32 --workers 1 --history /tmp/exp/opt2/rotation.history.csv
    --plot /tmp/exp/opt2/rotation.history.png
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
    file: rotation.yaml
  robot_sha256: 869d94a2fc3afbf21064804a608f281c14696fbc77f0e4122538a65596a8cce3
  evaluations: 150
  created: '2026-12-13T20:19:44+00:00'
evaluation:
  event: rotation
  fitness: grounded
  valid: true
  score: 1.4539458534877983
  speed: 1.4539458534877983
  penalty: 0.0
  stability_penalty: 0.0
  ground_penalty: 0.0
  cycle_time: 0.365
  reason: null
  max_level: 0.0016441127835842284
  max_slip: 0.0029567501372103067
  steps: 73
  report_score: 1.4539458534877983
  grounded_score: 1.4539458534877983
  physics:
    gait: rotation
    event: rotation
    cycles: 20
    time: 8.625000000000542
    cycle_time: 0.4312500000000271
    model_cycle_time: 0.435
    distance: 8.912546330192533e-05
    drift: -0.00013373457939990584
    yaw: 10.995998457533474
    speed: 1.274898371887859
    model_speed: 1.219977555225394
    ratio: 1.0450178910482646
    max_roll: 0.0031416832658269322
    max_pitch: 0.0030692772859384765
    max_slip: 0.0034036007103405274
    fell: false
    reason: null
    peak_torque: 1.4
    peak_torque_ratio: 1.0
    saturated: 0.1086280193236715
    peak_joint_speed: 4.559757412230227
    joint_speed_p95: 4.374033868179683
    airborne: 0.0657391304347826
    slip_median: 0.0033672912565581073
    slip_max: 0.4441031423772062
    impact: 7.441204670143968
    loaded_0: 0.08227114716106605
    loaded_1: 0.03302433371958285
    loaded_2: 0.8847045191193511
    loaded_3: 0.0
    loaded_4: 0.0
    flight: 0.08227114716106605
    outside_support: 0.11529548088064889
    longest_flight: 0.01
    static_ok: false
    static_reason: no foot loaded 8.2% of the gait's ticks, above physics.max_flight 2.0%; CG outside
      the loaded feet's support (by more than contact.d_zs) 11.5% of the ticks, above physics.max_outside_support
      5.0%
  robustness:
    cycles: 20
    seed: 1000003
    motion_sha256: ec2932a3027b1360966d35e60545bc780c2c6e470ecb42b7b85dcb193e907b02
    fixed:
      runs: 20
      success_50: 0.0
      success_70: 0.0
      dynamic_success_70: 0.95
      falls: 0
      faults: 1
      static_failures: 20
      flight_median: 0.09117404215592909
      outside_support_median: 0.11529548088064889
      longest_flight: 0.03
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
        peak_joint_speed: 5.11517453778822
        airborne: 0.07431884057971014
        slip_median: 0.0034922888188593797
        slip_max: 0.6335918452045631
        impact: 9.785307596710815
    random:
      runs: 32
      success_50: 0.0
      success_70: 0.0
      dynamic_success_70: 1.0
      falls: 0
      faults: 0
      static_failures: 32
      flight_median: 0.08211909014282093
      outside_support_median: 0.19395240755170984
      longest_flight: 0.04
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
        peak_joint_speed: 5.352672788032829
        airborne: 0.07857702712790192
        slip_median: 0.004752566987666414
        slip_max: 0.6829126844302504
        impact: 10.005498815507126
    tiny:
      runs: 8
      success_50: 0.0
      success_70: 0.0
      dynamic_success_70: 1.0
      falls: 0
      faults: 0
      static_failures: 8
      flight_median: 0.08371958285052145
      outside_support_median: 0.11529548088064889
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
        peak_joint_speed: 4.610071332212297
        airborne: 0.06626086956521739
        slip_median: 0.003362097571509978
        slip_max: 0.419920459521173
        impact: 8.289430649418536
    long:
      cycles: 60
      ratio: 1.0465508093749722
      fell: false
      yaw_deg: 1903.8184410385904
      reason: null
      static_ok: false
      static_reason: no foot loaded 8.1% of the gait's ticks, above physics.max_flight 2.0%; CG outside
        the loaded feet's support (by more than contact.d_zs) 11.5% of the ticks, above physics.max_outside_support
        5.0%
      flight: 0.08106031502112947
      outside_support: 0.11505954667691126
