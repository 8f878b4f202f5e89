// Kinematics of the six-actuator LBCB behind the common Kinematics interface.
//
// Convention (shared with the plant emulator; do not change one without the
// other):
//   pose q = (x, y, z, θx, θy, θz): translation t of the platform reference
//   point and the rotation R = Rx(θx)·Ry(θy)·Rz(θz) of the platform frame,
//   both in the world (reaction-frame) frame; q = 0 is the rest pose.
//   Platform pin i moves to R·p_i + t, and
//   stroke_i(q) = |R·p_i + t − f_i| − |p_i − f_i|   (zero at rest).
// The same formula, with the string-pot geometry, gives the six string-pot
// readings (length change from rest).
//
// Forces: an actuator force f_i > 0 pushes the platform along
// u_i = (R·p_i + t − f_i)/|…| (extension direction). By virtual work
// (δW = fᵀ δs = fᵀ J δq) the generalized force on the platform is r = Jᵀ f.
// Its first three components are the force in N (world frame); the last three
// are the generalized forces conjugate to θx, θy, θz in N·m: r_θ = Eᵀ M, where
// M is the moment about the reference point (world frame) and E(θ) maps θ'
// to the angular velocity (ω = E θ'). At θ = 0, E = I and r_θ is the moment.
// `wrench()` gives (F, M) themselves.
//
// All per-tick methods are real-time safe: noexcept, fixed-size Eigen only.
#pragma once

#include <Eigen/Dense>

#include "common/kinematics.hpp"
#include "common/lbcb_geometry.hpp"

namespace marths::lbcb {

using marths::Vec6;
using Mat6 = Eigen::Matrix<double, 6, 6>;

// R = Rx(a)·Ry(b)·Rz(c).
Eigen::Matrix3d rotation_xyz(double a, double b, double c) noexcept;

class LbcbKinematics final : public kinematics::Kinematics {
 public:
  struct Options {
    int max_iterations = 20;      // Newton iterations per forward solve
    double step_tol = 1e-12;      // |Δq|, mixed m/rad (both O(0.1) here)
    double residual_tol = 1e-10;  // max |stroke(q) − s|, m
    // A pose farther than this from rest is not a solution for a box whose
    // rotations are ±16°: Newton has wandered to a mirror branch.
    double max_translation = 0.5;  // m
    double max_rotation = 1.0;     // rad
  };

  // `actuators`: the pin geometry used by inverse(), jacobian(), force() and
  // forward_actuators(); `sensors`: the string-pot geometry used by
  // forward(). Both are validated (std::invalid_argument); the Jacobians at
  // rest must be regular.
  LbcbKinematics(const Geometry& actuators, const Geometry& sensors);
  LbcbKinematics(const Geometry& actuators, const Geometry& sensors, const Options& options);

  // Pose -> actuator strokes, closed form.
  void inverse(const Vec6& pose, Vec6& strokes) const noexcept override;
  // String-pot readings -> pose: Newton with the analytic Jacobian, warm
  // started from `pose`. On failure (non-finite input, singular Jacobian,
  // no convergence within max_iterations, pose off the workspace) returns
  // false and leaves `pose` unchanged.
  bool forward(const Vec6& sensors, Vec6& pose) const noexcept override;
  // The same from the actuator strokes (LVDTs) and the actuator geometry;
  // blind to reaction-frame flexibility, which is why forward() uses pots.
  bool forward_actuators(const Vec6& strokes, Vec6& pose) const noexcept;
  // r = Jᵀ f (see the header comment for the meaning of r).
  void force(const Vec6& pose, const Vec6& actuator_force, Vec6& r) const noexcept override;
  // (F, M): force and moment about the reference point, world frame.
  void wrench(const Vec6& pose, const Vec6& actuator_force, Vec6& w) const noexcept;

  // d(stroke)/dq, analytic, 6x6 (row i = leg i).
  void jacobian(const Vec6& pose, Mat6& j) const noexcept;
  // String-pot readings at a pose, and their Jacobian.
  void sensor_inverse(const Vec6& pose, Vec6& readings) const noexcept;
  void sensor_jacobian(const Vec6& pose, Mat6& j) const noexcept;

  // Forward solve with its iteration count, for tests and benchmarks.
  bool solve(const Geometry& g, const Vec6& lengths, Vec6& pose, int* iterations) const noexcept;

  const Geometry& actuators() const noexcept { return act_; }
  const Geometry& sensors() const noexcept { return pots_; }
  const Options& options() const noexcept { return opt_; }

 private:
  Geometry act_;
  Geometry pots_;
  Options opt_;
};

}  // namespace marths::lbcb
