// Kinematics of the loading assembly: Cartesian pose <-> actuator strokes.
//
// The controller and the plant emulator both need the geometry, so it lives
// here once. All methods are real-time safe (noexcept, no allocation).
#pragma once

#include <array>

#include "common/vec6.hpp"

namespace marths::kinematics {

using marths::Vec6;  // (x, y, z, rx, ry, rz) or six actuators

class Kinematics {
 public:
  virtual ~Kinematics() = default;
  // Pose -> the six actuator strokes.
  virtual void inverse(const Vec6& pose, Vec6& strokes) const noexcept = 0;
  // Six external sensor readings -> pose. `pose` holds the previous pose on
  // entry (warm start). Returns false when no pose was found; `pose` is then
  // left unchanged and the caller must not use it as a measurement.
  virtual bool forward(const Vec6& sensors, Vec6& pose) const noexcept = 0;
  // Cartesian restoring force from actuator forces by virtual work, r = J^T f.
  virtual void force(const Vec6& pose, const Vec6& actuator_force, Vec6& r) const noexcept = 0;
};

// One actuator per Cartesian DOF, aligned with it: the identity map. The
// six-actuator LBCB geometry replaces it behind the same interface.
class AxisKinematics final : public Kinematics {
 public:
  void inverse(const Vec6& pose, Vec6& strokes) const noexcept override { strokes = pose; }
  bool forward(const Vec6& sensors, Vec6& pose) const noexcept override {
    pose = sensors;
    return true;
  }
  void force(const Vec6&, const Vec6& f, Vec6& r) const noexcept override { r = f; }
};

}  // namespace marths::kinematics
