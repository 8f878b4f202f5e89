// Actuator-space adaptive compensation beneath the Cartesian one
// (controller.compensation ff+adaptive, ff+fb+adaptive): per actuator, a
// correction of the stroke command that the loop learns online, in the
// spirit of the adaptive model-based compensators of the RTHS literature
// (Chen & Ricles), but on the residual of the Cartesian feedforward.
//
// Why: the Cartesian feedforward inverts one identified plant. When each
// actuator lags by its own amount (the benchmark's per-actuator servo-valve
// and leakage uncertainty), two actuators that share a large translation
// turn their differential lag into a rotation error that is large against
// the small rotation target (rz from X1 - X2, ry from the Z actuators). A
// Cartesian model cannot see that; each actuator's own stroke can.
//
// Law (per actuator i, SI). With s the target stroke (inverse kinematics of
// the Cartesian target), phi = [s, s', s''] from the target's own x, v, a
// (never differenced measurements), and the measured stroke y (inverse
// kinematics of the measured pose, so that what is learned is what Eq. 5
// measures), the plant's residual after the nominal feedforward is taken as
//     s - y = b . phi - delta(prev)        (b: gain, lead time, lead^2)
// where delta = c . phi is this block's own correction, added to the
// command:   stroke_cmd_i = stroke_ff_i + c_i . phi_i.
// So e + delta regressed on phi estimates b whatever c is at the moment
// (the regression does not chase its own output), by recursive least
// squares with exponential forgetting. Both sides go through the same
// low-pass (a linear relation with constant coefficients commutes with it),
// which keeps their delays alike and the sensor noise out. c follows the
// estimate, rate-limited and clamped to its bounds. At c = b the residual
// is gone to first order (the nominal plant's lag on delta itself moves
// the fixed point by tau S c, and the iteration absorbs it).
//
// Freezing: freeze() stops the estimate and c (they keep their values and
// the correction goes on being applied); after a frozen stretch the filters
// settle for settle_s before estimation resumes. The loop freezes it on any
// interlock (for good), a hold or resume (the test's time rate is not one),
// a late Target (the slow-down acting or the interval's end held), the feedforward being turned
// off or on, and at rest (too little excitation: nothing to learn, and
// forgetting would wind P up; estimation also pauses below min_excitation).
//
// Ports: in phi (this tick), e (the stroke error of this tick's scan
// against the previous tick's target); out delta (this tick). State: per
// actuator the filters, theta, P, c, and the previous tick's phi and delta.
// Every per-tick method is noexcept and allocates nothing (fixed-size
// Eigen). Pure math, no DDS.
#pragma once

#include <array>
#include <cstdint>

#include <Eigen/Dense>

#include "common/vec6.hpp"

namespace marths::controller {

struct AdaptiveParams {
  double control_dt = 0.0;     // s, the tick
  double forgetting_s = 4.0;   // the estimate's memory (lambda = 1 - dt / forgetting_s)
  double filter_hz = 20.0;     // the regression's low-pass, both sides (2nd order Butterworth)
  double settle_s = 0.25;      // after a freeze, before estimation resumes
  double ref_hz = 2.0;         // scales s' and s'' to s's size (conditioning only)
  // |c| bounds: gain (1), lead time (s), lead^2 (s^2).
  Eigen::Vector3d limit{0.3, 0.02, 2e-5};
  // |dc/dt| bounds: per second.
  Eigen::Vector3d rate{0.5, 0.02, 2e-5};
  double min_excitation = 2e-5;  // m: |phi| (scaled) below it, no estimation
  bool use_second = true;        // estimate c2 (lead^2) too; off: gain and lead only
  // Throws std::invalid_argument naming the offending value.
  void validate() const;
};

// Why the adaptation is frozen (none: it adapts).
enum class Freeze : std::uint8_t { none, interlock, hold, late_target, feedforward, settling, stopped };
const char* describe(Freeze f) noexcept;

// Second-order low-pass (Butterworth, Tustin), one channel.
struct Biquad {
  double b0 = 1.0, b1 = 0.0, b2 = 0.0, a1 = 0.0, a2 = 0.0;
  double x1 = 0.0, x2 = 0.0, y1 = 0.0, y2 = 0.0;
  double step(double x) noexcept {
    const double y = b0 * x + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2;
    x2 = x1;
    x1 = x;
    y2 = y1;
    y1 = y;
    return y;
  }
};
Biquad butterworth2(double f_hz, double dt);

class AdaptiveStroke {
 public:
  using Vec3 = Eigen::Vector3d;
  using Mat3 = Eigen::Matrix3d;

  AdaptiveStroke() = default;  // inactive: no correction
  // Throws std::invalid_argument naming the offending value.
  explicit AdaptiveStroke(const AdaptiveParams& p);

  bool active() const noexcept { return active_; }
  const AdaptiveParams& params() const noexcept { return p_; }

  // One tick. phi[i]: actuator i's target stroke, its rate and its
  // acceleration for this tick; e[i]: the measured stroke's error against
  // the previous tick's target (the pairing of Eq. 5); freeze: why not to
  // adapt this tick (Freeze::none: adapt). delta: the correction to add to
  // this tick's stroke command.
  void update(const std::array<Vec3, 6>& phi, const Vec6& e, Freeze freeze, Vec6& delta) noexcept;
  // The correction of this tick for phi, with c as it is (no estimation).
  void correction(const std::array<Vec3, 6>& phi, Vec6& delta) const noexcept;

  // For good, once the loop halts: why (interlock, or stopped: the end of
  // the record, an abort, a lost peer). The ticks after it are the ramp's.
  void freeze_for_good(Freeze why) noexcept {
    if (stopped_) return;
    stopped_ = true;
    frozen_ = why;
    if (first_[static_cast<std::size_t>(why)] == 0) first_[static_cast<std::size_t>(why)] = ticks_ + 1;
  }

  const std::array<Vec3, 6>& coefficients() const noexcept { return c_; }  // [gain, lead s, lead^2 s^2]
  const std::array<Vec3, 6>& estimate() const noexcept { return est_; }
  Freeze frozen() const noexcept { return frozen_; }
  std::uint64_t updates() const noexcept { return updates_; }  // ticks that estimated
  std::uint64_t frozen_ticks() const noexcept { return frozen_ticks_; }
  // The first tick (count of update() calls, from 1) of the first freeze by
  // each reason (0: never).
  std::uint64_t first_frozen(Freeze f) const noexcept { return first_[static_cast<std::size_t>(f)]; }
  std::uint64_t ticks() const noexcept { return ticks_; }

 private:
  bool active_ = false;
  bool stopped_ = false;
  AdaptiveParams p_;
  double lambda_ = 1.0, p0_ = 0.0;
  Vec3 scale_{1.0, 1.0, 1.0};  // phi -> scaled regressor
  Vec3 step_{};                // rate bound per tick
  Biquad proto_;
  std::array<std::array<Biquad, 4>, 6> f_{};  // phi (3) and e + delta, per actuator
  std::array<Vec3, 6> theta_{}, c_{}, est_{}, phi_prev_{};
  std::array<Mat3, 6> P_{};
  Vec6 delta_prev_{};
  Freeze frozen_ = Freeze::none;
  int settle_ticks_ = 0, settle_left_ = 0;
  std::uint64_t updates_ = 0, frozen_ticks_ = 0, ticks_ = 0;
  std::array<std::uint64_t, 7> first_{};
};

}  // namespace marths::controller
