// Tracking metrics of a test, as pure functions over recorded signals.
#pragma once

#include <span>

namespace marths::metrics {

// Paper Eq. (5): sqrt(sum (meas - target)^2 / sum target^2) * 100 %.
// Returns 0 for an all-zero target with zero error, +inf for a zero target
// with non-zero error.
double rms_error_pct(std::span<const double> meas, std::span<const double> target);

// max |meas - target| / max |target| * 100 %.
double peak_error_pct(std::span<const double> meas, std::span<const double> target);

// The lag (s) at which the cross-correlation of meas against target is
// largest, searched over [0, max_lag_s], refined between samples by a
// parabola through the peak and its neighbours (the RTHS benchmark's J1).
// Positive: meas lags target.
double delay_s(std::span<const double> meas, std::span<const double> target, double dt,
               double max_lag_s = 0.1);

}  // namespace marths::metrics
