// Tracking metrics of a test, as pure functions over recorded signals.
#pragma once

#include <array>
#include <cstddef>
#include <span>
#include <utility>
#include <vector>

namespace marths::metrics {

// Paper Eq. (5): sqrt(sum (meas - target)^2 / sum target^2) * 100 %.
// Returns 0 for an all-zero target with zero error, +inf for a zero target
// with non-zero error.
double rms_error_pct(std::span<const double> meas, std::span<const double> target);

// A record of n samples cut into consecutive windows of `window` samples,
// [0, w), [w, 2w), ...: each sample in exactly one. A remainder shorter
// than half a window joins the last window (no window is shorter than half
// of one); a record shorter than half a window is one window. As
// [begin, end) pairs; empty for n = 0. Throws for window = 0.
std::vector<std::pair<std::size_t, std::size_t>> windows(std::size_t n, std::size_t window);

// Eq. 5 in each of windows(n, window): rms_error_pct over the window's own
// samples, so each window is normalised by its own target.
std::vector<double> windowed_rms_error_pct(std::span<const double> meas, std::span<const double> target,
                                           std::size_t window);

// sqrt(mean x^2): of the whole signal (0 when empty), and of each window.
double rms(std::span<const double> x);
std::vector<double> windowed_rms(std::span<const double> x, std::size_t window);

// max |meas - target| / max |target| * 100 %.
double peak_error_pct(std::span<const double> meas, std::span<const double> target);

// The lag (s) at which the cross-correlation of meas against target is
// largest, searched over [0, max_lag_s], refined between samples by a
// parabola through the peak and its neighbours (the RTHS benchmark's J1).
// Positive: meas lags target.
double delay_s(std::span<const double> meas, std::span<const double> target, double dt,
               double max_lag_s = 0.1);

// ---- The RTHS benchmark's evaluation criteria (Silva et al. 2020, its
// F4_evaluation.m; data/rths_benchmark/README.distributed.md) ----

// std(meas - ref) / std(ref) * 100 %, std about each signal's own mean (the
// normalisation of J2, J4, J6, J7; N or N - 1 cancels). 0 for a constant ref
// with a constant error, +inf for a constant ref otherwise.
double normalised_rms_pct(std::span<const double> meas, std::span<const double> ref);

// J1: the lag k (0..max_lag samples) at which sum_n meas[n + k] ref[n] is
// largest, as a time in ms rounded to 0.1 ms. A whole number of samples:
// dt is its resolution (the benchmark's 1/4096 s; the record's step here).
double benchmark_j1_ms(std::span<const double> meas, std::span<const double> ref, double dt,
                       int max_lag = 49);

// J1..J9 of one run, index 0 = J1. The floors' displacements relative to
// the ground, floor 1 first:
//   x_m, x_t   the specimen's measured displacement and its target
//              (numsub's floor 1 of the step the measurement answers)
//   hybrid     the hybrid result (numsub's floors)
//   reference  the whole structure, unpartitioned
// J1 delay x_m vs x_t (ms); J2 normalised RMS of x_m - x_t, J3 its peak
// ratio (%); J4 / J5 the same for hybrid floor 1 vs the reference's, J6 / J7
// normalised RMS of floors 2 and 3, J8 / J9 their peak ratios (%).
using BenchmarkJ = std::array<double, 9>;
BenchmarkJ benchmark_j(std::span<const double> x_m, std::span<const double> x_t,
                       const std::array<std::span<const double>, 3>& hybrid,
                       const std::array<std::span<const double>, 3>& reference, double dt);

}  // namespace marths::metrics
