test:
  name: paper-sdof-axis
  site: 0
  domain_id: 0
  duration: 0 s
rates:
  simulation: 1024 Hz
  control: 4096 Hz
ground_motion:
  file: record.AT2
  scale: 3 %
  direction: x
structure:
  type: sdof
  frequency: 1 Hz
  damping_ratio: 5 %
  stiffness: 19.9026 N/mm
  physical_stiffness: 19.9026 N/mm
controller:
  compensation: none
  target_late_hold: 100 ms
  stroke_limit: [50.8 mm, 25.4 mm, 25.4 mm, 16 deg, 12 deg, 12 deg]
  pose_limit: [50.8 mm, 25.4 mm, 25.4 mm, 16 deg, 12 deg, 12 deg]
plant:
  model: axis
  actuator: {a1b0: 2.1283e13, a2: 4.2297e6, a3: 3.3, beta1: 425, beta2: 9.9976e4, kp: 1.4}
  specimen:
    mass: [29.13 kg, 29.13 kg, 29.13 kg, 29.13, 29.13, 29.13]
    damping: [50 N s/m, 50 N s/m, 50 N s/m, 50, 50, 50]
    stiffness: [19.9026 N/mm, 19.9026 N/mm, 200 N/mm, 2e5, 2e5, 2e5]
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
