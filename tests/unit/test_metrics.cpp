#include "common/metrics.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <span>
#include <stdexcept>
#include <utility>
#include <vector>

namespace marths::metrics {
namespace {

TEST(Metrics, RmsErrorEq5) {
  const std::vector<double> target{1.0, -2.0, 3.0, 0.0};
  const std::vector<double> meas{1.1, -2.0, 2.8, 0.1};
  // sqrt((0.01 + 0 + 0.04 + 0.01) / (1 + 4 + 9)) * 100
  EXPECT_NEAR(rms_error_pct(meas, target), std::sqrt(0.06 / 14.0) * 100.0, 1e-12);
  EXPECT_DOUBLE_EQ(rms_error_pct(target, target), 0.0);
  EXPECT_NEAR(peak_error_pct(meas, target), 0.2 / 3.0 * 100.0, 1e-12);
  const std::vector<double> zero(4, 0.0);
  EXPECT_TRUE(std::isinf(rms_error_pct(meas, zero)));
}

TEST(Metrics, WindowsCoverEverySampleOnceAndNoneIsShorterThanHalf) {
  using W = std::vector<std::pair<std::size_t, std::size_t>>;
  EXPECT_EQ(windows(0, 4), W{});
  EXPECT_EQ(windows(3, 4), (W{{0, 3}}));
  EXPECT_EQ(windows(8, 4), (W{{0, 4}, {4, 8}}));
  EXPECT_EQ(windows(9, 4), (W{{0, 4}, {4, 9}}));           // 1 left over: joins the last
  EXPECT_EQ(windows(10, 4), (W{{0, 4}, {4, 8}, {8, 10}}));  // half a window: its own
  // A 20 s record at 1024 Hz has 20 x 1024 + 1 steps: twenty 1 s windows.
  const W w = windows(20 * 1024 + 1, 1024);
  ASSERT_EQ(w.size(), 20u);
  EXPECT_EQ(w.back(), (std::pair<std::size_t, std::size_t>{19 * 1024, 20 * 1024 + 1}));
  EXPECT_THROW((void)windows(10, 0), std::invalid_argument);
}

TEST(Metrics, WindowedEq5IsEachWindowsOwnRatio) {
  // A target whose amplitude changes by window, measured with a gain error
  // of its own in each window: Eq. 5 of window k is |g_k| x 100 whatever the
  // amplitude (each window is normalised by its own target), and the whole
  // record's is the amplitude-weighted mean.
  const std::size_t n = 1024;
  const double amp[3] = {1.0, 0.01, 3.0}, gain[3] = {0.02, -0.05, 0.001};
  std::vector<double> target, meas;
  for (int w = 0; w < 3; ++w)
    for (std::size_t k = 0; k < n; ++k) {
      const double x = amp[w] * std::sin(2 * M_PI * 4.0 * static_cast<double>(k) / static_cast<double>(n));
      target.push_back(x);
      meas.push_back((1.0 + gain[w]) * x);
    }
  const std::vector<double> pct = windowed_rms_error_pct(meas, target, n);
  ASSERT_EQ(pct.size(), 3u);
  for (int w = 0; w < 3; ++w) EXPECT_NEAR(pct[w], std::abs(gain[w]) * 100.0, 1e-9) << w;
  const std::vector<double> r = windowed_rms(target, n);
  ASSERT_EQ(r.size(), 3u);
  for (int w = 0; w < 3; ++w) EXPECT_NEAR(r[w], amp[w] / std::sqrt(2.0), 1e-12) << w;
  EXPECT_NEAR(rms(target), std::sqrt((1.0 + 1e-4 + 9.0) / 6.0), 1e-12);
  EXPECT_EQ(rms(std::vector<double>{}), 0.0);
  double num = 0, den = 0;
  for (int w = 0; w < 3; ++w) {
    num += gain[w] * gain[w] * amp[w] * amp[w];
    den += amp[w] * amp[w];
  }
  EXPECT_NEAR(rms_error_pct(meas, target), std::sqrt(num / den) * 100.0, 1e-9);
  // A window with a zero target and an error: +inf, as Eq. 5 of the whole.
  std::vector<double> z(2 * n, 0.0), m = z;
  m[n + 3] = 1e-6;
  const std::vector<double> zp = windowed_rms_error_pct(m, z, n);
  EXPECT_EQ(zp[0], 0.0);
  EXPECT_TRUE(std::isinf(zp[1]));
  EXPECT_THROW((void)windowed_rms_error_pct(m, target, n), std::invalid_argument);
}

TEST(Metrics, DelayOfAShiftedSignalBetweenSamples) {
  // A 1 Hz sine delayed by 14.3 ms, sampled at 1024 Hz: the parabolic
  // refinement must find the shift to well under one sample (0.98 ms).
  const double dt = 1.0 / 1024.0, tau = 0.0143;
  std::vector<double> target, meas;
  for (int k = 0; k < 20 * 1024; ++k) {
    const double t = k * dt;
    target.push_back(std::sin(2 * M_PI * t) + 0.3 * std::sin(2 * M_PI * 2.7 * t));
    meas.push_back(std::sin(2 * M_PI * (t - tau)) + 0.3 * std::sin(2 * M_PI * 2.7 * (t - tau)));
  }
  EXPECT_NEAR(delay_s(meas, target, dt), tau, 0.05e-3);
  EXPECT_NEAR(delay_s(target, target, dt), 0.0, 1e-12);
  // For a pure delay each harmonic A sin(w t) leaves an error of amplitude
  // 2 A sin(w tau / 2), so Eq. 5 is known in closed form.
  const double e1 = 2 * std::sin(M_PI * 1.0 * tau), e2 = 2 * 0.3 * std::sin(M_PI * 2.7 * tau);
  EXPECT_NEAR(rms_error_pct(meas, target), std::sqrt((e1 * e1 + e2 * e2) / (1 + 0.09)) * 100, 0.01);
}

// The RTHS benchmark's criteria on a hand-computed case: a 1 Hz sine over
// whole periods at 4096 Hz, measured with gain g and a delay of d samples.
// Over whole periods the sampled sines are orthogonal, so the error
// g sin(w t - phi) - sin(w t) has std |g e^{-j phi} - 1| / sqrt 2 against the
// target's 1 / sqrt 2: J2 = |g e^{-j phi} - 1| exactly, and J3 is its peak,
// the same to the sampling of the peak (1 - cos(pi / 4096) < 3e-7).
TEST(Metrics, BenchmarkCriteriaOfADelayedScaledSine) {
  const double fs = 4096.0, dt = 1.0 / fs, w = 2 * M_PI * 1.0, g = 1.05;
  const int d = 10, n = 10 * 4096;  // 10 samples: 2.441 ms, J1 rounds it to 2.4 ms
  const double phi = w * d * dt;
  std::vector<double> xt(n), xm(n), r2(n), r3(n), h1(n), h2(n), h3(n);
  for (int k = 0; k < n; ++k) {
    const double t = k * dt;
    xt[k] = 2e-3 * std::sin(w * t);
    xm[k] = g * 2e-3 * std::sin(w * t - phi);
    r2[k] = 3e-3 * std::sin(w * t + 0.3);
    r3[k] = 4e-3 * std::sin(w * t + 0.5);
    h1[k] = 0.98 * xt[k];               // hybrid floor 1: 2 % low
    h2[k] = 1.01 * r2[k];               // floor 2: 1 % high
    h3[k] = 4e-3 * std::sin(w * (t - 5 * dt) + 0.5);  // floor 3: 5 samples late
  }
  const std::array<std::span<const double>, 3> hybrid{h1, h2, h3}, reference{xt, r2, r3};
  const BenchmarkJ j = benchmark_j(xm, xt, hybrid, reference, dt);
  const double j2 = std::hypot(g * std::cos(phi) - 1.0, g * std::sin(phi)) * 100.0;
  EXPECT_DOUBLE_EQ(j[0], 2.4);
  EXPECT_NEAR(j[1], j2, 1e-9);
  EXPECT_NEAR(j[2], j2, j2 * 1e-6);
  EXPECT_NEAR(j[3], 2.0, 1e-9);  // J4, J5: the 2 % gain error of floor 1
  EXPECT_NEAR(j[4], 2.0, 1e-9);
  EXPECT_NEAR(j[5], 1.0, 1e-9);  // J6, J8: floor 2
  EXPECT_NEAR(j[7], 1.0, 1e-9);
  const double e3 = 2 * std::sin(w * 5 * dt / 2) * 100.0;  // |e^{-j w 5 dt} - 1|
  EXPECT_NEAR(j[6], e3, 1e-9);   // J7, J9: floor 3's delay
  EXPECT_NEAR(j[8], e3, e3 * 1e-6);
  // A delay past the window (0..49 samples) is reported at its edge,
  // 49 / 4096 s = 11.96 ms -> 12.0 ms; none is 0.
  std::vector<double> late(n);
  for (int k = 0; k < n; ++k) late[k] = std::sin(w * (k - 60) * dt);
  EXPECT_DOUBLE_EQ(benchmark_j1_ms(late, xt, dt), 12.0);
  EXPECT_DOUBLE_EQ(benchmark_j1_ms(xt, xt, dt), 0.0);
  // A constant offset does not enter the std-normalised criteria.
  std::vector<double> off(xm);
  for (double& v : off) v += 1e-3;
  EXPECT_NEAR(normalised_rms_pct(off, xt), j2, 1e-9);
  EXPECT_THROW(benchmark_j1_ms(xm, xt, 0.0), std::invalid_argument);
  EXPECT_THROW(normalised_rms_pct(std::vector<double>(3), std::vector<double>(4)), std::invalid_argument);
}

}  // namespace
}  // namespace marths::metrics
