# A multi-axial case of our own: a one-story 3D frame, a rigid
# 800 kg floor block on four rubber columns like the specimen (0.3 m,
# diameter 0.1 m, 19.9 N/mm laterally) at the corners of a 0.5 x 0.4 m grid,
# its mass centre 0.1 m / 0.08 m off the grid's centre (torsion) and 0.2 m
# above the columns' tops (rocking), under bidirectional ground motion in x
# and y. The LBCB's rubber column is the column at corner A; the model
# (scripts/make_multiaxial_model.py, which says why not structure.type
# frame3d) holds the floor and the other three columns, its six DOF the
# floor's motion at A. So the boundary moves in all six DOF: sway in x and
# y, torsion rz, rocking rx and ry, and z at the corner from the rocking.
#
# Ground motion: data/ holds one component of El Centro 1940 only (180 deg,
# NS) in three processings, not the 270 deg (EW) one. x takes the
# NGA-West2 file (RSN6), y the older PEER file of the same component at
# another scale: correlated 0.75 at zero lag, so the input is close to one
# oblique direction; the response is bidirectional all the same (modes at
# 1.2, 1.4 and 1.7 Hz mix sway in x and y with torsion).
#
# The plant section is paper-sdof.yaml's (same box, column, pins and
# sensors), so a model identified on paper-sdof.yaml applies here too: it
# depends on the plant, not on the numerical model. Unlike the paper example
# this case runs the paper's procedure in full (3.3 ii-iv): the box calibrated
# (controller.calibration below), then identified with that calibration
# (data/models/paper-sdof-calibrated-model.json), then the feedforward
# designed from it. Uncalibrated, the 3 mm pin errors couple the large x, y
# and z motion into rz by more than the 24 s model at 0.75 mm resolves, and
# rz misses the 1.5 % goal (README, "Multi-axial case"). Both files are made
# by the commands in the README.
test:
  name: multiaxial-3d
  site: 0
  domain_id: 0
  duration: 20 s           # the strong motion; 0: the whole record

rates:
  simulation: 1024 Hz
  control: 4096 Hz

ground_motion:
  x: {file: ../../data/ground_motions/RSN6_IMPVALL.I_I-ELC180-hor1.AT2, scale: 30 %}
  y: {file: ../../data/ground_motions/I-ELC180.AT2, scale: 21 %}

structure:
  type: matrix_market
  mass: ../../data/structures/multiaxial_slab_M.mtx
  stiffness: ../../data/structures/multiaxial_slab_K.mtx
  # Ground translation in x or y moves the floor's corner A by the same.
  ground_influence: {x: [1, 0, 0, 0, 0, 0], y: [0, 1, 0, 0, 0, 0]}
  damping: {type: rayleigh, ratio: 5 %, modes: [1, 3]}
  integrator: {method: erk4}       # modes 1.1-4.9 Hz: far inside RK4's region at 1/1024 s
  interfaces:
    - site: 0                      # the physical column at corner A, all six DOF
      dofs: [0, 1, 2, 3, 4, 5]
      cartesian: [x, y, z, rx, ry, rz]

controller:
  compensation: none
  # `marths calibrate deploy/examples/paper-sdof.yaml` (the same plant).
  calibration: ../../data/lbcb/small_lbcb_calibration.yaml
  # The feedforward's and the extrapolation's a and j through a 5 Hz
  # low-pass: numsub's a carries the measured restoring force unfiltered, and
  # here (a light floor about its corner against the platform's inertia) the
  # G2 a path closed a loop through the box that grew at about 120 Hz and
  # tripped the velocity interlock (services/controller/compensator.hpp).
  # 10 Hz stopped that, but left a loop at 59 Hz near its edge: it grew on
  # perturbed plants (plant.uncertainty.seed 1 and 2) and with some designs;
  # 5 Hz holds it on those and costs < 0.06 % of Eq. 5 per DOF (README).
  derivative_lowpass: 5 Hz
  target_late_hold: 100 ms
  stroke_limit: [50.8 mm, 50.8 mm, 25.4 mm, 25.4 mm, 25.4 mm, 25.4 mm]
  pose_limit: [50.8 mm, 25.4 mm, 25.4 mm, 16 deg, 12 deg, 12 deg]

plant:
  model: lbcb                      # the six-actuator 1/5-scale LBCB (paper 3.1)
  # Benchmark servo-hydraulic actuator (Silva et al. RTHS benchmark), with the
  # inner-loop gain kp tuned to the paper rig's order of delay (see README).
  actuator: {a1b0: 2.1283e13, a2: 4.2297e6, a3: 3.3, beta1: 425, beta2: 9.9976e4, kp: 1.4}
  lbcb:
    pins: ../../data/lbcb/small_lbcb_pin_positions_in.txt
    pin_error: 3 mm                # as built vs nominal (std, fixed seed)
    pin_seed: 1
    string_pot_offset: 0.5 m       # string-pot anchors, along x x y z z z
    frame_stiffness: 5e7           # N/m per actuator, in series with it
    platform_mass: 15 kg
  column:                          # the rubber column, a cantilever below the platform
    lateral_stiffness: 19.9026 N/mm
    length: 0.3 m
    diameter: 0.1 m
    poisson: 0.49
    lateral_damping: 50 N s/m
  # The paper rig's DS1103 A/D, 16 bit, SNR 80 dB (paper-sdof.yaml says more).
  stroke:                          # actuator LVDTs, 16 bit over +-range
    range: [50.8 mm, 50.8 mm, 25.4 mm, 25.4 mm, 25.4 mm, 25.4 mm]
    snr: 80 dB
  force:                           # actuator load cells
    range: 8.9 kN
    snr: 80 dB
  ext:                             # external string pots
    range: 50.8 mm
    snr: 80 dB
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
