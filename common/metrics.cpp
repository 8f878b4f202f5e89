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

}  // namespace marths::metrics
