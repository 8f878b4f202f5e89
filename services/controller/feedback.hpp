// The feedback block of the controller's loop (controller.compensation
// ff+fb): marths design's LQG/LTR compensator on the Cartesian tracking
// error, read from its controller file (common/formats/controller_file.hpp),
// run at the control rate.
//
// Ports: in  e = r - x_meas, with x_meas the scan of this tick (the answer
//            to the previous command) and r the target that command was for;
//        out u, added to the feedforward's x_cmd.
// State: xi (the prior estimate of the error state), z (the integral of e),
// xf (the roll-off's state; none without one).
// Per tick (update):
//   xh = xi + M (e - C xi);  v = clamp(g (Kx xh + Kz z), +-a limit)   (g, a: the operator's)
//   xi = Ad xh - Bd v        the applied (limited) v: anti-windup 1
//   z += dt e                unless a DOF is at its limit: anti-windup 2
//   u = Cf xf + Df v;  xf = Af xf + Bf v    the roll-off (u = v without)
// update() is noexcept and allocates nothing (the matrices and work
// vectors are sized in the constructor); it counts the ticks spent at the
// limit, which the node reports from its status thread.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <filesystem>
#include <vector>

#include "services/controller/controller_model.hpp"

namespace marths::formats {
struct FeedbackGains;  // common/formats/controller_file.hpp
}

namespace marths::controller {

class Feedback {
 public:
  Feedback() = default;  // inactive: u = 0
  // Throws if the sizes do not agree or dt is not the controller's period
  // (control_dt), naming both.
  Feedback(const formats::FeedbackGains& m, double control_dt);
  // Moved into the controller's loop at configure time, before any tick
  // (the counter is not yet read by another thread).
  Feedback(Feedback&& o) noexcept;
  Feedback& operator=(Feedback&&) = delete;

  bool active() const noexcept { return n_ > 0; }
  int states() const noexcept { return n_; }

  // One tick: e in, u out (both SI, Cartesian). Real-time safe. The
  // operator's tunables: `gain` scales v before the limit, `authority` the
  // limit (fractions, 0..1; the controller ramps them). The estimator is
  // told the v applied, so it stays right at any scale; the integral is
  // frozen at gain 0 (nothing would unwind it).
  void update(const Vec6& e, Vec6& u, double gain = 1.0, double authority = 1.0) noexcept;

  // Forget the state (a new test).
  void reset() noexcept;

  // Ticks with at least one DOF at its limit, since the start.
  std::uint64_t limited_ticks() const noexcept { return limited_ticks_.load(std::memory_order_relaxed); }
  const Vec6& limit() const noexcept { return limit_; }
  const Vec6& integral() const noexcept { return z_; }

 private:
  int n_ = 0, nf_ = 0;
  double dt_ = 0;
  // Row-major dense matrices.
  std::vector<double> ad_, bd_, c_, m_, kx_, kz_;
  std::vector<double> af_, bf_, cf_, df_;
  std::vector<double> xi_, xh_, xf_, xf_next_;
  Vec6 z_{}, limit_{};
  std::atomic<std::uint64_t> limited_ticks_{0};
};

// From controller.compensation and controller.model: active for ff+fb
// (the model must then be a marths design file with a feedback section).
Feedback make_feedback(const std::string& mode, const std::filesystem::path& model, double control_dt);

}  // namespace marths::controller
