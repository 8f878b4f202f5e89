// Geometry of the six-actuator Load and Boundary Condition Box (LBCB).
//
// One place for the pin positions, so that the controller's kinematics and the
// plant's physics cannot disagree on what "nominal" means. SI (m) inside; the
// lab's pin files are in inches and are converted once, at load.
//
// Frames: `fixed` pins are in the reaction-frame (world) frame; `platform`
// pins are in the platform frame, whose origin is the platform reference
// point (the origin of the pin file) and which coincides with the world frame
// at the rest pose q = 0.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>

#include <Eigen/Dense>

namespace marths::lbcb {

inline constexpr int kLegs = 6;
// Row order of the pin files, and of every actuator-space vector in marths.
inline constexpr std::array<std::string_view, kLegs> kLegNames = {"X1", "X2", "Y1",
                                                                  "Z1", "Z2", "Z3"};
inline constexpr double kInch = 0.0254;  // m

struct Geometry {
  std::array<Eigen::Vector3d, kLegs> fixed{};     // f_i, world frame, m
  std::array<Eigen::Vector3d, kLegs> platform{};  // p_i, platform frame, m

  // Pin-to-pin distance |p_i - f_i| at the rest pose.
  double rest_length(int i) const noexcept { return (platform[i] - fixed[i]).norm(); }

  // A copy with every pin coordinate perturbed by N(0, sigma_m^2), drawn from
  // a fixed seed so that a test or an emulated rig is reproducible. Models
  // the as-built rig against the drawing. Throws std::invalid_argument on a
  // negative or non-finite sigma.
  Geometry with_pin_errors(double sigma_m = 0.003, std::uint64_t seed = 1) const;

  // Throws std::invalid_argument naming `what`, the leg and the value on a
  // non-finite coordinate or a pair of (nearly) coincident pins.
  void validate(std::string_view what) const;
};

// Reads a pin file: six rows X1 X2 Y1 Z1 Z2 Z3, six numbers each (fixed-pin
// x y z, platform-pin x y z), in inches, whitespace separated. Blank lines
// and lines starting with '#' are ignored; a missing final newline and CRLF
// endings are accepted. Throws std::runtime_error naming the file, the line
// and the offending value (missing file, wrong row or column count,
// non-numeric or non-finite value, coincident pins).
Geometry load_pin_file(const std::string& path);

// String potentiometers "oriented as close as possible to the Cartesian
// axes" (paper 3.3 i): pot i is attached at actuator i's platform pin and
// anchored `offset_m` away from it along the Cartesian axis of that actuator
// (x, x, y, z, z, z), on the side of the actuator's fixed pin. Their length
// changes then read almost directly x, y, z and the rotations, which keeps
// the forward kinematics well conditioned. Throws std::invalid_argument on a
// non-positive offset.
Geometry string_pots_along_axes(const Geometry& actuators, double offset_m = 0.5);

// Capacities of the 1/5-scale LBCB (paper, Table 1), SI. Index order of
// `pose` and `wrench` is (x, y, z, rx, ry, rz); `stroke` is by leg.
struct Capacity {
  std::array<double, 6> pose{};    // m, rad (half range: |q_j| <= pose[j])
  std::array<double, 6> wrench{};  // N, N m
  std::array<double, 6> stroke{};  // m
};
Capacity small_lbcb_capacity() noexcept;

}  // namespace marths::lbcb
