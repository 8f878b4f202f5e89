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
