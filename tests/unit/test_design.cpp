// The compensator design (services/marths/design/feedforward.hpp) and the
// controller's Compensator block: math only, no DDS.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>

#include <unistd.h>

#include "services/controller/compensator.hpp"
#include "services/marths/design/feedforward.hpp"

namespace marths::design {
namespace {

const std::filesystem::path kModel = std::filesystem::path(MARTHS_DATA_DIR) / "models/paper-sdof-model.json";

// H = K / (tau s + 1)^2 per output, K a coupling matrix: G = (1 + tau s)^2 K^-1
// inverts it exactly (H G = I at every s), so both designs must find it.
StateSpace second_order(double tau, const Matrix6& k) {
  StateSpace m;
  m.a = Eigen::MatrixXd::Zero(12, 12);
  m.b = Eigen::MatrixXd::Zero(12, 6);
  m.c = Eigen::MatrixXd::Zero(6, 12);
  m.d = Eigen::MatrixXd::Zero(6, 6);
  // Per output i: x1' = (-x1 + x2)/tau, x2' = (-x2 + (K u)_i)/tau, y = x1.
  for (int i = 0; i < 6; ++i) {
    m.a(2 * i, 2 * i) = -1.0 / tau;
    m.a(2 * i, 2 * i + 1) = 1.0 / tau;
    m.a(2 * i + 1, 2 * i + 1) = -1.0 / tau;
    m.b.row(2 * i + 1) = k.row(i) / tau;
    m.c(i, 2 * i) = 1.0;
  }
  return m;
}

Matrix6 coupling() {
  Matrix6 k = Matrix6::Identity();
  k(3, 1) = 0.08;  // rx from y, as the rig's column
  k(0, 4) = -0.02;
  k(5, 5) = 1.05;
  return k;
}

TEST(Design, ExactInverseOfAKnownModel) {
  const double tau = 0.007;
  const Matrix6 k = coupling();
  const StateSpace m = second_order(tau, k);
  const Matrix6 ki = k.inverse();
  for (const Feedforward& ff : {series_inverse(m), design_feedforward(m, 3, 5.0)}) {
    EXPECT_LT((ff.g[0] - ki).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_LT((ff.g[1] - 2 * tau * ki).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_LT((ff.g[2] - tau * tau * ki).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_LT(ff.g[3].cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_LT(max_inverse_error(m, ff, 10.0), 1e-8);
  }
}

TEST(Design, MomentsAreTheTaylorSeries) {
  // H(j w) against H0 + H1 s + H2 s^2 + H3 s^3 at a small s: O(s^4).
  const StateSpace m = load_model(kModel);
  const std::array<Matrix6, 4> h = moments(m);
  const double f = 0.02;
  const std::complex<double> s(0.0, 2.0 * std::numbers::pi * f);
  Matrix6c series = Matrix6c::Zero();
  std::complex<double> sk = 1.0;
  for (int k = 0; k < 4; ++k, sk *= s) series += sk * h[static_cast<std::size_t>(k)].cast<std::complex<double>>();
  EXPECT_LT((response(m, f) - series).cwiseAbs().maxCoeff(), 1e-6);
}

// The identified paper rig (data/models/paper-sdof-model.json: marths sysid
// of deploy/examples/paper-sdof.yaml, uncalibrated, 24 s): the band inverse
// makes model x feedforward the identity within 1 % (largest entry of
// H G - I) over 0-5 Hz: measured 0.0058, at the lowest lines of the y row,
// where its slow pole-zero pair is; a pure 15 ms delay inverted to third
// order would miss by 0.002 at 5 Hz.
TEST(Design, BandInverseOfTheIdentifiedRig) {
  const StateSpace m = load_model(kModel);
  const Feedforward ff = design_feedforward(m, 3, 5.0);
  EXPECT_LT(max_inverse_error(m, ff, 5.0), 0.01);
  // Lead of about the identified equivalent delay (13-15 ms) on the diagonal.
  for (int i = 0; i < 6; ++i) {
    EXPECT_GT(ff.g[1](i, i), 0.012) << i;
    EXPECT_LT(ff.g[1](i, i), 0.017) << i;
  }
  // The series inverse of the same model is far worse (slow pole-zero pair of y).
  EXPECT_GT(max_inverse_error(m, series_inverse(m), 5.0), 1.0);
}

TEST(Design, ControllerFileRoundTrip) {
  const StateSpace m = load_model(kModel);
  const Feedforward ff = design_feedforward(m);
  const auto file = std::filesystem::temp_directory_path() / ("marths_design_" + std::to_string(getpid()) + ".json");
  write_controller(file, ff, kModel.string(), m);
  const Feedforward back = load_feedforward(file);
  EXPECT_EQ(back.order, 3);
  EXPECT_DOUBLE_EQ(back.band_hz, 5.0);
  for (std::size_t k = 0; k < 4; ++k) EXPECT_EQ((back.g[k] - ff.g[k]).cwiseAbs().maxCoeff(), 0.0) << k;
  // A model.json is designed on load, with the same defaults.
  const Feedforward direct = load_feedforward(kModel);
  for (std::size_t k = 0; k < 4; ++k) EXPECT_EQ((direct.g[k] - ff.g[k]).cwiseAbs().maxCoeff(), 0.0) << k;
  std::filesystem::remove(file);
}

TEST(Design, BadInputIsNamed) {
  StateSpace m = second_order(0.01, Matrix6::Identity());
  m.a(0, 0) = 5.0;  // unstable
  try {
    check_model(m, "model.json");
    FAIL();
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("unstable"), std::string::npos) << e.what();
  }
  const auto file = std::filesystem::temp_directory_path() / ("marths_design_bad_" + std::to_string(getpid()) + ".json");
  std::ofstream(file) << "{\"A\": [[-1, 0], [0, -1]], \"B\": [[1, 0]], \"C\": [[1, 0]], \"D\": [[0]]}\n";
  try {
    (void)load_model(file);
    FAIL();
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find(file.string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("B is 1x2"), std::string::npos) << e.what();
  }
  std::filesystem::remove(file);
  EXPECT_THROW((void)design_feedforward(second_order(0.01, Matrix6::Identity()), 4), std::runtime_error);
  EXPECT_THROW((void)load_feedforward("/nonexistent/model.json"), std::runtime_error);
}

}  // namespace
}  // namespace marths::design

namespace marths::controller {
namespace {

TEST(Compensator, AppliesTheMatricesToTheInterpolatedTarget) {
  design::Feedforward ff;
  ff.order = 3;
  for (auto& g : ff.g) g.setZero();
  ff.g[0] = design::Matrix6::Identity();
  ff.g[0](1, 0) = 0.1;  // coupling: y command from x target
  ff.g[1] = 0.014 * design::Matrix6::Identity();
  ff.g[2] = 1e-4 * design::Matrix6::Identity();
  ff.g[3] = 1e-6 * design::Matrix6::Identity();
  const double dt = 1.0 / 1024;
  const Compensator c(ff, dt);
  ASSERT_TRUE(c.active());
  TargetInterpolator in(4, dt);
  StepTarget k0, k1;
  k0.step = 0;
  k1.step = 1;
  k0.x[0] = 0.010; k0.v[0] = 0.05; k0.a[0] = 1.0;
  k1.x[0] = 0.011; k1.v[0] = 0.06; k1.a[0] = 2.0;
  in.begin(k0);
  in.set_next(k1);
  Vec6 x{};
  in.command(2, x);  // halfway
  c.apply(in, 2, x);
  const double xh = 0.0105, vh = 0.055, ah = 1.5, jh = 1.0 / dt;
  const double ux = xh + 0.014 * vh + 1e-4 * ah + 1e-6 * jh;
  EXPECT_NEAR(x[0], ux, 1e-15);
  EXPECT_NEAR(x[1], 0.1 * xh, 1e-15);
  EXPECT_EQ(x[2], 0.0);
  // Predicting (no step k+1): v by the Taylor step, a held, no jerk.
  TargetInterpolator p(4, dt);
  p.begin(k0);
  p.command(4, x);
  c.apply(p, 4, x);
  const double xp = 0.010 + 0.05 * dt + 0.5 * dt * dt;
  EXPECT_NEAR(x[0], xp + 0.014 * (0.05 + dt) + 1e-4 * 1.0, 1e-15);
  // none changes nothing.
  Vec6 y = x;
  Compensator().apply(p, 4, y);
  EXPECT_EQ(y, x);
}

}  // namespace
}  // namespace marths::controller
