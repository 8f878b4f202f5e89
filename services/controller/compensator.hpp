// The compensator block of the controller's loop: what x_cmd becomes once
// the interpolator has formed it from the targets. `none` leaves it;
// `feedforward` replaces it by G0 x + G1 v + G2 a + G3 j (marths design's
// inverse of the identified model, read from its controller file,
// common/formats/controller_file.hpp) with x, v, a of the target at this
// tick and j the target's jerk over the step.
// Real-time part (apply) noexcept and without allocation; the limits stay
// where they are, after it (pose and stroke checks: a compensated command
// past a limit trips the interlock, as any other).
#pragma once

#include <array>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <string>

#include "services/controller/controller_model.hpp"

namespace marths::formats {
struct Feedforward;  // common/formats/controller_file.hpp
}

namespace marths::controller {

class Compensator {
 public:
  Compensator() = default;  // none: x_cmd unchanged
  // G[k] row-major, k = 0..order; sim_dt: the step the jerk is differenced over.
  Compensator(const formats::Feedforward& ff, double sim_dt);

  // A first-order low-pass at lowpass_hz (0: off) on the target's a and j
  // before G2 and G3, run at the control tick. Why: numsub's a carries the
  // measured restoring force unfiltered (a = M^-1 (... - r_meas)), so G2 a
  // closes a loop command -> box -> load cells -> a -> command with no
  // integration in it; where the model's mass is small against the
  // platform's inertia and the box's high modes (the multi-axial case: rocking
  // and torsion about a corner) that loop grew at about 120 Hz and tripped
  // the velocity interlock. G2 a is a fraction of a percent of x at the
  // structure's frequencies, so the filter's lag there costs little.
  void set_lowpass(double lowpass_hz);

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
  // (const for its callers; the low-pass's state is the one thing it changes.)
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
    if (lowpass_hz_ > 0.0) {
      if (alpha_n_ != in.ticks_per_step()) {  // once: the tick is the step over ticks_per_step
        alpha_n_ = in.ticks_per_step();
        alpha_ = 1.0 - std::exp(-2.0 * std::numbers::pi * lowpass_hz_ * dt_ / n);
      }
      for (int i = 0; i < 6; ++i) {
        af_[i] += alpha_ * (a[i] - af_[i]);
        jf_[i] += alpha_ * (jerk[i] - jf_[i]);
      }
      a = af_;
      jerk = jf_;
    }
    v_last_ = v;
    a_last_ = a;
    const Vec6 x = x_cmd;
    apply(x, v, a, jerk, x_cmd);
  }

  // The target's velocity and acceleration of the last apply() (a after
  // the low-pass): the actuator-space adaptation's s' and s''
  // (adaptive_stroke.hpp) come from them, not from differenced measurements.
  const Vec6& target_velocity() const noexcept { return v_last_; }
  const Vec6& target_acceleration() const noexcept { return a_last_; }

 private:
  bool active_ = false;
  int order_ = 0;
  double dt_ = 1.0;
  std::array<std::array<double, 36>, 4> g_{};
  double lowpass_hz_ = 0.0;
  mutable double alpha_ = 1.0;
  mutable int alpha_n_ = 0;
  mutable Vec6 af_{}, jf_{};  // the filtered a and j (the target starts at rest)
  mutable Vec6 v_last_{}, a_last_{};
};

// From the test definition's controller.compensation and controller.model
// (marths design's file; for extrapolation also marths sysid's model.json).
// Throws naming the file and what is wrong with it. lowpass_hz:
// controller.derivative_lowpass.
Compensator make_compensator(const std::string& mode, const std::filesystem::path& model, double sim_dt,
                             double lowpass_hz = 0.0);

}  // namespace marths::controller
