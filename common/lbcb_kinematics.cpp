#include "common/lbcb_kinematics.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace marths::lbcb {
namespace {

using Mat3 = Eigen::Matrix3d;
using V3 = Eigen::Vector3d;

// R and its three partial derivatives, sharing the trigonometry.
struct Rot {
  Mat3 r;
  Mat3 da;  // dR/dθx
  Mat3 db;  // dR/dθy
  Mat3 dc;  // dR/dθz
};

Mat3 rx(double c, double s) noexcept {
  Mat3 m;
  m << 1, 0, 0, 0, c, -s, 0, s, c;
  return m;
}
Mat3 ry(double c, double s) noexcept {
  Mat3 m;
  m << c, 0, s, 0, 1, 0, -s, 0, c;
  return m;
}
Mat3 rz(double c, double s) noexcept {
  Mat3 m;
  m << c, -s, 0, s, c, 0, 0, 0, 1;
  return m;
}
// d/dθ of the elementary rotations: the same patterns with (c, s) -> (-s, c)
// on the rotated block and zeros elsewhere.
Mat3 drx(double c, double s) noexcept {
  Mat3 m;
  m << 0, 0, 0, 0, -s, -c, 0, c, -s;
  return m;
}
Mat3 dry(double c, double s) noexcept {
  Mat3 m;
  m << -s, 0, c, 0, 0, 0, -c, 0, -s;
  return m;
}
Mat3 drz(double c, double s) noexcept {
  Mat3 m;
  m << -s, -c, 0, c, -s, 0, 0, 0, 0;
  return m;
}

Rot rot_with_derivatives(const Vec6& q) noexcept {
  const double ca = std::cos(q[3]), sa = std::sin(q[3]);
  const double cb = std::cos(q[4]), sb = std::sin(q[4]);
  const double cc = std::cos(q[5]), sc = std::sin(q[5]);
  const Mat3 x = rx(ca, sa), y = ry(cb, sb), z = rz(cc, sc);
  const Mat3 yz = y * z;
  Rot out;
  out.r = x * yz;
  out.da = drx(ca, sa) * yz;
  out.db = x * dry(cb, sb) * z;
  out.dc = x * y * drz(cc, sc);
  return out;
}

V3 translation(const Vec6& q) noexcept { return V3(q[0], q[1], q[2]); }

void lengths(const Geometry& g, const Vec6& q, Vec6& out) noexcept {
  const Mat3 r = rotation_xyz(q[3], q[4], q[5]);
  const V3 t = translation(q);
  for (int i = 0; i < kLegs; ++i) {
    out[i] = (r * g.platform[i] + t - g.fixed[i]).norm() - g.rest_length(i);
  }
}

// Strokes and Jacobian together: Newton needs both at the same pose and they
// share R, the pin positions and the norms.
void lengths_and_jacobian(const Geometry& g, const Vec6& q, Vec6* out, Mat6& j) noexcept {
  const Rot rot = rot_with_derivatives(q);
  const V3 t = translation(q);
  for (int i = 0; i < kLegs; ++i) {
    const V3 d = rot.r * g.platform[i] + t - g.fixed[i];
    const double len = d.norm();
    const V3 u = d / len;
    if (out != nullptr) (*out)[i] = len - g.rest_length(i);
    // d|d|/dq = uᵀ dd/dq; dd/dt = I, dd/dθ = (dR/dθ) p_i.
    j(i, 0) = u(0);
    j(i, 1) = u(1);
    j(i, 2) = u(2);
    j(i, 3) = u.dot(rot.da * g.platform[i]);
    j(i, 4) = u.dot(rot.db * g.platform[i]);
    j(i, 5) = u.dot(rot.dc * g.platform[i]);
  }
}

void check_regular(const Geometry& g, const char* what) {
  Mat6 j;
  lengths_and_jacobian(g, Vec6{}, nullptr, j);
  const Eigen::JacobiSVD<Mat6> svd(j);
  const auto& sv = svd.singularValues();
  const double rcond = sv(5) / sv(0);
  // Far from singular for any sensible box; a tiny value means two legs are
  // (nearly) parallel and collinear and the pose is not observable.
  if (!(rcond > 1e-6)) {
    throw std::invalid_argument(std::string(what) + ": Jacobian at rest is singular (rcond = " +
                                std::to_string(rcond) + ")");
  }
}

}  // namespace

Eigen::Matrix3d rotation_xyz(double a, double b, double c) noexcept {
  return rx(std::cos(a), std::sin(a)) * ry(std::cos(b), std::sin(b)) *
         rz(std::cos(c), std::sin(c));
}

LbcbKinematics::LbcbKinematics(const Geometry& actuators, const Geometry& sensors)
    : LbcbKinematics(actuators, sensors, Options{}) {}

LbcbKinematics::LbcbKinematics(const Geometry& actuators, const Geometry& sensors,
                               const Options& options)
    : act_(actuators), pots_(sensors), opt_(options) {
  act_.validate("kinematics.actuators");
  pots_.validate("kinematics.sensors");
  if (opt_.max_iterations < 1 || opt_.max_iterations > 1000) {
    throw std::invalid_argument("kinematics.max_iterations = " +
                                std::to_string(opt_.max_iterations) + ": must be in [1, 1000]");
  }
  const auto positive = [](const char* name, double v) {
    if (!std::isfinite(v) || !(v > 0.0)) {
      throw std::invalid_argument(std::string("kinematics.") + name + " = " + std::to_string(v) +
                                  ": must be > 0");
    }
  };
  positive("step_tol", opt_.step_tol);
  positive("residual_tol", opt_.residual_tol);
  positive("max_translation", opt_.max_translation);
  positive("max_rotation", opt_.max_rotation);
  check_regular(act_, "kinematics.actuators");
  check_regular(pots_, "kinematics.sensors");
}

void LbcbKinematics::inverse(const Vec6& pose, Vec6& strokes) const noexcept {
  lengths(act_, pose, strokes);
}

void LbcbKinematics::sensor_inverse(const Vec6& pose, Vec6& readings) const noexcept {
  lengths(pots_, pose, readings);
}

void LbcbKinematics::jacobian(const Vec6& pose, Mat6& j) const noexcept {
  lengths_and_jacobian(act_, pose, nullptr, j);
}

void LbcbKinematics::sensor_jacobian(const Vec6& pose, Mat6& j) const noexcept {
  lengths_and_jacobian(pots_, pose, nullptr, j);
}

bool LbcbKinematics::solve(const Geometry& g, const Vec6& target, Vec6& pose,
                           int* iterations) const noexcept {
  if (iterations != nullptr) *iterations = 0;
  for (int i = 0; i < 6; ++i) {
    if (!std::isfinite(target[i]) || !std::isfinite(pose[i])) return false;
  }
  Vec6 q = pose;
  Vec6 s{};
  Mat6 j;
  Eigen::Matrix<double, 6, 1> res;
  for (int it = 1; it <= opt_.max_iterations; ++it) {
    lengths_and_jacobian(g, q, &s, j);
    for (int i = 0; i < 6; ++i) res(i) = s[i] - target[i];
    const Eigen::PartialPivLU<Mat6> lu(j);
    // PartialPivLU does not report singularity; a tiny pivot shows up as a
    // huge or non-finite step, caught below.
    const Eigen::Matrix<double, 6, 1> dq = lu.solve(-res);
    if (!dq.allFinite()) return false;
    for (int i = 0; i < 6; ++i) q[i] += dq(i);
    if (std::abs(q[0]) > opt_.max_translation || std::abs(q[1]) > opt_.max_translation ||
        std::abs(q[2]) > opt_.max_translation || std::abs(q[3]) > opt_.max_rotation ||
        std::abs(q[4]) > opt_.max_rotation || std::abs(q[5]) > opt_.max_rotation) {
      return false;
    }
    if (dq.norm() < opt_.step_tol) {
      // Residual checked at the accepted pose, not the one before the step.
      lengths(g, q, s);
      double worst = 0.0;
      for (int i = 0; i < 6; ++i) worst = std::max(worst, std::abs(s[i] - target[i]));
      if (iterations != nullptr) *iterations = it;
      if (!(worst < opt_.residual_tol)) return false;
      pose = q;
      return true;
    }
  }
  if (iterations != nullptr) *iterations = opt_.max_iterations;
  return false;
}

bool LbcbKinematics::forward(const Vec6& sensors, Vec6& pose) const noexcept {
  return solve(pots_, sensors, pose, nullptr);
}

bool LbcbKinematics::forward_actuators(const Vec6& strokes, Vec6& pose) const noexcept {
  return solve(act_, strokes, pose, nullptr);
}

void LbcbKinematics::force(const Vec6& pose, const Vec6& actuator_force,
                           Vec6& r) const noexcept {
  Mat6 j;
  jacobian(pose, j);
  const Eigen::Map<const Eigen::Matrix<double, 6, 1>> f(actuator_force.data());
  const Eigen::Matrix<double, 6, 1> out = j.transpose() * f;
  for (int i = 0; i < 6; ++i) r[i] = out(i);
}

void LbcbKinematics::wrench(const Vec6& pose, const Vec6& actuator_force,
                            Vec6& w) const noexcept {
  const Mat3 r = rotation_xyz(pose[3], pose[4], pose[5]);
  const V3 t = translation(pose);
  V3 f = V3::Zero();
  V3 m = V3::Zero();
  for (int i = 0; i < kLegs; ++i) {
    const V3 arm = r * act_.platform[i];
    const V3 d = arm + t - act_.fixed[i];
    const V3 fi = actuator_force[i] * d / d.norm();
    f += fi;
    m += arm.cross(fi);
  }
  for (int k = 0; k < 3; ++k) {
    w[k] = f(k);
    w[k + 3] = m(k);
  }
}

}  // namespace marths::lbcb
