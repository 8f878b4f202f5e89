# LQG/LTR weights of the feedback for the paper rig's model
# (paper-sdof-model.json): `marths design data/models/paper-sdof-model.json
# --weights data/models/paper-sdof-lqg.yaml --out controller.json`.
# Per Cartesian DOF (x y z rx ry rz), SI (m, rad); services/marths/design/lqg.hpp.
lqg:
  error: [1, 1, 1, 1, 1, 1]            # Qe on the tracking error e
  integral: [25, 25, 25, 25, 25, 25]   # Qz on the integral of e (zero error at DC)
  command: [1, 1, 1, 1, 1, 1]          # R on the feedback's command u
  sensor_noise: [5e-6, 5e-6, 5e-6, 2e-5, 2e-5, 2e-5]  # x_meas noise std (string pots through FK)
  input_noise: [1e-4, 1e-4, 1e-4, 5e-4, 5e-4, 5e-4]   # what the model misses, at the plant input
  ltr_q: 1                             # LTR: W = q^2 Bd diag(input_noise^2) Bd'
  limit: [2e-3, 2e-3, 2e-3, 0.01, 0.01, 0.01]   # |u| per DOF (m, rad); anti-windup beyond
