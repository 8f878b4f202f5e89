# LQG/LTR weights of the feedback for the multi-axial case
# (deploy/examples/multiaxial-3d.yaml), designed on the calibrated box's model:
#   marths design data/models/paper-sdof-calibrated-model.json \
#       --weights data/models/multiaxial-3d-lqg.yaml --out controller.json \
#       --check deploy/examples/multiaxial-3d.yaml
# The paper example's weights (paper-sdof-lqg.yaml) with a 3 Hz roll-off. The
# box has a y-rx mode at 58.7 Hz (zeta 0.024; |H_yy| 1.9 and |H_rx,y| 6.2
# there) that the 0.5-25 Hz model does not hold, and in this case the loop
# also closes through numsub (load cells -> numsub -> target). On the
# uncalibrated case (paper-sdof-model.json) the feedforward alone is at the
# edge there; the paper weights without a roll-off (|K| 0.16-0.52 at 59 Hz)
# were stopped by the velocity interlock at 1.6 s, with a 10 or 5 Hz
# roll-off the mode still grew (0.37, 0.12 1/s), with 3 Hz at about the
# feedforward's own rate. Calibrated (this file's case) the paper weights
# without a roll-off complete too, but their loop on the emulator's
# equations has a disk margin of 0.534 against 1.454 with the roll-off
# (marths design --check). At 3 Hz |K F| at 59 Hz is about 0.002, and the
# crossover stays at 0.7 Hz (README, ff+fb section).
# Per Cartesian DOF (x y z rx ry rz), SI (m, rad); services/marths/design/lqg.hpp.
lqg:
  error: [1, 1, 1, 1, 1, 1]            # Qe on the tracking error e
  integral: [25, 25, 25, 25, 25, 25]   # Qz on the integral of e (zero error at DC)
  command: [1, 1, 1, 1, 1, 1]          # R on the feedback's command v
  sensor_noise: [5e-6, 5e-6, 5e-6, 2e-5, 2e-5, 2e-5]  # x_meas noise std (string pots through FK)
  input_noise: [1e-4, 1e-4, 1e-4, 5e-4, 5e-4, 5e-4]   # what the model misses, at the plant input
  ltr_q: 1                             # LTR: W = q^2 Bd diag(input_noise^2) Bd'
  rolloff_hz: [3, 3, 3, 3, 3, 3]       # Butterworth low-pass after the compensator (in the design)
  limit: [2e-3, 2e-3, 2e-3, 0.01, 0.01, 0.01]   # |v| per DOF (m, rad); anti-windup beyond
