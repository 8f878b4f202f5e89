// The controller's pure parts: target interpolation and prediction between
// simulation steps, and the command limits. No DDS, no clock.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>

namespace marths::controller {

using Vec6 = std::array<double, 6>;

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

  // Command for tick j (1..N) of the interval; j may repeat N (hold).
  void command(int j, Vec6& x_cmd) noexcept {
    if (have_to_) {
      const double s = j >= n_ ? 1.0 : static_cast<double>(j - j0_) / (n_ - j0_);
      for (int i = 0; i < 6; ++i) x_cmd[i] = c0_[i] + s * (to_.x[i] - c0_[i]);
    } else {
      const double tau = static_cast<double>(std::min(j, n_)) / n_ * dt_;
      for (int i = 0; i < 6; ++i)
        x_cmd[i] = from_.x[i] + from_.v[i] * tau + 0.5 * from_.a[i] * tau * tau;
    }
    last_j_ = std::min(j, n_);
    last_cmd_ = x_cmd;
  }

  int ticks_per_step() const noexcept { return n_; }

 private:
  int n_;
  double dt_;
  StepTarget from_{}, to_{};
  bool have_to_ = false;
  int last_j_ = 0, j0_ = 0;   // last tick commanded; tick after which x_{k+1} arrived
  Vec6 last_cmd_{}, c0_{};    // the commands at those ticks
};

// Brings the actuators from where they are to rest (zero stroke) after a
// hold, along a straight line in stroke space with a trapezoidal speed
// profile: the actuator with the farthest to go moves at most v_max and
// accelerates at most a_max; the others move proportionally slower. Never a
// step: this is what an interlock, an abort or a lost numsub ends in.
class RampDown {
 public:
  void start(const Vec6& from, double hold_s, double v_max, double a_max, double dt) noexcept {
    from_ = from;
    distance_ = 0.0;
    for (double f : from) distance_ = std::max(distance_, std::abs(f));
    hold_ticks_ = static_cast<long>(std::ceil(hold_s / dt));
    v_max_ = v_max;
    a_max_ = a_max;
    dt_ = dt;
    travelled_ = 0.0;
    speed_ = 0.0;
    active_ = true;
  }
  bool active() const noexcept { return active_; }

  // Command for the next tick; false once at rest (out is then zero).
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
    const double remaining = distance_ - travelled_;
    // Decelerate when the stopping distance reaches what is left.
    if (speed_ * speed_ / (2.0 * a_max_) >= remaining) {
      speed_ = std::max(speed_ - a_max_ * dt_, a_max_ * dt_);
    } else {
      speed_ = std::min(speed_ + a_max_ * dt_, v_max_);
    }
    travelled_ = std::min(distance_, travelled_ + speed_ * dt_);
    const double s = distance_ > 0.0 ? 1.0 - travelled_ / distance_ : 0.0;
    for (int i = 0; i < 6; ++i) out[i] = from_[i] * s;
    if (travelled_ >= distance_) active_ = false;
    return true;
  }

 private:
  Vec6 from_{};
  double distance_ = 0.0, v_max_ = 0.0, a_max_ = 0.0, dt_ = 0.0, travelled_ = 0.0, speed_ = 0.0;
  long hold_ticks_ = 0;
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
