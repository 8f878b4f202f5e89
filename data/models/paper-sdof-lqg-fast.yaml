# A faster LQG/LTR feedback for the paper rig's model (paper-sdof-model.json):
# the checked-in weights (paper-sdof-lqg.yaml) with error 10 and integral 1000,
# and a 5 Hz roll-off in the design (services/marths/design/lqg.hpp). Crossover
# 4.3-5.1 Hz, disk margin +-7.8 dB on the model and on the emulator's
# linearised equations (marths design ... --check deploy/examples/paper-sdof.yaml).
# Without the roll-off the same weights are unstable on the box (its 58.7 Hz
# y-rx mode, not in the model; README, ff+fb section).
#   marths design data/models/paper-sdof-model.json \
#       --weights data/models/paper-sdof-lqg-fast.yaml --out controller.json
lqg:
  error: [10, 10, 10, 10, 10, 10]
  integral: [1000, 1000, 1000, 1000, 1000, 1000]
  command: [1, 1, 1, 1, 1, 1]
  sensor_noise: [5e-6, 5e-6, 5e-6, 2e-5, 2e-5, 2e-5]
  input_noise: [1e-4, 1e-4, 1e-4, 5e-4, 5e-4, 5e-4]
  ltr_q: 1
  rolloff_hz: [5, 5, 5, 5, 5, 5]
  limit: [2e-3, 2e-3, 2e-3, 0.01, 0.01, 0.01]
