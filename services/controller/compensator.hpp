// The compensator block of the controller's loop: what x_cmd becomes once
// the interpolator has formed it from the targets. `none` leaves it;
// `feedforward` replaces it by G0 x + G1 v + G2 a + G3 j (marths design's
// inverse of the identified model, services/design/feedforward.hpp) with x,
// v, a of the target at this tick and j the target's jerk over the step.
// Real-time part (apply) noexcept and without allocation; the limits stay
// where they are, after it (pose and stroke checks: a compensated command
// past a limit trips the interlock, as any other).
#pragma once

#include <array>
#include <filesystem>
#include <string>

#include "services/controller/controller_model.hpp"

namespace marths::design {
struct Feedforward;
}

namespace marths::controller {

class Compensator {
 public:
  Compensator() = default;  // none: x_cmd unchanged
  // G[k] row-major, k = 0..order; sim_dt: the step the jerk is differenced over.
  Compensator(const design::Feedforward& ff, double sim_dt);

  bool active() const noexcept { return active_; }

  // x_cmd = sum_k G[k] d^k x/dt^k from the target's x, v, a and jerk.
  void apply(const Vec6& x, const Vec6& v, const Vec6& a, const Vec6& jerk, Vec6& x_cmd) const noexcept {
    const Vec6* d[4] = {&x, &v, &a, &jerk};
    for (int i = 0; i < 6; ++i) {
      double u = 0.0;
      for (int k = 0; k <= order_; ++k) {
        const std::array<double, 36>& g = g_[static_cast<std::size_t>(k)];
        for (int c = 0; c < 6; ++c) u += g[static_cast<std::size_t>(i * 6 + c)] * (*d[k])[static_cast<std::size_t>(c)];
      }
      x_cmd[static_cast<std::size_t>(i)] = u;
    }
  }

  // At tick j (1..N) of the interpolator's interval, x_cmd holding its
  // command for that tick: v and a interpolated like x (linearly from step
  // k to k+1, or by the interpolator's Taylor prediction while k+1 is
  // missing), the jerk (a_{k+1} - a_k)/dt over the step (0 while predicting).
  // j is fractional while a hold or resume changes the test's time rate.
  void apply(const TargetInterpolator& in, double j, Vec6& x_cmd) const noexcept {
    if (!active_) return;
    const double n = static_cast<double>(in.ticks_per_step());
    const double s = std::min(j, n) / n;
    const StepTarget& f = in.from();
    Vec6 v{}, a{}, jerk{};
    if (in.has_next()) {
      const StepTarget& t = in.next();
      for (int i = 0; i < 6; ++i) {
        v[i] = f.v[i] + s * (t.v[i] - f.v[i]);
        a[i] = f.a[i] + s * (t.a[i] - f.a[i]);
        jerk[i] = (t.a[i] - f.a[i]) / dt_;
      }
    } else {
      for (int i = 0; i < 6; ++i) {
        v[i] = f.v[i] + f.a[i] * s * dt_;
        a[i] = f.a[i];
      }
    }
    const Vec6 x = x_cmd;
    apply(x, v, a, jerk, x_cmd);
  }

 private:
  bool active_ = false;
  int order_ = 0;
  double dt_ = 1.0;
  std::array<std::array<double, 36>, 4> g_{};
};

// From the test definition's controller.compensation and controller.model
// (marths design's file or marths sysid's model.json). Throws naming the
// file and what is wrong with it.
Compensator make_compensator(const std::string& mode, const std::filesystem::path& model, double sim_dt);

}  // namespace marths::controller
