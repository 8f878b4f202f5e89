#include "common/metrics.hpp"

#include <gtest/gtest.h>

#include <cmath>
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

}  // namespace
}  // namespace marths::metrics
