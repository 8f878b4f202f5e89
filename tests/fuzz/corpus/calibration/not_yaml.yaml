format: [marths-lbcb-calibration
