#include "services/controller/adaptive_stroke.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include <fmt/format.h>

namespace marths::controller {
namespace {

void positive(const char* name, double v, const char* unit) {
  if (!(v > 0.0) || !std::isfinite(v))
    throw std::invalid_argument(fmt::format("AdaptiveStroke: {} {:g} {} must be positive", name, v, unit));
}

// The prior's covariance of the scaled coefficients: weak against one
// second of motion at 1 mm (sum psi^2 ~ 4e-3 m^2 at 4096 Hz).
constexpr double kP0 = 1e4;

}  // namespace

void AdaptiveParams::validate() const {
  positive("control_dt", control_dt, "s");
  positive("forgetting", forgetting_s, "s");
  positive("filter", filter_hz, "Hz");
  positive("ref_hz", ref_hz, "Hz");
  if (forgetting_s < 10.0 * control_dt)
    throw std::invalid_argument(
        fmt::format("AdaptiveStroke: forgetting {:g} s must be at least 10 control ticks ({:g} s)", forgetting_s,
                    10.0 * control_dt));
  if (filter_hz >= 0.45 / control_dt)
    throw std::invalid_argument(fmt::format("AdaptiveStroke: filter {:g} Hz must be below 0.45 of the control rate "
                                            "({:g} Hz)", filter_hz, 0.45 / control_dt));
  if (!(settle_s >= 0.0) || !std::isfinite(settle_s))
    throw std::invalid_argument(fmt::format("AdaptiveStroke: settle {:g} s must be >= 0", settle_s));
  if (!(min_excitation >= 0.0) || !std::isfinite(min_excitation))
    throw std::invalid_argument(fmt::format("AdaptiveStroke: min_excitation {:g} m must be >= 0", min_excitation));
  const char* names[3] = {"gain", "lead", "lead2"};
  for (int k = 0; k < 3; ++k) {
    if (!(limit[k] >= 0.0) || !std::isfinite(limit[k]))
      throw std::invalid_argument(fmt::format("AdaptiveStroke: {}_limit {:g} must be >= 0", names[k], limit[k]));
    if (!(rate[k] >= 0.0) || !std::isfinite(rate[k]))
      throw std::invalid_argument(fmt::format("AdaptiveStroke: {}_rate {:g} must be >= 0", names[k], rate[k]));
  }
}

const char* describe(Freeze f) noexcept {
  switch (f) {
    case Freeze::none: return "adapting";
    case Freeze::interlock: return "frozen: interlock";
    case Freeze::hold: return "frozen: hold or resume";
    case Freeze::late_target: return "frozen: late Target";
    case Freeze::feedforward: return "frozen: feedforward being switched";
    case Freeze::settling: return "frozen: filters settling after a freeze";
    case Freeze::stopped: return "frozen: the test stopped";
  }
  return "?";
}

Biquad butterworth2(double f_hz, double dt) {
  positive("filter", f_hz, "Hz");
  positive("dt", dt, "s");
  // Tustin with pre-warping of H(s) = w^2 / (s^2 + sqrt2 w s + w^2).
  const double k = std::tan(std::numbers::pi * f_hz * dt);
  const double k2 = k * k, n = 1.0 + std::numbers::sqrt2 * k + k2;
  Biquad b;
  b.b0 = k2 / n;
  b.b1 = 2.0 * k2 / n;
  b.b2 = k2 / n;
  b.a1 = 2.0 * (k2 - 1.0) / n;
  b.a2 = (1.0 - std::numbers::sqrt2 * k + k2) / n;
  return b;
}

AdaptiveStroke::AdaptiveStroke(const AdaptiveParams& p) : active_(true), p_(p) {
  p_.validate();
  lambda_ = 1.0 - p_.control_dt / p_.forgetting_s;
  p0_ = kP0;
  const double w = 2.0 * std::numbers::pi * p_.ref_hz;
  scale_ = Vec3(1.0, 1.0 / w, 1.0 / (w * w));
  step_ = p_.rate * p_.control_dt;
  proto_ = butterworth2(p_.filter_hz, p_.control_dt);
  for (auto& fs : f_) fs.fill(proto_);
  for (Mat3& P : P_) P = p0_ * Mat3::Identity();
  for (Vec3& v : theta_) v.setZero();
  for (Vec3& v : c_) v.setZero();
  for (Vec3& v : est_) v.setZero();
  for (Vec3& v : phi_prev_) v.setZero();
  settle_ticks_ = static_cast<int>(std::lround(p_.settle_s / p_.control_dt));
}

void AdaptiveStroke::correction(const std::array<Vec3, 6>& phi, Vec6& delta) const noexcept {
  for (std::size_t i = 0; i < 6; ++i) delta[i] = active_ ? c_[i].dot(phi[i]) : 0.0;
}

void AdaptiveStroke::update(const std::array<Vec3, 6>& phi, const Vec6& e, Freeze freeze, Vec6& delta) noexcept {
  if (!active_) {
    delta = Vec6{};
    return;
  }
  ++ticks_;
  const Freeze why = stopped_ ? frozen_ : freeze;
  // The regression's inputs, filtered alike: the previous tick's phi (what
  // this scan answers) and e + delta of that tick. The filters run frozen
  // or not, so that they hold the signals' recent past when it resumes.
  std::array<Vec3, 6> psi;
  std::array<double, 6> r{};
  for (std::size_t i = 0; i < 6; ++i) {
    for (int k = 0; k < 3; ++k) psi[i][k] = f_[i][static_cast<std::size_t>(k)].step(scale_[k] * phi_prev_[i][k]);
    if (!p_.use_second) psi[i][2] = 0.0;
    r[i] = f_[i][3].step(e[i] + delta_prev_[i]);
  }
  if (why != Freeze::none) {
    if (first_[static_cast<std::size_t>(why)] == 0) first_[static_cast<std::size_t>(why)] = ticks_;
    frozen_ = why;
    settle_left_ = settle_ticks_;
    ++frozen_ticks_;
  } else if (settle_left_ > 0) {
    --settle_left_;
    frozen_ = Freeze::settling;
    ++frozen_ticks_;
  } else {
    frozen_ = Freeze::none;
    bool any = false;
    for (std::size_t i = 0; i < 6; ++i) {
      const Vec3& x = psi[i];
      if (!(x.norm() > p_.min_excitation)) continue;  // at rest: nothing to learn
      any = true;
      Mat3& P = P_[i];
      const Vec3 px = P * x;
      const double den = lambda_ + x.dot(px);
      const Vec3 k = px / den;
      theta_[i] += k * (r[i] - x.dot(theta_[i]));
      P -= k * px.transpose();
      P = 0.5 * (P + P.transpose());
      // Forgetting only while P stays bounded: directions the motion does
      // not excite would otherwise grow without limit.
      if (P.trace() < 3.0 * p0_) P /= lambda_;
      if (!p_.use_second) {
        theta_[i][2] = 0.0;
        P(2, 0) = P(0, 2) = P(2, 1) = P(1, 2) = 0.0;
        P(2, 2) = p0_;
      }
      const Vec3 est = theta_[i].cwiseProduct(scale_);
      if (!est.allFinite()) continue;  // keep c: a broken estimate never reaches the command
      est_[i] = est;
      for (int j = 0; j < 3; ++j) {
        const double to = std::clamp(est[j], -p_.limit[j], p_.limit[j]);
        c_[i][j] += std::clamp(to - c_[i][j], -step_[j], step_[j]);
      }
    }
    if (any) ++updates_;
  }
  correction(phi, delta);
  phi_prev_ = phi;
  delta_prev_ = delta;
}

}  // namespace marths::controller
