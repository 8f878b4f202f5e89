# The paper's example (paper-sdof.yaml) with a real-time target behind the
# plant: the plant service speaks UDP datagrams to a target (a Speedgoat or
# dSPACE model, or marths-rig, the emulator as a target), which runs the
# servo loop and the DAQ. docs/connecting-a-rig.md says how to set a target up.
# With start_rig: true, marths run starts marths-rig itself on this host; the
# rest of the plant section is then the box marths-rig emulates, the same as
# the in-process emulator's (the pin file is the controller's nominal
# geometry either way).
test:
  name: paper-sdof-udp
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
  # Paper 3.1: X1, X2 strokes +-50.8 mm, Y1, Z1-Z3 +-25.4 mm; Table 1 pose limits.
  stroke_limit: [50.8 mm, 50.8 mm, 25.4 mm, 25.4 mm, 25.4 mm, 25.4 mm]
  pose_limit: [50.8 mm, 25.4 mm, 25.4 mm, 16 deg, 12 deg, 12 deg]

plant:
  model: udp                       # a real-time target over UDP
  udp:
    target: 127.0.0.1:25410        # HOST:PORT the target listens on
    local_port: 25411              # this host's port the target sends scans to
    kinematics: lbcb               # the box the controller commands (lbcb | axis)
    # Watchdog: no valid scan for this long is a lost target (hold, ramp,
    # stop). The default is 8 control ticks (about 2 ms here), right for a
    # target on a dedicated link; this shared 2-core machine stalls for
    # several ms at times, so the example allows more.
    timeout: 200 ms
    start_rig: true                # marths run starts marths-rig
    layout:                        # the default: little-endian float64, no header
      type: float64
      byte_order: little
      command: [tick, stroke_cmd_0, stroke_cmd_1, stroke_cmd_2, stroke_cmd_3, stroke_cmd_4, stroke_cmd_5]
      scan: [command_tick, stroke_0, stroke_1, stroke_2, stroke_3, stroke_4, stroke_5,
             force_0, force_1, force_2, force_3, force_4, force_5,
             ext_0, ext_1, ext_2, ext_3, ext_4, ext_5, status]
  # The box marths-rig emulates (as plant.model lbcb would in process).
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
  step_timeout: 5 s

realtime:
  priority: 80                     # SCHED_FIFO, when allowed
  controller_cpu: 1                # controller and plant talk every tick:
  plant_cpu: 1                     # keep them on one core
  numsub_cpu: -1                   # -1: not pinned
  lock_memory: true
