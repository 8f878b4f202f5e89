# The RTHS benchmark's reference structure (Silva et al., 3-story frame
# condensed to 3 lateral DOFs), case 1: 1000 kg per floor and 5 % damping in
# every mode, under 40 % of El Centro 1940 NS in x. The physical specimen is a
# share of the first story: a column between the ground and floor 1, so its
# drift is DOF 0 (floor 1's displacement relative to the ground) and its
# restoring force acts on DOF 0 only.
#
# Why plant.model axis and not lbcb: the interface is one translation (story
# drift in x), which the axis plant's x actuator drives directly, with a
# specimen whose stiffness can be chosen. The LBCB's rubber column is
# 19.9 N/mm, 0.08 % of K11: through the box the physical part would carry
# almost nothing and its other five DOFs would only be held at zero.
#
# Why the specimen is 119 N/mm (0.46 % of K11, six times the paper's column)
# and not a stiffer share: the controller has no delay compensation yet and
# the benchmark actuator lags ~14 ms, which acts as negative damping on the
# specimen's share. Measured in lockstep: with 1190 N/mm (5 % of K11) the
# response no longer decays after the strong motion (387 % RMS from the
# ideal hybrid structure); with 119 N/mm it stays within 6.6 % of it over
# 25 s, while still 19 % away from the structure without the specimen.
test:
  name: benchmark-3dof
  site: 0
  domain_id: 0
  duration: 0 s                    # 0: the whole record

rates:
  simulation: 1024 Hz
  control: 4096 Hz

ground_motion:
  file: ../../data/ground_motions/RSN6_IMPVALL.I_I-ELC180-hor1.AT2
  scale: 40 %
  direction: x

structure:
  type: matrix_market
  mass: ../../data/structures/benchmark_3dof_M_case1.mtx
  stiffness: ../../data/structures/benchmark_3dof_K.mtx
  ground_influence: {x: 1}         # every floor is excited by a_g in x
  damping: {type: modal, ratio: 5 %}
  # Modes 3.6, 16.0 and 38.1 Hz: ERK4 at 1/1024 s is stable well past them
  # (|lambda dt| = 0.23 for the fastest), and explicit keeps the step cost fixed.
  integrator: {method: erk4}
  interfaces:
    - site: 0                      # the first-story specimen
      dofs: [0]
      cartesian: [x]

controller:
  compensation: none
  target_late_hold: 100 ms
  pose_limit: [50.8 mm, 25.4 mm, 25.4 mm, 16 deg, 12 deg, 12 deg]

plant:
  model: axis
  # The benchmark servo-hydraulic actuator (as in paper-sdof-axis.yaml).
  actuator: {a1b0: 2.1283e13, a2: 4.2297e6, a3: 3.3, beta1: 425, beta2: 9.9976e4, kp: 1.4}
  specimen:
    # x: the first-story column share (moving mass, damping, stiffness). The
    # other five DOFs are not driven by the model (zero targets); their
    # actuators hold the defaults of the axis rig.
    mass: [29.13 kg, 29.13 kg, 29.13 kg, 29.13, 29.13, 29.13]
    damping: [114.6 N s/m, 50 N s/m, 50 N s/m, 50, 50, 50]
    stiffness: [119 N/mm, 19.9026 N/mm, 200 N/mm, 2e5, 2e5, 2e5]
  stroke:
    range: [50.8 mm, 25.4 mm, 25.4 mm, 16 deg, 12 deg, 12 deg]
    noise_std: [0.005 mm, 0.005 mm, 0.005 mm, 0.0002, 0.0002, 0.0002]
  force:
    range: [8.9 kN, 4.5 kN, 12.3 kN, 1.13 kN m, 2.03 kN m, 1.13 kN m]
    noise_std: [2 N, 2 N, 2 N, 0.5 N m, 0.5 N m, 0.5 N m]
  ext:
    range: [50.8 mm, 25.4 mm, 25.4 mm, 16 deg, 12 deg, 12 deg]
    noise_std: [0.005 mm, 0.005 mm, 0.005 mm, 0.0002, 0.0002, 0.0002]
  seed: 1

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
