# The paper's example (Fermandois-Cornejo & Spencer, section 4) driven by an
# OpenFresco client: the numerical column, the mass and the damping are in
# the client's model (OpenSees: docs/opensees.md; the test suite's own client:
# tests/integration/openfresco_client.py), the rubber column is the specimen
# in the box. marths-openfresco takes numsub's place: each trial of the
# client becomes a Target, each getForce is answered from the measured
# Restoring. Start `marths run deploy/examples/openfresco-sdof.yaml --out
# DIR`, then the client (element genericClient ... -port 8090).
#
# The structure and ground_motion sections describe the client's model and
# record (the same SDOF as paper-sdof.yaml, for a numsub run to compare
# with); marths-openfresco does not integrate them.
test:
  name: openfresco-sdof
  site: 0
  domain_id: 0
  duration: 0 s            # unused here: the client decides how long the test is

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
  # Paper 3.1: X1, X2 strokes +-50.8 mm, Y1, Z1-Z3 +-25.4 mm; Table 1 pose limits.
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
  # Sensors, read by the paper rig's DS1103 board (paper 3.2): 16-bit A/D,
  # SNR > 80 dB (dSPACE, DS1103 Hardware Installation and Configuration, 2014:
  # > 83 dB from board revision DS1103-09, > 80 dB before; we take the lower).
  # snr sets the noise: std = range / sqrt(2) * 10^(-snr / 20), here 3.6 um on
  # the +-50.8 mm channels, 1.8 um on the +-25.4 mm ones and 0.63 N on the
  # load cells; or give noise_std (SI, or with units) instead.
  stroke:                          # actuator LVDTs, 16 bit over +-range
    range: [50.8 mm, 50.8 mm, 25.4 mm, 25.4 mm, 25.4 mm, 25.4 mm]
    snr: 80 dB
  force:                           # actuator load cells
    range: 8.9 kN
    snr: 80 dB
  ext:                             # external string pots (paper 3.2: linear potentiometers)
    range: 50.8 mm
    snr: 80 dB
  seed: 1

qos:
  deadline_factor: 4               # deadline = 4 sample periods
  lease: 1 s
  start_timeout: 20 s
  step_timeout: 5 s                # the controller's wait for the next trial: the client's step must be shorter

numerical:
  source: openfresco               # an OpenFresco client steps the test (marths-openfresco)
  protocol: simapp                 # element genericClient; actor for expSite ShadowSite
  port: 8090
  bind: 127.0.0.1                  # listen on loopback only; give the lab network's address to listen there
  allow: []                        # client addresses; empty: any that reaches bind
  units: {length: m, force: N}     # the client model's units (mm, cm, in; N, kN, kip)
  timeout: 4 s                     # a client silent this long is lost: hold, then ramp to rest
  connect_timeout: 300 s           # how long marths run waits for the client to connect
  dofs: [x]                        # the client's basic DOF -> the box's x
  # The answers to getInitialStiff/getTangentStiff/getDamp/getMass, in the
  # client's units: the rubber column's nominal lateral stiffness; its mass
  # and damping are negligible next to the client's.
  initial_stiffness: 19902.6

realtime:
  priority: 80                     # SCHED_FIFO, when allowed
  controller_cpu: 1                # controller and plant talk every tick:
  plant_cpu: 1                     # keep them on one core
  numsub_cpu: -1                   # -1: not pinned
  lock_memory: true
