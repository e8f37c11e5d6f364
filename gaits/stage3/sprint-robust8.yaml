format: firmware-tools/gait@1
name: sprint
event: sprint
rp: [true, true, true, true, true, false, false]
sync: pair
legs:
  FL:
  - [-0.1839260485211895, 0.13944955202813927, 1.4543831840297443]
  - [-0.0818717294520284, 0.26551685992068713, 1.59826480514907]
  - [0.04709951412120269, 0.3846260515115146, 1.561316938707325]
  - [0.0452251763018738, 0.3201758097999091, 1.6265688162886172]
  - [0.2591295145822714, 0.456900614846763, 1.8124043822031584]
  - [0.1515086011463969, 0.14855174875424504, 1.8464182983546995]
  - [-0.012460317386083317, 0.0662674871518354, 1.7060463820650194]
  FR:
  - [0.1839260485211895, 0.13944955202813927, 1.4543831840297443]
  - [0.0818717294520284, 0.26551685992068713, 1.59826480514907]
  - [-0.04709951412120269, 0.3846260515115146, 1.561316938707325]
  - [-0.0452251763018738, 0.3201758097999091, 1.6265688162886172]
  - [-0.2591295145822714, 0.456900614846763, 1.8124043822031584]
  - [-0.1515086011463969, 0.14855174875424504, 1.8464182983546995]
  - [0.012460317386083317, 0.0662674871518354, 1.7060463820650194]
  RL:
  - [-0.14855570838494697, 0.4707916357878422, 1.8095450900578423]
  - [-0.08511344772308875, 0.34450729180684686, 1.6322097637787267]
  - [0.060560210658896496, 0.32899859334920045, 1.5622693794225653]
  - [0.052720825790485884, 0.2917657430306648, 1.584473158141261]
  - [0.12820679947084357, 0.14580016512637833, 1.4705101933148448]
  - [0.18378072216662683, 0.03981024817725173, 1.7391840446427336]
  - [-0.025291849638068454, 0.23756870755027948, 1.9513201872227641]
  RR:
  - [0.14855570838494697, 0.4707916357878422, 1.8095450900578423]
  - [0.08511344772308875, 0.34450729180684686, 1.6322097637787267]
  - [-0.060560210658896496, 0.32899859334920045, 1.5622693794225653]
  - [-0.052720825790485884, 0.2917657430306648, 1.584473158141261]
  - [-0.12820679947084357, 0.14580016512637833, 1.4705101933148448]
  - [-0.18378072216662683, 0.03981024817725173, 1.7391840446427336]
  - [0.025291849638068454, 0.23756870755027948, 1.9513201872227641]
robot:
  name: default
  sha256: 869d94a2fc3afbf21064804a608f281c14696fbc77f0e4122538a65596a8cce3
provenance:
  tool: firmware-tools optimise
  version: 0.1.0
  command: firmware-tools optimise --event sprint --fitness robust --static ignore --robots 8 --physics-cycles
    10 --budget 300 --sigma0 0.002 --symmetric --seed 0 --from firmware_tools/data/sprint.yaml --out /tmp/exp/opt2/sprint.yaml
    --name sprint --recheck 32 --workers 1 --history /tmp/exp/opt2/sprint.history.csv --plot /tmp/exp/opt2/sprint.history.png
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
    file: sprint.yaml
  robot_sha256: 869d94a2fc3afbf21064804a608f281c14696fbc77f0e4122538a65596a8cce3
  evaluations: 300
  created: '2026-12-13T20:35:15+00:00'
evaluation:
  event: sprint
  fitness: grounded
  valid: true
  score: 0.3273174445957164
  speed: 0.3273174445957164
  penalty: 0.0
  stability_penalty: 0.0
  ground_penalty: 0.0
  cycle_time: 0.41500000000000004
  reason: null
  max_level: 0.0023060578779599133
  max_slip: 0.0027594051553000987
  steps: 83
  report_score: 0.3273174445957164
  grounded_score: 0.3273174445957164
  physics:
    gait: sprint
    event: sprint
    cycles: 20
    time: 10.844999999999311
    cycle_time: 0.5422499999999656
    model_cycle_time: 0.49
    distance: 2.679086926764736
    drift: -0.30869520976703413
    yaw: -0.17519972626574987
    speed: 0.24703429476854827
    model_speed: 0.27721783572902514
    ratio: 0.8911197727191671
    max_roll: 0.0925575007122315
    max_pitch: 0.05630049395535431
    max_slip: 0.025006577968995098
    fell: false
    reason: null
    peak_torque: 1.4
    peak_torque_ratio: 1.0
    saturated: 0.17383586906408482
    peak_joint_speed: 4.430293882358506
    joint_speed_p95: 3.9232294857800736
    airborne: 0.12780082987551866
    slip_median: 0.035941482965321236
    slip_max: 1.0759781187726616
    impact: 10.248886912863892
    loaded_0: 0.12442396313364056
    loaded_1: 0.4396313364055299
    loaded_2: 0.42258064516129035
    loaded_3: 0.012442396313364055
    loaded_4: 0.0009216589861751152
    flight: 0.12442396313364056
    outside_support: 0.6211981566820276
    longest_flight: 0.025
    static_ok: false
    static_reason: no foot loaded 12.4% of the gait's ticks, above physics.max_flight 2.0%; CG outside
      the loaded feet's support (by more than contact.d_zs) 62.1% of the ticks, above physics.max_outside_support
      5.0%
  robustness:
    cycles: 20
    seed: 1000003
    motion_sha256: 26c1c865f19bf35e99243740a176fe2aa2e5c75215be2c86be9fa2aaa24a5b36
    fixed:
      runs: 20
      success_50: 0.0
      success_70: 0.0
      dynamic_success_70: 0.9
      falls: 0
      faults: 2
      static_failures: 20
      flight_median: 0.11299735181613105
      outside_support_median: 0.6697340369568467
      longest_flight: 0.05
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
        peak_joint_speed: 4.97929782817512
        airborne: 0.11205766175673017
        slip_median: 0.03193419941398147
        slip_max: 1.198447285721869
        impact: 11.536670560951336
    random:
      runs: 32
      success_50: 0.0
      success_70: 0.0
      dynamic_success_70: 0.65625
      falls: 0
      faults: 3
      static_failures: 32
      flight_median: 0.1106386237860579
      outside_support_median: 0.6678564659115017
      longest_flight: 0.05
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
        peak_joint_speed: 5.074972402071706
        airborne: 0.10752615122626462
        slip_median: 0.029840302599917202
        slip_max: 1.1227942891242102
        impact: 12.636247139278854
    tiny:
      runs: 8
      success_50: 0.0
      success_70: 0.0
      dynamic_success_70: 1.0
      falls: 0
      faults: 0
      static_failures: 8
      flight_median: 0.11556554973195277
      outside_support_median: 0.6387119499144583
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
        peak_joint_speed: 4.676255511049727
        airborne: 0.11988083625760587
        slip_median: 0.035073389785841916
        slip_max: 1.1285734775330625
        impact: 11.185804225806976
    long:
      cycles: 60
      ratio: 0.9007874055948772
      fell: false
      yaw_deg: -10.05363172251352
      reason: null
      static_ok: false
      static_reason: no foot loaded 12.9% of the gait's ticks, above physics.max_flight 2.0%; CG outside
        the loaded feet's support (by more than contact.d_zs) 62.9% of the ticks, above physics.max_outside_support
        5.0%
      flight: 0.12856054836252856
      outside_support: 0.6293983244478294
