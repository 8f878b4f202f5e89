# The illustrative example of Fermandois-Cornejo & Spencer (paper section 4):
# an SDOF structure of 1 Hz and 5 % damping, half of its stiffness in a
# numerical column and half in a physical rubber column (19.9026 N/mm each),
# under 3 % of El Centro 1940 NS in x. Paper: RMS tracking error 9.1429 %
# without compensation. This variant emulates one actuator per Cartesian DOF
# (plant.model axis) instead of the six-actuator LBCB.
test:
  name: paper-sdof-axis
  site: 0
  domain_id: 0
  duration: 0 s            # 0: the whole record

rates:
  simulation: 1024 Hz
  control: 4096 Hz         # an integer multiple of the simulation rate

ground_motion:
  file: ../../data/ground_motions/RSN6_IMPVALL.I_I-ELC180-hor1.AT2
  scale: 3 %
  direction: x

structure:
  type: sdof
  frequency: 1 Hz                  # of the whole structure (both columns)
  damping_ratio: 5 %
  stiffness: 19.9026 N/mm          # numerical column
  physical_stiffness: 19.9026 N/mm # nominal physical column (sets the mass)

controller:
  compensation: none               # x_cmd = x_target
  target_late_hold: 100 ms         # realtime: longest hold waiting for a late Target
  # Paper Table 1 capacities: x 50.8 mm, y and z 25.4 mm, rotations 16/12/12 deg.
  stroke_limit: [50.8 mm, 25.4 mm, 25.4 mm, 16 deg, 12 deg, 12 deg]
  pose_limit: [50.8 mm, 25.4 mm, 25.4 mm, 16 deg, 12 deg, 12 deg]

plant:
  model: axis
  # Benchmark servo-hydraulic actuator (Silva et al. RTHS benchmark), with the
  # inner-loop gain kp tuned to the paper rig's order of delay (see README).
  actuator: {a1b0: 2.1283e13, a2: 4.2297e6, a3: 3.3, beta1: 425, beta2: 9.9976e4, kp: 1.4}
  specimen:
    # One actuator per DOF for now; rotational entries are per radian (SI).
    mass: [29.13 kg, 29.13 kg, 29.13 kg, 29.13, 29.13, 29.13]
    damping: [50 N s/m, 50 N s/m, 50 N s/m, 50, 50, 50]
    stiffness: [19.9026 N/mm, 19.9026 N/mm, 200 N/mm, 2e5, 2e5, 2e5]
  stroke:                          # actuator LVDTs, 16 bit over +-range
    range: [50.8 mm, 25.4 mm, 25.4 mm, 16 deg, 12 deg, 12 deg]
    noise_std: [0.005 mm, 0.005 mm, 0.005 mm, 0.0002, 0.0002, 0.0002]
  force:                           # load cells
    range: [8.9 kN, 4.5 kN, 12.3 kN, 1.13 kN m, 2.03 kN m, 1.13 kN m]
    noise_std: [2 N, 2 N, 2 N, 0.5 N m, 0.5 N m, 0.5 N m]
  ext:                             # external string pots
    range: [50.8 mm, 25.4 mm, 25.4 mm, 16 deg, 12 deg, 12 deg]
    noise_std: [0.005 mm, 0.005 mm, 0.005 mm, 0.0002, 0.0002, 0.0002]
  seed: 1

qos:
  deadline_factor: 4               # deadline = 4 sample periods
  lease: 1 s
  start_timeout: 20 s
  step_timeout: 5 s

realtime:
  priority: 80                     # SCHED_FIFO, when allowed
  controller_cpu: 1                # controller and plant talk every tick:
  plant_cpu: 1                     # keep them on one core
  numsub_cpu: -1                   # -1: not pinned
  lock_memory: true
