#include "common/excitation.hpp"
#include "common/fft.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <numbers>
#include <random>

#include <fmt/format.h>

#include "common/lbcb_geometry.hpp"
#include "common/lbcb_kinematics.hpp"

namespace marths::sysid {
namespace {

constexpr const char* kDof[6] = {"x", "y", "z", "rx", "ry", "rz"};

}  // namespace

void ExcitationParams::validate() const {
  auto fail = [](const std::string& field, const std::string& what) {
    throw ConfigError(fmt::format("sysid.{}: {}", field, what));
  };
  if (!(rate_hz > 0.0) || !std::isfinite(rate_hz)) fail("rate", fmt::format("{:g} Hz must be > 0", rate_hz));
  if (!(band_high_hz > band_low_hz)) {
    fail("band_high", fmt::format("{:g} Hz must be above band_low {:g} Hz", band_high_hz, band_low_hz));
  }
  if (band_high_hz >= 0.5 * rate_hz) {
    fail("band_high", fmt::format("{:g} Hz must be below half the simulation rate ({:g} Hz)", band_high_hz, 0.5 * rate_hz));
  }
  if (!(duration_s > 2.0 * fade_s)) {
    fail("duration", fmt::format("{:g} s must be longer than both fades ({:g} s each)", duration_s, fade_s));
  }
  if (duration_s * band_low_hz < 1.0 && band_low_hz > 0.0) {
    fail("band_low", fmt::format("{:g} Hz is below one cycle in the {:g} s record", band_low_hz, duration_s));
  }
  for (int d = 0; d < 6; ++d) {
    if (!(rms[d] >= 0.0) || !std::isfinite(rms[d])) fail(fmt::format("rms[{}]", d), fmt::format("{:g} must be >= 0", rms[d]));
  }
}

ExcitationParams excitation_params(const TestDefinition& t) {
  ExcitationParams p;
  p.rate_hz = t.sim_rate_hz;
  p.duration_s = t.sysid.duration_s;
  p.band_low_hz = t.sysid.band_low_hz;
  p.band_high_hz = t.sysid.band_high_hz;
  p.rms = t.sysid.rms;
  p.fade_s = t.sysid.fade_s;
  p.seed = t.sysid.seed;
  return p;
}

Excitation make_excitation(const ExcitationParams& p) {
  p.validate();
  const auto n = static_cast<int>(std::lround(p.duration_s * p.rate_hz)) + 1;
  // The transform runs over n samples; the record is periodic in n, and the
  // fades make it and its derivatives vanish at both ends.
  RealFft fft(n);
  const int bins = n / 2 + 1;
  const double df = p.rate_hz / n;
  Excitation e;
  e.dt = 1.0 / p.rate_hz;
  e.x.assign(static_cast<std::size_t>(n), Vec6{});
  e.v.assign(static_cast<std::size_t>(n), Vec6{});
  e.a.assign(static_cast<std::size_t>(n), Vec6{});
  const int fade_n = static_cast<int>(std::lround(p.fade_s * p.rate_hz));
  auto taper = [&](int k) {
    if (fade_n <= 0) return 1.0;
    const int from_end = std::min(k, n - 1 - k);
    if (from_end >= fade_n) return 1.0;
    return 0.5 * (1.0 - std::cos(std::numbers::pi * from_end / fade_n));
  };
  std::vector<double> signal(static_cast<std::size_t>(n));
  for (int d = 0; d < 6; ++d) {
    std::mt19937_64 rng(p.seed * 6 + static_cast<std::uint64_t>(d));
    std::normal_distribution<double> normal(0.0, 1.0);
    for (int k = 0; k < n; ++k) fft.time()[k] = normal(rng);
    fft.forward();
    for (int b = 0; b < bins; ++b) {
      const double f = b * df;
      if (f < p.band_low_hz || f > p.band_high_hz || b == 0) fft.freq()[b] = 0.0;
    }
    fft.backward();
    double ss = 0.0;
    for (int k = 0; k < n; ++k) ss += fft.time()[k] * fft.time()[k];
    const double rms = std::sqrt(ss / n);
    const double scale = rms > 0.0 ? p.rms[d] / rms : 0.0;
    for (int k = 0; k < n; ++k) signal[static_cast<std::size_t>(k)] = fft.time()[k] * scale * taper(k);
    // Spectral derivatives of the faded record.
    for (int k = 0; k < n; ++k) fft.time()[k] = signal[static_cast<std::size_t>(k)];
    fft.forward();
    std::vector<std::complex<double>> spec(fft.freq(), fft.freq() + bins);
    for (int order = 1; order <= 2; ++order) {
      for (int b = 0; b < bins; ++b) {
        const std::complex<double> jw(0.0, 2.0 * std::numbers::pi * b * df);
        // The Nyquist bin of an even length has no derivative of its own.
        fft.freq()[b] = (n % 2 == 0 && b == n / 2) ? 0.0 : spec[static_cast<std::size_t>(b)] * std::pow(jw, order) / static_cast<double>(n);
      }
      fft.backward();
      for (int k = 0; k < n; ++k) (order == 1 ? e.v : e.a)[static_cast<std::size_t>(k)][d] = fft.time()[k];
    }
    for (int k = 0; k < n; ++k) {
      e.x[static_cast<std::size_t>(k)][d] = signal[static_cast<std::size_t>(k)];
      e.peak[d] = std::max(e.peak[d], std::abs(signal[static_cast<std::size_t>(k)]));
    }
  }
  return e;
}

void check_limits(const Excitation& e, const TestDefinition& t, double fraction) {
  for (int d = 0; d < 6; ++d) {
    if (e.peak[d] > fraction * t.controller.pose_limit[d]) {
      throw ConfigError(fmt::format(
          "{}: sysid.rms[{}] ({}) {:.6g} gives a peak command of {:.6g}, above {:g} % of controller.pose_limit "
          "{:.6g} (m or rad): lower the amplitude",
          t.file.string(), d, kDof[d], t.sysid.rms[d], e.peak[d], 100.0 * fraction, t.controller.pose_limit[d]));
    }
  }
  // The controller's velocity interlock (controller.velocity_limit) acts on
  // the strokes (axis: on the pose itself); check their speed between steps.
  const double rate = t.sim_rate_hz;
  auto check_speed = [&](const std::string& what, double speed) {
    if (speed > fraction * t.controller.velocity_limit) {
      throw ConfigError(fmt::format(
          "{}: the sysid excitation (sysid.rms) moves {} at {:.6g} m/s, above {:g} % of controller.velocity_limit "
          "{:.6g} m/s: lower the amplitude or sysid.band_high",
          t.file.string(), what, speed, 100.0 * fraction, t.controller.velocity_limit));
    }
  };
  if (t.plant.model != "lbcb") {  // axis: the strokes are the pose itself
    for (std::size_t k = 1; k < e.x.size(); ++k)
      for (int d = 0; d < 6; ++d) check_speed(kDof[d], std::abs(e.x[k][d] - e.x[k - 1][d]) * rate);
    return;
  }
  const lbcb::Geometry nominal = lbcb::load_pin_file(t.plant.lbcb.pins.string());
  const lbcb::LbcbKinematics kin(nominal, lbcb::string_pots_along_axes(nominal, t.plant.lbcb.string_pot_offset));
  Vec6 peak{}, peak_speed{};
  lbcb::Vec6 previous{};
  for (std::size_t k = 0; k < e.x.size(); ++k) {
    lbcb::Vec6 s{};
    kin.inverse(e.x[k], s);
    for (int i = 0; i < 6; ++i) {
      peak[i] = std::max(peak[i], std::abs(s[i]));
      if (k > 0) peak_speed[i] = std::max(peak_speed[i], std::abs(s[i] - previous[i]) * rate);
    }
    previous = s;
  }
  static const char* kLeg[6] = {"X1", "X2", "Y1", "Z1", "Z2", "Z3"};
  for (int i = 0; i < 6; ++i) {
    if (peak[i] > fraction * t.controller.stroke_limit[i]) {
      throw ConfigError(fmt::format(
          "{}: the sysid excitation (sysid.rms) drives actuator {} to a stroke of {:.6g} m, above {:g} % of "
          "controller.stroke_limit {:.6g} m: lower the amplitude",
          t.file.string(), kLeg[i], peak[i], 100.0 * fraction, t.controller.stroke_limit[i]));
    }
    check_speed(std::string("actuator ") + kLeg[i], peak_speed[i]);
  }
}

}  // namespace marths::sysid
