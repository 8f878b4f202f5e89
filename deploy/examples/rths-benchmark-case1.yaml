# The RTHS benchmark control problem as distributed (Silva, Gomez, Maghareh,
# Dyke, Spencer, MSSP 2020), partitioning case 1: the 3-story frame condensed
# to 3 lateral DOFs, 1000 kg per floor, 5 % modal damping (modes 3.61 / 16.00 / 38.09 Hz),
# the specimen (m_e 29.13 kg, k_e 1190e3 N/m, zeta_e 0.0097) physical at
# floor 1, the rest numerical; El Centro at 40 % (the distributed setting).
# Every number: data/rths_benchmark/README.distributed.md.
#
#   other records:  --set ground_motion.file=data/rths_benchmark/kobe_unscaled.csv
#                   --set ground_motion.file=data/rths_benchmark/morgan_hill_unscaled.csv
#   perturbed plant: --set plant.uncertainty.seed=N (the benchmark's sigmas)
#   compensation:   --set controller.compensation=benchmark_sample (the
#                   benchmark's sample controller), feedforward or ff+fb with
#                   --set controller.model=CONTROLLER.json from
#                   marths design data/rths_benchmark/plant-model.json
#                     --weights data/models/paper-sdof-lqg.yaml --out CONTROLLER.json
#                   (docs/benchmark.md)
#
# Uncompensated, the transfer system's lag at the first mode acts as negative
# damping on the stiff specimen: the run grows until an interlock stops it.
test:
  name: rths-benchmark-case1
  site: 0
  domain_id: 0
  duration: 0 s                    # 0: the whole record

rates:
  # The benchmark samples at 4096 Hz; the controller runs at it, numsub at
  # half (realtime needs two control ticks per step). The criteria are
  # computed at the step, so J1's resolution is 1/2048 s.
  simulation: 2048 Hz
  control: 4096 Hz

ground_motion:
  file: ../../data/rths_benchmark/elcentro_unscaled.csv
  scale: 40 %
  direction: x

structure:
  type: matrix_market
  # The numerical substructure MN = M - ME etc. (scripts/make_benchmark_data.py).
  mass: ../../data/rths_benchmark/case1_MN.mtx
  stiffness: ../../data/rths_benchmark/case1_KN.mtx
  damping_matrix: ../../data/rths_benchmark/case1_CN.mtx
  # MN^-1 M 1 (case1_iota.txt): the benchmark excites the numerical model
  # by -M iota a_g with the whole floor mass.
  ground_influence: {x: [1.0300040170156664, 1, 1]}
  # Modes up to 38 Hz: ERK4 at 1/2048 s is well inside its stability region.
  integrator: {method: erk4}
  interfaces:
    - site: 0                      # the first-story specimen
      dofs: [0]
      cartesian: [x]

evaluation:
  benchmark_j: true                # J1..J9 in summary.json against the whole structure

controller:
  compensation: none
  target_late_hold: 100 ms
  pose_limit: [50.8 mm, 25.4 mm, 25.4 mm, 16 deg, 12 deg, 12 deg]
  # The sample controller passes the displacement sensor's noise (0.016 mm)
  # to the command through Kp 2: 0.19 m/s std as a command rate, which the
  # default 0.5 m/s would trip on; the benchmark has no such limit. 2 m/s
  # is past 10 sigma of it, and still far below what a run stopped by the
  # pose limit reaches.
  velocity_limit: 2 m/s

plant:
  model: axis
  # The benchmark's transfer system: servo valve a1b0 / (s^2 + beta1 s +
  # beta2), actuator 1 / (s + a3), control-structure interaction a2 s, unit
  # outer feedback (kp 1, not the paper's tuning) and its gain 1.0261.
  actuator: {a1b0: 2.1283e13, a2: 4.2297e6, a3: 3.3, beta1: 425, beta2: 9.9976e4, kp: 1, gain: 1.0261}
  specimen:
    # x: the benchmark's specimen, c_e = 2 zeta_e sqrt(k_e m_e). The other
    # five DOFs are not driven (zero targets); their actuators hold the
    # defaults of the axis rig.
    mass: [29.13 kg, 29.13 kg, 29.13 kg, 29.13, 29.13, 29.13]
    damping: [114.22086714782024 N s/m, 50 N s/m, 50 N s/m, 50, 50, 50]
    stiffness: [1190 N/mm, 19.9026 N/mm, 200 N/mm, 2e5, 2e5, 2e5]
  # The benchmark's sensor noise: displacement noise power 6.25e-14 and force
  # 1.16e-3 at 1/4096 s, std sqrt(P fs): 0.016 mm and 2.18 N. Its converters
  # are 18 bit over +-3.8 V; the volts-to-SI gains are not in the data, so the
  # 18 bits span each channel's range here (0.39 um on +-50.8 mm, 0.50 N on
  # +-65 kN). The x load cell's range covers the specimen over the whole
  # stroke (k_e x 50.8 mm = 60.5 kN): with a smaller one (8.9 kN) an unstable
  # run clips the measured force and settles into a limit cycle instead of
  # reaching the pose limit, and case 3 under Kobe (8.8 kN in the reference)
  # would clip too.
  stroke:
    range: [50.8 mm, 25.4 mm, 25.4 mm, 16 deg, 12 deg, 12 deg]
    noise_std: [0.016 mm, 0.016 mm, 0.016 mm, 0.0002, 0.0002, 0.0002]
    bits: 18
  force:
    range: [65 kN, 4.5 kN, 12.3 kN, 1.13 kN m, 2.03 kN m, 1.13 kN m]
    noise_std: [2.18 N, 2.18 N, 2.18 N, 0.5 N m, 0.5 N m, 0.5 N m]
    bits: 18
  ext:
    range: [50.8 mm, 25.4 mm, 25.4 mm, 16 deg, 12 deg, 12 deg]
    noise_std: [0.016 mm, 0.016 mm, 0.016 mm, 0.0002, 0.0002, 0.0002]
    bits: 18
  seed: 1
  # The benchmark's perturbation of k_e, 50e3 N/m (a3, beta1, beta2: its
  # sigmas are the plant's, services/plant/uncertainty.hpp). Nominal until
  # plant.uncertainty.seed is set.
  uncertainty: {stiffness_std: 50 kN/m}

qos:
  deadline_factor: 4
  lease: 1 s
  start_timeout: 20 s
  step_timeout: 5 s

realtime:
  priority: 80
  controller_cpu: 1
  plant_cpu: 1
  numsub_cpu: -1
  lock_memory: true
