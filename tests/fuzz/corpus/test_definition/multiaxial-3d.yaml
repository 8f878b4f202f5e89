test:
  name: multiaxial-3d
  site: 0
  domain_id: 0
  duration: 20 s
rates:
  simulation: 1024 Hz
  control: 4096 Hz
ground_motion:
  x: {file: record.AT2, scale: 30 %}
  y: {file: record.AT2, scale: 21 %}
structure:
  type: matrix_market
  mass: slab_M.mtx
  stiffness: slab_K.mtx
  ground_influence: {x: [1, 0, 0, 0, 0, 0], y: [0, 1, 0, 0, 0, 0]}
  damping: {type: rayleigh, ratio: 5 %, modes: [1, 3]}
  integrator: {method: erk4}
  interfaces:
    - site: 0
      dofs: [0, 1, 2, 3, 4, 5]
      cartesian: [x, y, z, rx, ry, rz]
controller:
  compensation: none
  calibration: calibration.yaml
  derivative_lowpass: 5 Hz
  target_late_hold: 100 ms
  stroke_limit: [50.8 mm, 50.8 mm, 25.4 mm, 25.4 mm, 25.4 mm, 25.4 mm]
  pose_limit: [50.8 mm, 25.4 mm, 25.4 mm, 16 deg, 12 deg, 12 deg]
plant:
  model: lbcb
  actuator: {a1b0: 2.1283e13, a2: 4.2297e6, a3: 3.3, beta1: 425, beta2: 9.9976e4, kp: 1.4}
  lbcb:
    pins: pins.txt
    pin_error: 3 mm
    pin_seed: 1
    string_pot_offset: 0.5 m
    frame_stiffness: 5e7
    platform_mass: 15 kg
  column:
    lateral_stiffness: 19.9026 N/mm
    length: 0.3 m
    diameter: 0.1 m
    poisson: 0.49
    lateral_damping: 50 N s/m
  stroke:
    range: [50.8 mm, 50.8 mm, 25.4 mm, 25.4 mm, 25.4 mm, 25.4 mm]
    snr: 80 dB
  force:
    range: 8.9 kN
    snr: 80 dB
  ext:
    range: 50.8 mm
    snr: 80 dB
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
