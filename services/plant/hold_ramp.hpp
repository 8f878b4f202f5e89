// After a fault at the physical end (a lost or interlocked real-time target):
// hold the last command, then bring every actuator to rest (zero stroke)
// along a straight line in stroke space with a trapezoidal speed profile, the
// farthest actuator at most v_max and a_max, the others proportionally
// slower. Never a step. A pure block: start() fixes it, next() samples it
// once per control tick. Real-time safe.
#pragma once

#include <algorithm>
#include <cmath>

#include "common/vec6.hpp"

namespace marths::plant {

class HoldRamp {
 public:
  // Throws nothing; non-positive bounds make the ramp a hold forever, which
  // the configuration's checks rule out (they are strictly positive).
  void start(const Vec6& from, double hold_s, double v_max, double a_max, double dt) noexcept {
    from_ = from;
    distance_ = 0.0;
    for (double f : from) distance_ = std::max(distance_, std::abs(f));
    hold_ticks_ = static_cast<long>(std::ceil(hold_s / dt - 1e-9));
    v_ = std::min(v_max, std::sqrt(a_max * distance_));  // triangular when short
    a_ = a_max;
    t_acc_ = v_ > 0.0 ? v_ / a_ : 0.0;
    t_cruise_ = v_ > 0.0 ? std::max(0.0, (distance_ - v_ * t_acc_) / v_) : 0.0;
    const double total = 2.0 * t_acc_ + t_cruise_;
    ticks_ = std::max(1L, static_cast<long>(std::ceil(total / dt - 1e-9)));
    // Stretched to end on a tick: a little slower, never faster.
    stretch_ = total > 0.0 ? total / (static_cast<double>(ticks_) * dt) : 1.0;
    dt_ = dt;
    i_ = 0;
    active_ = true;
  }
  bool active() const noexcept { return active_; }
  bool at_rest() const noexcept { return !active_ && started(); }
  bool started() const noexcept { return dt_ > 0.0; }

  // The command of the next tick; false once at rest (out is then zero).
  bool next(Vec6& out) noexcept {
    if (!active_) {
      out.fill(0.0);
      return false;
    }
    if (hold_ticks_ > 0) {
      --hold_ticks_;
      out = from_;
      return true;
    }
    ++i_;
    const double d = i_ >= ticks_ ? distance_ : travelled(static_cast<double>(i_) * dt_ * stretch_);
    const double s = distance_ > 0.0 ? 1.0 - d / distance_ : 0.0;
    for (int i = 0; i < 6; ++i) out[i] = from_[i] * s;
    if (i_ >= ticks_) active_ = false;
    return true;
  }

 private:
  double travelled(double t) const noexcept {
    const double d_acc = 0.5 * a_ * t_acc_ * t_acc_;
    if (t <= t_acc_) return 0.5 * a_ * t * t;
    if (t <= t_acc_ + t_cruise_) return d_acc + v_ * (t - t_acc_);
    const double td = std::min(t - t_acc_ - t_cruise_, t_acc_);
    return std::min(distance_, d_acc + v_ * t_cruise_ + v_ * td - 0.5 * a_ * td * td);
  }

  Vec6 from_{};
  double distance_ = 0.0, v_ = 0.0, a_ = 0.0, t_acc_ = 0.0, t_cruise_ = 0.0, stretch_ = 1.0, dt_ = 0.0;
  long hold_ticks_ = 0, ticks_ = 0, i_ = 0;
  bool active_ = false;
};

}  // namespace marths::plant
