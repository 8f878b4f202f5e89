#include "services/plant/plant_model.hpp"
#include "services/plant/param_checks.hpp"

#include <algorithm>
#include <cassert>
#include <charconv>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>

#include <Eigen/Eigenvalues>
#include <unsupported/Eigen/MatrixFunctions>

namespace marths::plant {
namespace {

using checks::fail;
using checks::number;
using checks::require_finite;
using checks::require_non_negative;
using checks::require_positive;

using Mat5 = Eigen::Matrix<double, 5, 5>;
using Col5 = Eigen::Matrix<double, 5, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;

// State indices of [q, q', f, x, x'].
constexpr int kQ = 0;
constexpr int kQd = 1;
constexpr int kF = 2;
constexpr int kX = 3;
constexpr int kXd = 4;

struct Continuous {
  Mat5 a = Mat5::Zero();
  Col5 b = Col5::Zero();
};

Continuous continuous_model(const ActuatorParams& act, const SpecimenParams& spec) {
  Continuous m;
  const double gain = act.a1b0 * act.kp;
  m.a(kQ, kQd) = 1.0;
  m.a(kQd, kQ) = -act.beta2;
  m.a(kQd, kQd) = -act.beta1;
  m.a(kQd, kX) = -gain;  // unity feedback of the LVDT stroke (= x)
  m.a(kF, kQ) = 1.0;
  m.a(kF, kF) = -act.a3;
  m.a(kF, kXd) = -act.a2;
  m.a(kX, kXd) = 1.0;
  m.a(kXd, kF) = 1.0 / spec.mass;
  m.a(kXd, kX) = -spec.stiffness / spec.mass;
  m.a(kXd, kXd) = -spec.damping / spec.mass;
  m.b(kQd) = gain * act.gain;
  return m;
}

// The states differ by ~13 orders of magnitude (a1b0 kp ~ 3e13 sits next to
// unit entries), so expm, eig and the resolvent lose the small states to
// rounding unless the matrix is balanced first. Parlett-Reinsch balancing with
// power-of-two factors: A = D Ab D^-1 exactly, no rounding introduced.
struct Balanced {
  Mat5 a;     // D^-1 A D
  Col5 d;     // diagonal of D
};

Balanced balance(const Mat5& a) {
  Balanced out{a, Col5::Ones()};
  constexpr double kRadix = 2.0;
  constexpr double kRadix2 = kRadix * kRadix;
  bool done = false;
  // Converges in a handful of sweeps; the cap only guards against cycling.
  for (int sweep = 0; sweep < 100 && !done; ++sweep) {
    done = true;
    for (int i = 0; i < 5; ++i) {
      double c = 0.0;
      double r = 0.0;
      for (int j = 0; j < 5; ++j) {
        if (j == i) continue;
        c += std::abs(out.a(j, i));
        r += std::abs(out.a(i, j));
      }
      if (c == 0.0 || r == 0.0) continue;
      const double s = c + r;
      double f = 1.0;
      double g = r / kRadix;
      while (c < g) {
        f *= kRadix;
        c *= kRadix2;
      }
      g = r * kRadix;
      while (c > g) {
        f /= kRadix;
        c /= kRadix2;
      }
      if ((c + r) / f < 0.95 * s) {
        done = false;
        out.d(i) *= f;
        out.a.row(i) /= f;
        out.a.col(i) *= f;
      }
    }
  }
  return out;
}

double pow2_near(double v) {
  if (!(v > 0.0) || !std::isfinite(v)) return 1.0;
  int e = 0;
  std::frexp(v, &e);
  return std::ldexp(1.0, e);
}

std::string field(std::string_view group, int i, std::string_view name) {
  std::string s = "plant.";
  s += group;
  s += '[';
  s += std::to_string(i);
  s += "].";
  s += name;
  return s;
}

void validate_sensor(std::string_view group, int i, const SensorParams& s) {
  checks::validate_sensor("plant." + std::string(group) + "[" + std::to_string(i) + "]", s);
}

void validate_stability(int i, const ActuatorParams& act, const SpecimenParams& spec) {
  const Balanced bal = balance(continuous_model(act, spec).a);
  const Eigen::EigenSolver<Mat5> eig(bal.a, false);
  if (eig.info() != Eigen::Success) {
    throw std::invalid_argument("plant.actuator[" + std::to_string(i) + "] with plant.specimen[" +
                                std::to_string(i) + "]: closed-loop eigenvalues did not converge");
  }
  const auto& ev = eig.eigenvalues();
  Eigen::Index worst = 0;
  for (Eigen::Index k = 1; k < ev.size(); ++k) {
    if (ev(k).real() > ev(worst).real()) worst = k;
  }
  // A pole on the imaginary axis is as useless for a loading rig as an
  // unstable one (it never settles); the tolerance absorbs eig rounding,
  // which is relative to the balanced matrix norm.
  const double tol = 1e3 * std::numeric_limits<double>::epsilon() *
                     bal.a.cwiseAbs().rowwise().sum().maxCoeff();
  if (ev(worst).real() > -tol) {
    const std::string sign = ev(worst).imag() < 0.0 ? "" : "+";
    throw std::invalid_argument(
        "plant.actuator[" + std::to_string(i) + "] with plant.specimen[" + std::to_string(i) +
        "]: closed loop is not stable (eigenvalue " + number(ev(worst).real()) + sign +
        number(ev(worst).imag()) + "i; check kp, a1b0, a2, a3, beta1, beta2)");
  }
}

void check_index(int i) {
  if (i < 0 || i >= 6) {
    throw std::out_of_range("plant actuator index " + std::to_string(i) + " not in [0, 6)");
  }
}

}  // namespace

void PlantParams::validate() const {
  for (int i = 0; i < 6; ++i) {
    const ActuatorParams& a = actuator[i];
    // Without a positive loop gain the stroke does not follow the command at
    // all, even though such a plant can be (trivially) stable.
    require_positive(field("actuator", i, "a1b0"), a.a1b0);
    require_positive(field("actuator", i, "kp"), a.kp);
    require_positive(field("actuator", i, "gain"), a.gain);
    require_finite(field("actuator", i, "a2"), a.a2);
    require_finite(field("actuator", i, "a3"), a.a3);
    require_finite(field("actuator", i, "beta1"), a.beta1);
    require_finite(field("actuator", i, "beta2"), a.beta2);

    const SpecimenParams& s = specimen[i];
    require_positive(field("specimen", i, "mass"), s.mass);
    require_non_negative(field("specimen", i, "damping"), s.damping);
    require_non_negative(field("specimen", i, "stiffness"), s.stiffness);

    validate_sensor("stroke", i, stroke[i]);
    validate_sensor("force", i, force[i]);
    validate_sensor("ext", i, ext[i]);
  }
  // Last, so that a plain bad field is reported as such rather than as the
  // instability it may cause.
  for (int i = 0; i < 6; ++i) validate_stability(i, actuator[i], specimen[i]);
}

double quantize(double v, double range, int bits) noexcept {
  if (std::isnan(v)) return v;  // a diverged model should stay visible
  if (!(range > 0.0)) return 0.0;
  const double lsb = std::ldexp(2.0 * range, -bits);
  // Bipolar two's-complement converter: codes -2^(bits-1) .. 2^(bits-1)-1,
  // so the negative end reads exactly -range and the positive end one LSB
  // short of +range.
  const double top = std::ldexp(1.0, bits - 1);
  const double code = std::clamp(std::round(v / lsb), -top, top - 1.0);
  return code * lsb;
}

AxisPlant::AxisPlant(const PlantParams& params, double dt)
    : params_(params), dt_(dt), rng_(params.seed) {
  params_.validate();
  if (!std::isfinite(dt) || !(dt > 0.0)) fail("plant.dt", dt, "must be > 0 and finite");

  for (int i = 0; i < 6; ++i) {
    const Continuous c = continuous_model(params_.actuator[i], params_.specimen[i]);
    const Balanced bal = balance(c.a);
    const Col5 bb = bal.d.cwiseInverse().cwiseProduct(c.b);
    // The input column is scaled too, so that it is as large as the balanced
    // A and does not dominate expm's norm-based scaling and squaring.
    const double norm_a = bal.a.cwiseAbs().rowwise().sum().maxCoeff();
    const double sigma = pow2_near(bb.cwiseAbs().maxCoeff() / std::max(norm_a, 1e-300));

    Mat6 aug = Mat6::Zero();
    aug.topLeftCorner<5, 5>() = bal.a * dt;
    aug.topRightCorner<5, 1>() = bb * (dt / sigma);
    const Mat6 e = aug.exp();

    const Mat5 ad_bal = e.topLeftCorner<5, 5>();
    const Col5 bd_bal = e.topRightCorner<5, 1>() * sigma;
    for (int r = 0; r < 5; ++r) {
      for (int k = 0; k < 5; ++k) ad_[i](r, k) = bal.d(r) * ad_bal(r, k) / bal.d(k);
      bd_[i](r) = bal.d(r) * bd_bal(r);
    }
    state_[i].setZero();
  }
}

void AxisPlant::step(const Vec6& stroke_cmd) noexcept {
  for (int i = 0; i < 6; ++i) {
    // Fixed-size temporary on the stack: the product aliases the state.
    const Col5 next = ad_[i] * state_[i] + bd_[i] * stroke_cmd[i];
    state_[i] = next;
  }
}

void AxisPlant::measure(DaqReading& out) noexcept {
  for (int i = 0; i < 6; ++i) {
    const double x = state_[i](kX);
    const double f = state_[i](kF);
    // Every channel draws its variate even when its noise is zero, so one
    // channel's noise setting never shifts another channel's sequence.
    const double n_stroke = normal_(rng_);
    const double n_force = normal_(rng_);
    const double n_ext = normal_(rng_);
    const SensorParams& s = params_.stroke[i];
    const SensorParams& fc = params_.force[i];
    const SensorParams& e = params_.ext[i];
    out.stroke[i] = quantize(x + s.noise_std * n_stroke, s.range, s.bits);
    out.force[i] = quantize(f + fc.noise_std * n_force, fc.range, fc.bits);
    out.ext[i] = quantize(x + e.noise_std * n_ext, e.range, e.bits);
  }
}

double AxisPlant::displacement(int i) const noexcept {
  assert(i >= 0 && i < 6);
  return state_[i](kX);
}

double AxisPlant::velocity(int i) const noexcept {
  assert(i >= 0 && i < 6);
  return state_[i](kXd);
}

double AxisPlant::force(int i) const noexcept {
  assert(i >= 0 && i < 6);
  return state_[i](kF);
}

std::complex<double> AxisPlant::frequency_response(int i, double f_hz) const {
  check_index(i);
  using CMat5 = Eigen::Matrix<std::complex<double>, 5, 5>;
  using CCol5 = Eigen::Matrix<std::complex<double>, 5, 1>;
  const Continuous c = continuous_model(params_.actuator[i], params_.specimen[i]);
  // C (sI - A)^-1 B = C D (sI - Ab)^-1 D^-1 B: solved in balanced
  // coordinates, where the pivots are not swamped by the 3e13 entry.
  const Balanced bal = balance(c.a);
  const std::complex<double> s(0.0, 2.0 * std::numbers::pi * f_hz);
  const CMat5 m = s * CMat5::Identity() - bal.a.cast<std::complex<double>>();
  const CCol5 rhs = bal.d.cwiseInverse().cwiseProduct(c.b).cast<std::complex<double>>();
  const CCol5 y = m.fullPivLu().solve(rhs);
  return bal.d(kX) * y(kX);
}

}  // namespace marths::plant
