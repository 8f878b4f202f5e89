// Event-driven slow-down of the test's time when the next Target is late
// (realtime, wide area; OpenFresco's event-driven strategy): instead of
// running the predictor to the interval's end and stopping there at once (a
// step in velocity, then a jump to the late target), the test's time is
// slowed down so that the actuators, still on the predicted path, come to
// rest before the interval's end; when the Target arrives, the time speeds
// back up to its nominal rate. Only a Target missing for longer than
// controller.target_late_hold after that stops the test.
//
// Pure block: no DDS, no clock (tests/unit/test_late_target_pacer.cpp).
//   input:  per control tick, whether the interval's end Target is there,
//           and the position in the interval (phase, ticks, 0..N).
//   output: the rate (0..1) at which the test's time advances this tick; the
//           controller multiplies it with the operator's TimeRate (hold and
//           resume), so the command is the same path, only slower:
//             velocity = rate * path velocity,
//             accel    = rate^2 * path accel + rate' * path velocity.
//   state:  the rate and its derivative rate'.
// The rate follows its goal with |rate'| <= 1.5 / T and |rate''| <= 6 / T^2,
// the peaks of a TimeRate change over T (T = controller.slow_down_time):
// rate and rate' are continuous, so the command's velocity and acceleration
// are. The goal is 1, or 0 once a missing Target is late (phase past
// slow_at * N), and never above the rate from which such a stop still ends
// by the stop point: one tick before the interval's end without its Target
// (the last tick is left to the corrector, which goes from the last
// predicted command to the late Target), or one tick before the next
// interval's end with it (the Target after it cannot have been computed
// yet: numsub answers Restoring(k+1), sent as that interval begins). A
// last-resort clip (constant rate' = -1.5 / T down to the stop point)
// catches the tracker's discretisation lag; it is counted (hard_clips) and
// keeps the rate continuous, only rate' then steps.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>

namespace marths::controller {

struct PacerParams {
  double dt = 0.0;           // control period, s
  int ticks_per_step = 0;    // N, control ticks per simulation step
  double slow_at = 1.0;      // fraction of the interval after which a missing Target is late
  double change_time = 0.05; // T, s
};

// What the engineer is told: how much the test was stretched.
struct PacerStats {
  std::uint64_t events = 0;      // intervals in which the test slowed for a late Target
  std::uint64_t hard_clips = 0;  // ticks on the last-resort clip (rate' stepped)
  double stretch_s = 0.0;        // sum of (1 - rate) dt: the wall time added to the test
  double stopped_s = 0.0;        // time at rate 0 waiting for a Target
  double min_rate = 1.0;
};

class LateTargetPacer {
 public:
  // Throws std::invalid_argument naming the offending value.
  explicit LateTargetPacer(const PacerParams& p)
      : dt_(p.dt), n_(static_cast<double>(p.ticks_per_step)), slow_at_(p.slow_at) {
    if (!(p.dt > 0.0) || !std::isfinite(p.dt))
      throw std::invalid_argument("LateTargetPacer: dt " + std::to_string(p.dt) + " s must be positive");
    if (p.ticks_per_step < 2)
      throw std::invalid_argument("LateTargetPacer: ticks_per_step " + std::to_string(p.ticks_per_step) +
                                  " must be at least 2 (one tick is left to the corrector)");
    if (!(p.slow_at > 0.0 && p.slow_at <= 1.0))
      throw std::invalid_argument("LateTargetPacer: slow_at " + std::to_string(p.slow_at) + " is outside (0, 1]");
    if (!(p.change_time > 0.0) || !std::isfinite(p.change_time))
      throw std::invalid_argument("LateTargetPacer: change_time " + std::to_string(p.change_time) +
                                  " s must be positive");
    alpha_ = 1.5 / p.change_time;
    beta_ = 6.0 / (p.change_time * p.change_time);
  }

  // One control tick; returns the rate for it. Without its Target, phase +
  // rate never passes N - 1. Real-time safe.
  double next(bool have_next, double phase) noexcept {
    // The Target came, or a new interval began: the stop point moved on.
    if ((have_next && !had_next_) || phase < last_phase_) braking_ = false;
    had_next_ = have_next;
    last_phase_ = phase;
    const double stop_point = have_next ? 2.0 * n_ - 1.0 : n_ - 1.0;
    const double d = std::max(0.0, stop_point - phase);
    const bool late = !have_next && phase >= slow_at_ * n_;
    // Brake (and keep braking until a Target comes) once a stop from here,
    // one tick on, would reach the stop point.
    if (!braking_ && stop_distance(r_, rd_) + r_ + 1e-9 >= d) braking_ = true;
    // With its Target the interval's end must still be crossed (that sends
    // Restoring and so lets the next Target be computed): braking for the
    // next interval's stop point then creeps instead of stopping. It bites
    // only when a stop takes most of an interval (a short step, N small).
    const double goal = late || braking_ ? (have_next ? kCreep : 0.0) : 1.0;
    if (!have_next && goal < 1.0 && !counted_) {
      counted_ = true;
      ++stats_.events;
    }
    if (have_next) counted_ = false;

    // Jerk-limited tracking: the largest rate' from which the goal is still
    // reached with rate' changing by at most beta dt per tick (the discrete
    // form of sqrt(2 beta |e|), which would overshoot by a tick's lag).
    const double r0 = r_;
    const double e = goal - r_;
    const double h = 0.5 * dt_;
    const double v_stop = beta_ * (std::sqrt(h * h + 2.0 * std::abs(e) / beta_) - h);
    const double v_want = std::copysign(std::min(alpha_, v_stop), e);
    rd_ += std::clamp(v_want - rd_, -beta_ * dt_, beta_ * dt_);
    r_ = std::clamp(r_ + rd_ * dt_, 0.0, 1.0);
    // Close enough to settle within one tick's bounds: on the goal, still.
    if (std::abs(goal - r_) <= beta_ * dt_ * dt_ && std::abs(rd_) <= beta_ * dt_) {
      r_ = goal;
      rd_ = 0.0;
    }

    // Last resort: the stop at constant rate' = -alpha must still end by the
    // stop point, and this tick must not pass it.
    if (!have_next) {
      const double clip = std::min(d, std::sqrt(2.0 * alpha_ * dt_ * d));
      if (r_ > clip) {
        r_ = clip;
        rd_ = (r_ - r0) / dt_;
        ++stats_.hard_clips;
      }
    }

    stats_.stretch_s += (1.0 - r_) * dt_;
    if (r_ == 0.0 && !have_next) stats_.stopped_s += dt_;
    stats_.min_rate = std::min(stats_.min_rate, r_);
    return r_;
  }

  double rate() const noexcept { return r_; }
  double rate_derivative() const noexcept { return rd_; }  // 1/s
  // At rest on the path, waiting for the Target.
  bool stopped() const noexcept { return r_ == 0.0; }
  const PacerStats& stats() const noexcept { return stats_; }
  double max_rate_change() const noexcept { return alpha_; }  // bound on |rate'|, 1/s
  double max_rate_accel() const noexcept { return beta_; }    // bound on |rate''|, 1/s^2

  // Ticks of phase that a stop from rate r (rate' = 0) covers at the bounds:
  // a symmetric S-curve, so the mean rate is r / 2.
  double stop_distance(double r) const noexcept { return r * stop_time(r) / (2.0 * dt_); }
  // The same from rate r changing at rd: rising, it first stops rising
  // (rd / beta); falling, part of the S-curve from the rate where rd was 0
  // has been covered already.
  double stop_distance(double r, double rd) const noexcept {
    const double t = std::abs(rd) / beta_;
    const double rv = r + rd * rd / (2.0 * beta_);
    if (rd >= 0.0) return (r * t + 0.5 * rd * t * t - beta_ * t * t * t / 6.0) / dt_ + stop_distance(rv);
    return std::max(0.0, stop_distance(rv) - (rv * t - beta_ * t * t * t / 6.0) / dt_);
  }

  // The largest rate whose stop covers at most d ticks (the inverse).
  double fit_rate(double d) const noexcept {
    const double r_star = alpha_ * alpha_ / beta_;  // below it the stop never reaches rate' = alpha
    if (d <= stop_distance(r_star)) return std::min(1.0, std::cbrt(d * dt_ * std::sqrt(beta_) * d * dt_ * std::sqrt(beta_)));
    const double a2b = alpha_ * alpha_ / beta_;
    return std::min(1.0, 0.5 * (-a2b + std::sqrt(a2b * a2b + 8.0 * d * dt_ * alpha_)));
  }

 private:
  double stop_time(double r) const noexcept {
    const double r_star = alpha_ * alpha_ / beta_;
    return r <= r_star ? 2.0 * std::sqrt(r / beta_) : r / alpha_ + alpha_ / beta_;
  }

  static constexpr double kCreep = 0.1;
  double dt_, n_, slow_at_;
  double alpha_ = 0.0, beta_ = 0.0;
  double r_ = 1.0, rd_ = 0.0, last_phase_ = 0.0;
  bool braking_ = false, had_next_ = false, counted_ = false;
  PacerStats stats_;
};

}  // namespace marths::controller
