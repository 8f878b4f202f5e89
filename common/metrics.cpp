#include "common/metrics.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace marths::metrics {
namespace {
void same_size(std::span<const double> a, std::span<const double> b) {
  if (a.size() != b.size()) throw std::invalid_argument("metrics: signals differ in length");
}
}  // namespace

double rms_error_pct(std::span<const double> meas, std::span<const double> target) {
  same_size(meas, target);
  double num = 0.0, den = 0.0;
  for (std::size_t i = 0; i < meas.size(); ++i) {
    const double e = meas[i] - target[i];
    num += e * e;
    den += target[i] * target[i];
  }
  if (den == 0.0) return num == 0.0 ? 0.0 : std::numeric_limits<double>::infinity();
  return std::sqrt(num / den) * 100.0;
}

std::vector<std::pair<std::size_t, std::size_t>> windows(std::size_t n, std::size_t window) {
  if (window == 0) throw std::invalid_argument("metrics::windows: the window must hold at least one sample");
  std::vector<std::pair<std::size_t, std::size_t>> w;
  for (std::size_t b = 0; b < n; b += window) w.emplace_back(b, std::min(n, b + window));
  if (w.size() > 1 && 2 * (w.back().second - w.back().first) < window) {
    w[w.size() - 2].second = n;
    w.pop_back();
  }
  return w;
}

std::vector<double> windowed_rms_error_pct(std::span<const double> meas, std::span<const double> target,
                                           std::size_t window) {
  same_size(meas, target);
  std::vector<double> out;
  for (const auto& [b, e] : windows(meas.size(), window))
    out.push_back(rms_error_pct(meas.subspan(b, e - b), target.subspan(b, e - b)));
  return out;
}

double rms(std::span<const double> x) {
  if (x.empty()) return 0.0;
  double s = 0.0;
  for (double v : x) s += v * v;
  return std::sqrt(s / static_cast<double>(x.size()));
}

std::vector<double> windowed_rms(std::span<const double> x, std::size_t window) {
  std::vector<double> out;
  for (const auto& [b, e] : windows(x.size(), window)) out.push_back(rms(x.subspan(b, e - b)));
  return out;
}

double peak_error_pct(std::span<const double> meas, std::span<const double> target) {
  same_size(meas, target);
  double emax = 0.0, tmax = 0.0;
  for (std::size_t i = 0; i < meas.size(); ++i) {
    emax = std::max(emax, std::abs(meas[i] - target[i]));
    tmax = std::max(tmax, std::abs(target[i]));
  }
  if (tmax == 0.0) return emax == 0.0 ? 0.0 : std::numeric_limits<double>::infinity();
  return emax / tmax * 100.0;
}

double delay_s(std::span<const double> meas, std::span<const double> target, double dt,
               double max_lag_s) {
  same_size(meas, target);
  if (!(dt > 0.0)) throw std::invalid_argument("metrics::delay_s: dt must be > 0");
  const auto n = meas.size();
  const auto max_lag = std::min<std::size_t>(static_cast<std::size_t>(max_lag_s / dt), n ? n - 1 : 0);
  if (n < 3) return 0.0;
  auto corr = [&](std::size_t lag) {
    double s = 0.0;
    for (std::size_t i = 0; i + lag < n; ++i) s += meas[i + lag] * target[i];
    return s;
  };
  std::size_t best = 0;
  double best_c = corr(0);
  for (std::size_t lag = 1; lag <= max_lag; ++lag) {
    const double c = corr(lag);
    if (c > best_c) {
      best_c = c;
      best = lag;
    }
  }
  double frac = 0.0;
  if (best > 0 && best < max_lag) {
    const double cm = corr(best - 1), cp = corr(best + 1);
    const double den = cm - 2.0 * best_c + cp;
    if (den < 0.0) frac = 0.5 * (cm - cp) / den;
  }
  return (static_cast<double>(best) + frac) * dt;
}

double normalised_rms_pct(std::span<const double> meas, std::span<const double> ref) {
  same_size(meas, ref);
  const auto n = meas.size();
  if (n == 0) return 0.0;
  double me = 0.0, mr = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    me += meas[i] - ref[i];
    mr += ref[i];
  }
  me /= static_cast<double>(n);
  mr /= static_cast<double>(n);
  double se = 0.0, sr = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double e = meas[i] - ref[i] - me, r = ref[i] - mr;
    se += e * e;
    sr += r * r;
  }
  if (sr == 0.0) return se == 0.0 ? 0.0 : std::numeric_limits<double>::infinity();
  return std::sqrt(se / sr) * 100.0;
}

double benchmark_j1_ms(std::span<const double> meas, std::span<const double> ref, double dt, int max_lag) {
  same_size(meas, ref);
  if (!(dt > 0.0) || !std::isfinite(dt)) throw std::invalid_argument("metrics::benchmark_j1_ms: dt must be > 0");
  if (max_lag < 0) throw std::invalid_argument("metrics::benchmark_j1_ms: max_lag must be >= 0");
  const auto n = meas.size();
  std::size_t best = 0;
  double best_c = -std::numeric_limits<double>::infinity();
  for (std::size_t lag = 0; lag <= static_cast<std::size_t>(max_lag) && lag < n; ++lag) {
    double c = 0.0;
    for (std::size_t i = 0; i + lag < n; ++i) c += meas[i + lag] * ref[i];
    if (c > best_c) {
      best_c = c;
      best = lag;
    }
  }
  return std::round(static_cast<double>(best) * dt * 1e4) / 10.0;
}

BenchmarkJ benchmark_j(std::span<const double> x_m, std::span<const double> x_t,
                       const std::array<std::span<const double>, 3>& hybrid,
                       const std::array<std::span<const double>, 3>& reference, double dt) {
  BenchmarkJ j{};
  j[0] = benchmark_j1_ms(x_m, x_t, dt);
  j[1] = normalised_rms_pct(x_m, x_t);
  j[2] = peak_error_pct(x_m, x_t);
  j[3] = normalised_rms_pct(hybrid[0], reference[0]);
  j[4] = peak_error_pct(hybrid[0], reference[0]);
  j[5] = normalised_rms_pct(hybrid[1], reference[1]);
  j[6] = normalised_rms_pct(hybrid[2], reference[2]);
  j[7] = peak_error_pct(hybrid[1], reference[1]);
  j[8] = peak_error_pct(hybrid[2], reference[2]);
  return j;
}

}  // namespace marths::metrics
