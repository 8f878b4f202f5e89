// The controller's pure parts: target interpolation and prediction between
// simulation steps, and the command limits. No DDS, no clock.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include "common/vec6.hpp"

namespace marths::controller {


// A boundary target of one simulation step.
struct StepTarget {
  std::uint64_t step = 0;
  Vec6 x{}, v{}, a{};
};

// Commands for the N control ticks of the interval from step k to k+1:
// x_cmd(j) = x_k + (j/N) (x_{k+1} - x_k), j = 1..N, reaching x_{k+1} at the
// end. When x_{k+1} has not arrived (realtime mode, numsub late), the
// command is predicted from step k by a second-order Taylor expansion with
// its velocity and acceleration; once x_{k+1} arrives after tick j0, the
// command goes on linearly from the last command c(j0) to x_{k+1}:
//   x_cmd(j) = c(j0) + (j - j0)/(N - j0) (x_{k+1} - c(j0)),
// so it never jumps (the predictor-corrector of wide-area tests).
class TargetInterpolator {
 public:
  TargetInterpolator(int ticks_per_step, double sim_dt)
      : n_(ticks_per_step), dt_(sim_dt) {}

  // Starts the interval that leaves `from` (step k).
  void begin(const StepTarget& from) noexcept {
    from_ = from;
    have_to_ = false;
    last_j_ = 0;
    last_cmd_ = from.x;
  }
  void set_next(const StepTarget& to) noexcept {
    to_ = to;
    have_to_ = true;
    j0_ = last_j_;
    c0_ = last_cmd_;
  }
  bool has_next() const noexcept { return have_to_; }
  const StepTarget& from() const noexcept { return from_; }
  const StepTarget& next() const noexcept { return to_; }

  // Command for tick j (1..N) of the interval; j may repeat N (hold). j is
  // fractional while a hold or a resume changes the test's time rate
  // (TimeRate): the command then stays on the same path, only slower.
  void command(double j, Vec6& x_cmd) noexcept {
    const double n = static_cast<double>(n_);
    if (have_to_) {
      const double s = j >= n ? 1.0 : (j - j0_) / (n - j0_);
      for (int i = 0; i < 6; ++i) x_cmd[i] = c0_[i] + s * (to_.x[i] - c0_[i]);
    } else {
      const double tau = std::min(j, n) / n * dt_;
      for (int i = 0; i < 6; ++i)
        x_cmd[i] = from_.x[i] + from_.v[i] * tau + 0.5 * from_.a[i] * tau * tau;
    }
    last_j_ = std::min(j, n);
    last_cmd_ = x_cmd;
  }

  int ticks_per_step() const noexcept { return n_; }

 private:
  int n_;
  double dt_;
  StepTarget from_{}, to_{};
  bool have_to_ = false;
  double last_j_ = 0, j0_ = 0;  // last tick commanded; tick after which x_{k+1} arrived
  Vec6 last_cmd_{}, c0_{};    // the commands at those ticks
};

// Brings the actuators from where they are to rest (zero stroke) after a
// hold, along a straight line in stroke space with a trapezoidal speed
// profile: the actuator with the farthest to go moves at most v_max and
// accelerates at most a_max; the others move proportionally slower. Never a
// step: this is what an interlock, an abort or a lost numsub ends in.
// It begins from the command's velocity v0 (per actuator, m/s): first a stop
// along the direction of motion, each actuator decelerating uniformly so that
// all stop together after `hold_s` (sooner if an actuator would otherwise
// pass its stroke `limit`: the stop never leaves the limits), travelling
// v0 T / 2; then the ramp. The stop's deceleration is |v0| / T, the test's
// own speed over the hold time. Zero v0 holds `hold_s` still first (a limit
// trip: never go on towards the limit).
// The profile is one in continuous time, stretched to end exactly on a tick
// and sampled: the per-tick differences of a sampled profile are averages
// of its velocity and acceleration, so they keep the bounds, and the last
// tick lands on zero at zero speed (no residual stop).
class RampDown {
 public:
  void start(const Vec6& from, double hold_s, double v_max, double a_max, double dt,
             const Vec6& v0 = Vec6{}, const Vec6& limit = Vec6{1e9, 1e9, 1e9, 1e9, 1e9, 1e9}) noexcept {
    // The stop: x_i(t) = from_i + v0_i t - v0_i t^2 / (2 T), over T ticks.
    double v_top = 0.0;
    for (double v : v0) v_top = std::max(v_top, std::abs(v));
    double t_stop = v_top > 0.0 ? hold_s : 0.0;
    for (int i = 0; i < 6; ++i) {
      if (v0[i] == 0.0) continue;
      const double room = v0[i] > 0.0 ? limit[i] - from[i] : limit[i] + from[i];
      t_stop = std::min(t_stop, std::max(0.0, 2.0 * room / std::abs(v0[i])));
    }
    stop_ticks_ = static_cast<long>(std::floor(t_stop / dt + 1e-9));
    stop_from_ = from;
    v0_ = v0;
    stop_t_ = static_cast<double>(stop_ticks_) * dt;
    if (stop_ticks_ == 0) v0_ = Vec6{};  // no room or no motion: hold still
    Vec6 rest = from;
    for (int i = 0; i < 6; ++i) rest[i] += 0.5 * v0[i] * stop_t_;
    from_ = rest;
    distance_ = 0.0;
    for (double f : from_) distance_ = std::max(distance_, std::abs(f));
    hold_ticks_ = std::max(0L, static_cast<long>(std::ceil(hold_s / dt)) - stop_ticks_);
    stop_i_ = 0;
    v_ = std::min(v_max, std::sqrt(a_max * distance_));  // triangular when short
    a_ = a_max;
    const double t_acc = v_ > 0.0 ? v_ / a_ : 0.0;
    const double d_acc = 0.5 * v_ * t_acc;
    t_acc_ = t_acc;
    t_cruise_ = v_ > 0.0 ? std::max(0.0, (distance_ - 2.0 * d_acc) / v_) : 0.0;
    const double total = 2.0 * t_acc + t_cruise_;
    ticks_ = std::max(1L, static_cast<long>(std::ceil(total / dt - 1e-9)));
    stretch_ = total > 0.0 ? total / (static_cast<double>(ticks_) * dt) : 1.0;  // <= 1: slower
    dt_ = dt;
    i_ = 0;
    active_ = true;
  }
  bool active() const noexcept { return active_; }

  // Command for the next tick; false once at rest (out is then zero).
  bool next(Vec6& out) noexcept {
    if (!active_) {
      out.fill(0.0);
      return false;
    }
    if (stop_i_ < stop_ticks_) {
      ++stop_i_;
      const double t = static_cast<double>(stop_i_) * dt_;
      for (int i = 0; i < 6; ++i) out[i] = stop_from_[i] + v0_[i] * t - 0.5 * v0_[i] / stop_t_ * t * t;
      if (stop_i_ == stop_ticks_) out = from_;  // exactly where the ramp starts
      return true;
    }
    if (hold_ticks_ > 0) {
      --hold_ticks_;
      out = from_;
      return true;
    }
    ++i_;
    const double travelled = i_ >= ticks_ ? distance_ : position(static_cast<double>(i_) * dt_ * stretch_);
    const double s = distance_ > 0.0 ? 1.0 - travelled / distance_ : 0.0;
    for (int i = 0; i < 6; ++i) out[i] = from_[i] * s;
    if (i_ >= ticks_) active_ = false;
    return true;
  }

 private:
  // Distance covered after time t of the unstretched trapezoid.
  double position(double t) const noexcept {
    const double d_acc = 0.5 * a_ * t_acc_ * t_acc_;
    if (t <= t_acc_) return 0.5 * a_ * t * t;
    if (t <= t_acc_ + t_cruise_) return d_acc + v_ * (t - t_acc_);
    const double td = std::min(t - t_acc_ - t_cruise_, t_acc_);
    return std::min(distance_, d_acc + v_ * t_cruise_ + v_ * td - 0.5 * a_ * td * td);
  }

  // Where the actuators stop after the ramp from v0 (the ramp's start).
 public:
  const Vec6& rest_point() const noexcept { return from_; }

 private:
  Vec6 from_{}, stop_from_{}, v0_{};
  double stop_t_ = 0.0;
  long stop_ticks_ = 0, stop_i_ = 0;
  double distance_ = 0.0, v_ = 0.0, a_ = 0.0, dt_ = 0.0, t_acc_ = 0.0, t_cruise_ = 0.0, stretch_ = 1.0;
  long hold_ticks_ = 0, ticks_ = 0, i_ = 0;
  bool active_ = false;
};

enum class LimitCheck { ok, non_finite, stroke_limit };

// Checks the strokes against +-limit; returns the first violation and its
// actuator index. A command past a limit is never sent (no silent clipping).
inline LimitCheck check_strokes(const Vec6& strokes, const Vec6& limit, int& index) noexcept {
  for (int i = 0; i < 6; ++i) {
    index = i;
    if (!std::isfinite(strokes[i])) return LimitCheck::non_finite;
    if (std::abs(strokes[i]) > limit[i]) return LimitCheck::stroke_limit;
  }
  index = -1;
  return LimitCheck::ok;
}

}  // namespace marths::controller
