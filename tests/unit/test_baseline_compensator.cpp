// The classical baseline (services/controller/baseline_compensator.hpp):
// per-DOF delays from a model, the extrapolation polynomial, and what the
// controller's Compensator makes of it.
#include "services/controller/baseline_compensator.hpp"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <stdexcept>
#include <string>

#include <unistd.h>

#include <gtest/gtest.h>

#include "services/controller/compensator.hpp"
#include "services/marths/design/feedforward.hpp"

namespace marths::controller {
namespace {

const std::filesystem::path kModel = std::filesystem::path(MARTHS_DATA_DIR) / "models/paper-sdof-model.json";

// H_dd(s) = 1 / (1 + s T_d), no coupling.
design::StateSpace first_order(const std::array<double, 6>& t) {
  design::StateSpace m;
  m.a = Eigen::MatrixXd::Zero(6, 6);
  m.b = Eigen::MatrixXd::Zero(6, 6);
  m.c = Eigen::MatrixXd::Identity(6, 6);
  m.d = Eigen::MatrixXd::Zero(6, 6);
  for (int i = 0; i < 6; ++i) {
    m.a(i, i) = -1.0 / t[static_cast<std::size_t>(i)];
    m.b(i, i) = 1.0 / t[static_cast<std::size_t>(i)];
  }
  return m;
}

TEST(BaselineCompensator, DelaysOfAKnownModel) {
  const std::array<double, 6> t{0.010, 0.012, 0.014, 0.016, 0.018, 0.020};
  const std::array<double, 6> tau = equivalent_delays(first_order(t), 1.0);
  for (int i = 0; i < 6; ++i) {
    const double w = 2.0 * std::numbers::pi;
    EXPECT_NEAR(tau[static_cast<std::size_t>(i)], std::atan(w * t[static_cast<std::size_t>(i)]) / w, 1e-12) << i;
  }
}

TEST(BaselineCompensator, PolynomialIsTheTaylorSeriesOfTheDelay) {
  const std::array<double, 6> tau{0.01, 0.02, 0.0, 0.005, 0.013, 0.1};
  const design::Feedforward ff = extrapolation_polynomial(tau, 3);
  EXPECT_EQ(ff.order, 3);
  for (int i = 0; i < 6; ++i) {
    const double t = tau[static_cast<std::size_t>(i)];
    EXPECT_DOUBLE_EQ(ff.g[0](i, i), 1.0);
    EXPECT_DOUBLE_EQ(ff.g[1](i, i), t);
    EXPECT_DOUBLE_EQ(ff.g[2](i, i), t * t / 2.0);
    EXPECT_DOUBLE_EQ(ff.g[3](i, i), t * t * t / 6.0);
  }
  for (const auto& g : ff.g) EXPECT_EQ((g - Eigen::Matrix<double, 6, 6>(g.diagonal().asDiagonal())).norm(), 0.0);
  EXPECT_THROW(extrapolation_polynomial(tau, 4), std::invalid_argument);
  std::array<double, 6> bad = tau;
  bad[2] = -1e-3;
  EXPECT_THROW(extrapolation_polynomial(bad, 3), std::invalid_argument);
}

// A cubic target is extrapolated exactly: x_cmd(t) = x(t + tau).
TEST(BaselineCompensator, CompensatorExtrapolatesACubicExactly) {
  const std::array<double, 6> tau{0.014, 0.013, 0.015, 0.012, 0.016, 0.011};
  const Compensator comp(extrapolation_polynomial(tau, 3), 1.0 / 1024.0);
  ASSERT_TRUE(comp.active());
  auto x = [](double t, int i) { return 1e-3 * (0.5 + i) * (1.0 + 2.0 * t - 3.0 * t * t + 4.0 * t * t * t); };
  auto v = [](double t, int i) { return 1e-3 * (0.5 + i) * (2.0 - 6.0 * t + 12.0 * t * t); };
  auto a = [](double t, int i) { return 1e-3 * (0.5 + i) * (-6.0 + 24.0 * t); };
  auto j = [](double, int i) { return 1e-3 * (0.5 + i) * 24.0; };
  const double t = 0.37;
  Vec6 xs{}, vs{}, as{}, js{}, cmd{};
  for (int i = 0; i < 6; ++i) {
    xs[i] = x(t, i);
    vs[i] = v(t, i);
    as[i] = a(t, i);
    js[i] = j(t, i);
  }
  comp.apply(xs, vs, as, js, cmd);
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(cmd[i], x(t + tau[static_cast<std::size_t>(i)], i), 1e-15) << i;
}

// The identified paper rig: its diagonal lags 13-15 ms at 1 Hz (README:
// 13.4-14.6 ms calibrated; this is the uncalibrated box's model).
TEST(BaselineCompensator, DelaysOfTheIdentifiedRig) {
  const design::Feedforward ff = load_extrapolation(kModel);
  for (int i = 0; i < 6; ++i) {
    EXPECT_GT(ff.g[1](i, i), 0.012) << i;
    EXPECT_LT(ff.g[1](i, i), 0.016) << i;
    EXPECT_DOUBLE_EQ(ff.g[0](i, i), 1.0);
  }
  // Through controller.compensation, as the controller builds it.
  const Compensator comp = make_compensator("extrapolation", kModel, 1.0 / 1024.0);
  EXPECT_TRUE(comp.active());
}

// controller.derivative_lowpass: a first-order low-pass at the control tick
// on the a (and j) that G2 (and G3) multiply; x and v pass unfiltered.
TEST(BaselineCompensator, DerivativeLowpassIsFirstOrderAtTheTick) {
  const double dt = 1.0 / 1024.0;
  const int n = 4;
  design::Feedforward ff;
  ff.order = 2;
  for (auto& g : ff.g) g.setZero();
  ff.g[0].setIdentity();
  ff.g[2].setIdentity();
  Compensator c(ff, dt);
  c.set_lowpass(10.0);
  EXPECT_THROW(c.set_lowpass(-1.0), std::runtime_error);
  TargetInterpolator in(n, dt);
  StepTarget k0, k1;
  k1.step = 1;
  for (int i = 0; i < 6; ++i) k0.a[i] = k1.a[i] = 1.0 + i;  // a step in a at t = 0, x = v = 0
  in.begin(k0);
  in.set_next(k1);
  const double alpha = 1.0 - std::exp(-2.0 * std::numbers::pi * 10.0 * dt / n);
  double y = 0.0;
  for (int tick = 1; tick <= 40; ++tick) {
    Vec6 x{};
    c.apply(in, std::min(tick, n), x);
    y += alpha * (1.0 - y);
    for (int i = 0; i < 6; ++i) ASSERT_NEAR(x[i], (1.0 + i) * y, 1e-12) << tick << " " << i;
  }
  // Off (the default): a passes as it is.
  Compensator off(ff, dt);
  Vec6 x{};
  off.apply(in, 1, x);
  for (int i = 0; i < 6; ++i) EXPECT_DOUBLE_EQ(x[i], 1.0 + i);
}

TEST(BaselineCompensator, BadFilesAreNamed) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("marths_baseline_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::filesystem::path no_model = dir / "controller.json";
  std::ofstream(no_model) << "{\"feedforward\": {\"order\": 0}}\n";
  try {
    load_extrapolation(no_model);
    ADD_FAILURE() << "no throw";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(no_model.string()), std::string::npos) << e.what();
  }
  const std::filesystem::path gone = dir / "design.json";
  std::ofstream(gone) << "{\"source_model\": \"/nonexistent/model.json\"}\n";
  try {
    load_extrapolation(gone);
    ADD_FAILURE() << "no throw";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/model.json"), std::string::npos) << e.what();
  }
  EXPECT_THROW(make_compensator("extrapolation", {}, 1.0 / 1024.0), std::runtime_error);
  std::filesystem::remove_all(dir);
  // A lag that no delay compensator could use (a non-causal model: phase lead).
  design::StateSpace lead = first_order({0.01, 0.01, 0.01, 0.01, 0.01, 0.01});
  lead.c(3, 3) = -1.0;  // H_rx,rx = -1/(1 + sT): 180 degrees off
  EXPECT_THROW(equivalent_delays(lead, 1.0), std::invalid_argument);
}

}  // namespace
}  // namespace marths::controller
