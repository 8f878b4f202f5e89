// The LBCB calibration file: the fitted pin geometry that `marths calibrate`
// writes and the controller loads (controller.calibration). Only the file
// and its struct live here; the fit is services/marths/calibrate.
#pragma once

#include <string>

#include "common/lbcb_geometry.hpp"

namespace marths::formats {

struct Calibration {
  lbcb::Geometry actuators;    // pins for IK (commands), m
  lbcb::Geometry string_pots;  // anchors/attachments for FK (measurement), m
};

// YAML, SI (m): {format: marths-lbcb-calibration, version: 1,
// actuators: {X1: {fixed: [x, y, z], platform: [x, y, z]}, ...}, string_pots: ...}.
// Written with 17 significant digits (exact round trip). Throws
// std::runtime_error naming the file (and line where known).
void save_calibration(const std::string& path, const Calibration& cal);
// Throws std::runtime_error naming the file and line on a missing file,
// malformed YAML, missing/extra leg, a vector without three numbers, a
// non-finite value, or a geometry that fails Geometry::validate.
Calibration load_calibration(const std::string& path);

}  // namespace marths::formats
