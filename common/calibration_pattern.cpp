#include "common/calibration_pattern.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>

#include <fmt/format.h>

namespace marths::calibrate {

std::array<double, 6> default_pattern_range() noexcept {
  const lbcb::Capacity c = lbcb::small_lbcb_capacity();
  constexpr double deg = std::numbers::pi / 180.0;
  return {0.6 * c.pose[0], 0.6 * c.pose[1], 0.6 * c.pose[2], 7.0 * deg, 7.0 * deg, 7.0 * deg};
}

std::vector<Vec6> random_pattern(int n, const std::array<double, 6>& half_range, std::uint64_t seed,
                                 const lbcb::LbcbKinematics& kin, const lbcb::Capacity& capacity,
                                 double stroke_fraction) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Vec6> out;
  out.reserve(static_cast<std::size_t>(std::max(n, 0)));
  long tries = 0;
  while (static_cast<int>(out.size()) < n) {
    if (++tries > 1000L * n) {
      throw std::runtime_error("random_pattern: too few poses within the stroke limits");
    }
    Vec6 q{};
    for (int j = 0; j < 6; ++j) q[j] = half_range[j] * u(rng);
    Vec6 s{};
    kin.inverse(q, s);
    bool ok = true;
    for (int i = 0; i < 6; ++i) ok = ok && std::abs(s[i]) <= stroke_fraction * capacity.stroke[i];
    if (ok) out.push_back(q);
  }
  return out;
}

PassPoses pass_poses(const TestDefinition& t, const std::string& pass) {
  if (pass != "fit" && pass != "validation") {
    throw ConfigError(fmt::format("{}: calibration.pass '{}': no pattern (fit or validation)", t.file.string(), pass));
  }
  const lbcb::Geometry nominal = lbcb::load_pin_file(t.plant.lbcb.pins.string());
  const lbcb::LbcbKinematics kin(nominal, lbcb::string_pots_along_axes(nominal, t.plant.lbcb.string_pot_offset));
  const auto range = default_pattern_range();
  PassPoses p;
  p.poses = random_pattern(t.calibration.validation_poses, range, t.calibration.seed + 1, kin,
                           lbcb::small_lbcb_capacity());
  p.validation_count = static_cast<int>(p.poses.size());
  if (pass == "fit") {
    const auto fit = random_pattern(t.calibration.fit_poses, range, t.calibration.seed, kin, lbcb::small_lbcb_capacity());
    p.poses.insert(p.poses.end(), fit.begin(), fit.end());
  }
  return p;
}

QuasiStaticPath quasi_static_path(const std::vector<Vec6>& poses, const TestDefinition& t) {
  const double fs = t.sim_rate_hz;
  const auto n_ramp = static_cast<std::uint64_t>(std::max(1.0, std::ceil(t.calibration.ramp_s * fs)));
  const auto n_hold = static_cast<std::uint64_t>(std::max(1.0, std::ceil(t.calibration.settle_s * fs)));
  // The window ends this long before the hold does: the controller's
  // interpolation and the loop lag the Targets by a few steps.
  const double margin_s = std::max(4.0 / fs, 4.0 / t.control_rate_hz);
  const double window_s = t.calibration.scans / t.control_rate_hz;
  if (window_s + margin_s > t.calibration.settle_s) {
    throw ConfigError(fmt::format("{}: calibration.settle {:g} s is shorter than its scan window ({} scans) and a "
                                  "margin of {:g} s",
                                  t.file.string(), t.calibration.settle_s, t.calibration.scans, margin_s));
  }
  QuasiStaticPath out;
  sysid::Excitation& e = out.path;
  e.dt = 1.0 / fs;
  const std::size_t total = 1 + (poses.size() + 1) * (n_ramp + n_hold);
  e.x.reserve(total);
  e.v.reserve(total);
  e.a.reserve(total);
  auto push = [&](const Vec6& x, const Vec6& v, const Vec6& a) {
    e.x.push_back(x);
    e.v.push_back(v);
    e.a.push_back(a);
    for (int d = 0; d < 6; ++d) e.peak[d] = std::max(e.peak[d], std::abs(x[d]));
  };
  push(Vec6{}, Vec6{}, Vec6{});
  Vec6 from{};
  const double T = static_cast<double>(n_ramp) / fs;
  auto leg = [&](const Vec6& to) {
    // x = from + (to - from)(1 - cos(pi s / T)) / 2 over the ramp, then held.
    for (std::uint64_t k = 1; k <= n_ramp; ++k) {
      const double s = static_cast<double>(k) / fs;
      const double w = std::numbers::pi / T;
      Vec6 x{}, v{}, a{};
      for (int d = 0; d < 6; ++d) {
        const double h = 0.5 * (to[d] - from[d]);
        x[d] = from[d] + h * (1.0 - std::cos(w * s));
        v[d] = h * w * std::sin(w * s);
        a[d] = h * w * w * std::cos(w * s);
      }
      if (k == n_ramp) {
        x = to;
        v = Vec6{};
        a = Vec6{};
      }
      push(x, v, a);
    }
    for (std::uint64_t k = 0; k < n_hold; ++k) push(to, Vec6{}, Vec6{});
    from = to;
  };
  for (const Vec6& q : poses) {
    PoseWindow w;
    w.target = q;
    w.ramp_start = e.x.size() - 1;
    leg(q);
    w.hold_start = w.ramp_start + n_ramp;
    w.hold_end = e.x.size() - 1;
    w.scan_end_s = static_cast<double>(w.hold_end) / fs - margin_s;
    w.scan_start_s = w.scan_end_s - window_s;
    out.windows.push_back(w);
  }
  leg(Vec6{});  // back to rest
  return out;
}

}  // namespace marths::calibrate
