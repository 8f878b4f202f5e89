// Numerical substructure model: every integration test compares with a closed
// form (or an exactly discretised system) and states the bound it holds to.
#include "services/numsub/numsub_model.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <cstdio>
#include <numbers>
#include <string>
#include <vector>

#include <unsupported/Eigen/MatrixFunctions>

namespace marths::numsub {
namespace {

constexpr double kPi = std::numbers::pi;
// The paper's example: the column's stiffness, split evenly between the
// numerical and the physical substructure; 1 Hz, 5 % for the whole structure.
constexpr double kColumn = 19902.6;
constexpr double kFreq = 1.0;
constexpr double kZeta = 0.05;
constexpr double kDt = 1.0 / 1024.0;

constexpr std::array<double, 3> kNoGround{0.0, 0.0, 0.0};
constexpr Vec6 kNoForce{0.0, 0.0, 0.0, 0.0, 0.0, 0.0};

// Natural frequency and damping ratio of the model on its own (r_E = 0).
struct Sdof {
  double m, c, k, omega, zeta, omega_d;
};

Sdof sdof_of(const LinearModel& model) {
  Sdof s{};
  s.m = model.M(0, 0);
  s.c = model.C(0, 0);
  s.k = model.K(0, 0);
  s.omega = std::sqrt(s.k / s.m);
  s.zeta = s.c / (2.0 * s.m * s.omega);
  s.omega_d = s.omega * std::sqrt(1.0 - s.zeta * s.zeta);
  return s;
}

// For RecordProperty: the measured errors end up in the XML report.
std::string sci(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6e", x);
  return buf;
}

Eigen::VectorXd scalar(double x) { return Eigen::VectorXd::Constant(1, x); }

std::array<double, 3> ground_x(double a) { return {a, 0.0, 0.0}; }

template <class Fn>
void expect_throw_containing(Fn&& fn, const std::vector<std::string>& parts) {
  try {
    fn();
    ADD_FAILURE() << "no exception";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    for (const auto& p : parts) {
      EXPECT_NE(what.find(p), std::string::npos) << "'" << what << "' lacks '" << p << "'";
    }
  }
}

TEST(NumsubModel, MakeSdofPaperValues) {
  const LinearModel model = make_sdof(kColumn, kColumn, kFreq, kZeta);
  const double m = 2.0 * kColumn / std::pow(2.0 * kPi, 2);
  EXPECT_NEAR(model.M(0, 0), 1008.3, 0.05);  // the paper's rounded mass
  EXPECT_DOUBLE_EQ(model.M(0, 0), m);
  EXPECT_DOUBLE_EQ(model.C(0, 0), 2.0 * kZeta * 2.0 * kPi * m);
  EXPECT_DOUBLE_EQ(model.K(0, 0), kColumn);
  EXPECT_EQ(model.iota, (Eigen::MatrixXd(1, 3) << 1, 0, 0).finished());
  EXPECT_EQ(model.B, (Eigen::MatrixXd(1, 6) << 1, 0, 0, 0, 0, 0).finished());
  EXPECT_NO_THROW(model.validate());

  const LinearModel along_z = make_sdof(kColumn, 0.0, kFreq, 0.0, 2);
  EXPECT_EQ(along_z.iota, (Eigen::MatrixXd(1, 3) << 0, 0, 1).finished());
  EXPECT_EQ(along_z.B, (Eigen::MatrixXd(1, 6) << 0, 0, 1, 0, 0, 0).finished());
}

TEST(NumsubModel, MakeSdofRejectsBadParameters) {
  expect_throw_containing([] { make_sdof(0.0, kColumn, kFreq, kZeta); }, {"k_num", "0"});
  expect_throw_containing([] { make_sdof(-5.0, kColumn, kFreq, kZeta); }, {"k_num", "-5"});
  expect_throw_containing([] { make_sdof(kColumn, -1.5, kFreq, kZeta); }, {"k_phys", "-1.5"});
  expect_throw_containing([] { make_sdof(kColumn, kColumn, 0.0, kZeta); }, {"frequency", "0"});
  expect_throw_containing([] { make_sdof(kColumn, kColumn, NAN, kZeta); }, {"frequency", "nan"});
  expect_throw_containing([] { make_sdof(kColumn, kColumn, kFreq, -0.1); },
                          {"damping ratio", "-0.1"});
  expect_throw_containing([] { make_sdof(kColumn, kColumn, kFreq, 1.0); },
                          {"damping ratio", "1"});
  expect_throw_containing([] { make_sdof(kColumn, kColumn, kFreq, kZeta, 3); },
                          {"direction", "3"});
  expect_throw_containing([] { make_sdof(kColumn, kColumn, kFreq, kZeta, -1); },
                          {"direction", "-1"});
  EXPECT_NO_THROW(make_sdof(kColumn, 0.0, kFreq, 0.0));  // zero k_phys and zeta are fine
}

TEST(NumsubModel, ValidateNamesTheField) {
  const LinearModel good = make_sdof(kColumn, kColumn, kFreq, kZeta);
  {
    LinearModel m = good;
    m.M = Eigen::MatrixXd::Ones(2, 3);
    expect_throw_containing([&] { m.validate(); }, {"M is 2x3", "square"});
  }
  {
    LinearModel m = good;
    m.M = Eigen::MatrixXd(0, 0);
    expect_throw_containing([&] { m.validate(); }, {"M is empty"});
  }
  {
    LinearModel m = good;
    m.C = Eigen::MatrixXd::Zero(2, 2);
    expect_throw_containing([&] { m.validate(); }, {"C is 2x2", "1x1"});
  }
  {
    LinearModel m = good;
    m.iota = Eigen::MatrixXd::Zero(1, 2);
    expect_throw_containing([&] { m.validate(); }, {"iota is 1x2", "1x3"});
  }
  {
    LinearModel m = good;
    m.B = Eigen::MatrixXd::Zero(1, 3);
    expect_throw_containing([&] { m.validate(); }, {"B is 1x3", "1x6"});
  }
  {
    LinearModel m;
    m.M = Eigen::MatrixXd::Identity(2, 2);
    m.C = Eigen::MatrixXd::Zero(2, 2);
    m.K = Eigen::MatrixXd::Identity(2, 2);
    m.K(0, 1) = NAN;
    m.iota = Eigen::MatrixXd::Zero(2, 3);
    m.B = Eigen::MatrixXd::Zero(2, 6);
    expect_throw_containing([&] { m.validate(); }, {"K(0,1) = nan"});
    m.K(0, 1) = 0.0;
    m.B(1, 4) = INFINITY;
    expect_throw_containing([&] { m.validate(); }, {"B(1,4) = inf"});
    m.B(1, 4) = 0.0;
    m.M(0, 1) = 0.5;
    expect_throw_containing([&] { m.validate(); }, {"M is not symmetric"});
    m.M(1, 0) = 2.0;
    m.M(0, 1) = 2.0;
    expect_throw_containing([&] { m.validate(); }, {"M not positive definite"});
  }
  {
    LinearModel m = good;
    m.M(0, 0) = 0.0;
    expect_throw_containing([&] { m.validate(); }, {"M not positive definite"});
  }
}

TEST(NumsubModel, IntegratorRejectsBadStepAndInputs) {
  const LinearModel model = make_sdof(kColumn, kColumn, kFreq, kZeta);
  expect_throw_containing([&] { Integrator bad(model, 0.0); }, {"dt = 0"});
  expect_throw_containing([&] { Integrator bad(model, -1e-3); }, {"dt = -0.001"});
  // The model's own mode is 0.707 Hz: RK4's limit is about 2.8/omega = 0.63 s.
  expect_throw_containing([&] { Integrator bad(model, 0.7); }, {"dt = 0.7", "stability", "Hz"});
  EXPECT_NO_THROW(Integrator ok(model, 0.5));

  LinearModel broken = model;
  broken.K(0, 0) = NAN;
  expect_throw_containing([&] { Integrator bad(broken, kDt); }, {"K(0,0) = nan"});

  Integrator integ(model, kDt);
  expect_throw_containing([&] { integ.step(kNoGround, {0.0, NAN, 0.0}, kNoForce); },
                          {"ag1[1] = nan"});
  expect_throw_containing([&] { integ.step(kNoGround, kNoGround, {0, 0, 0, 0, 0, INFINITY}); },
                          {"r_e[5] = inf"});
  expect_throw_containing([&] { integ.set_state(Eigen::VectorXd::Zero(2), scalar(0.0)); },
                          {"set_state"});
  EXPECT_EQ(integ.steps_taken(), 0);
  EXPECT_EQ(integ.time(), 0.0);
}

// Test 1a. r_E = 0: the model alone is an SDOF with omega = 2 pi / sqrt(2) and
// zeta = 0.05 sqrt(2), released from u0 = 10 mm:
//   u(t) = e^{-zeta w t} (u0 cos wd t + zeta w u0 / wd sin wd t).
// RK4's phase error is (w dt)^5 / 120 = 1.3e-14 rad per step at w dt = 4.3e-3;
// growing with t and decaying with the envelope it peaks near t = 1/(zeta w)
// at ~1.5e-13 m. Measured max |error| over 10 s: 1.54e-13 m; bound 2e-12 m.
TEST(NumsubModel, FreeVibrationMatchesClosedForm) {
  const LinearModel model = make_sdof(kColumn, kColumn, kFreq, kZeta);
  const Sdof s = sdof_of(model);
  Integrator integ(model, kDt);
  const double u0 = 0.01;
  integ.set_state(scalar(u0), scalar(0.0));
  double max_err = 0.0;
  const int steps = 10 * 1024;
  for (int k = 1; k <= steps; ++k) {
    integ.step(kNoGround, kNoGround, kNoForce);
    const double t = k * kDt;
    const double env = std::exp(-s.zeta * s.omega * t);
    const double u = env * (u0 * std::cos(s.omega_d * t) +
                            s.zeta * s.omega * u0 / s.omega_d * std::sin(s.omega_d * t));
    max_err = std::max(max_err, std::abs(integ.displacement()(0) - u));
  }
  RecordProperty("max_error_m", sci(max_err));
  EXPECT_LT(max_err, 2e-12);
  EXPECT_EQ(integ.steps_taken(), steps);  // exactly one ARKODE step per call
  EXPECT_DOUBLE_EQ(integ.time(), 10.0);
}

// Test 1b. The hybrid loop: r_E = k_phys u(t_k), held over the step as the
// experiment would return it. The exact reference is the same linear system
// discretised with a zero-order hold on r_E,
//   y_k+1 = (Phi + Gamma k_phys e1^T) y_k,  Phi = e^{A dt},  Gamma = A^-1 (Phi - I) b,
// which RK4 matches to 2.2e-13 m measured over 10 s (bound 3e-12 m). ERKStep
// reusing the end-of-step RHS (computed with the previous r_E) as the next
// first stage, which the per-step reset prevents, measured 1.9e-5 m here.
//
// Against the continuous whole structure (1 Hz, 5 %) the hold acts as a delay
// of dt/2, i.e. a negative damping k_phys dt/2 that lowers zeta by
// k_phys dt / (4 m w) = 7.7e-4, while the frequency moves only at O(dt^2).
// So the frequency is held to 0.2 % (measured 3.7e-5 relative) and zeta to
// the first-order prediction 0.049233 within 1e-6 (measured 8e-8; 0.05 within
// 1e-3).
TEST(NumsubModel, FeedbackOfPhysicalStiffnessGivesWholeStructure) {
  const LinearModel model = make_sdof(kColumn, kColumn, kFreq, kZeta);
  const Sdof s = sdof_of(model);
  Integrator integ(model, kDt);
  const double u0 = 0.01;
  integ.set_state(scalar(u0), scalar(0.0));

  Eigen::Matrix2d a;
  a << 0.0, 1.0, -s.k / s.m, -s.c / s.m;
  const Eigen::Vector2d b(0.0, -1.0 / s.m);
  const Eigen::Matrix2d phi = (a * kDt).exp();
  const Eigen::Vector2d gamma = a.inverse() * (phi - Eigen::Matrix2d::Identity()) * b;
  Eigen::Matrix2d phi_cl = phi;
  phi_cl.col(0) += gamma * kColumn;
  Eigen::Vector2d y_ref(u0, 0.0);

  std::vector<double> u_hist{u0};
  double max_err = 0.0;
  const int steps = 10 * 1024;
  for (int k = 1; k <= steps; ++k) {
    const Vec6 r_e{kColumn * integ.displacement()(0), 0, 0, 0, 0, 0};
    integ.step(kNoGround, kNoGround, r_e);
    y_ref = phi_cl * y_ref;
    u_hist.push_back(integ.displacement()(0));
    max_err = std::max(max_err, std::abs(u_hist.back() - y_ref(0)));
  }
  RecordProperty("max_error_vs_zoh_m", sci(max_err));
  EXPECT_LT(max_err, 3e-12);

  // Frequency from the zero crossings (linearly interpolated between samples).
  std::vector<double> zeros;
  for (std::size_t k = 1; k < u_hist.size(); ++k) {
    if ((u_hist[k - 1] < 0.0) != (u_hist[k] < 0.0)) {
      const double frac = u_hist[k - 1] / (u_hist[k - 1] - u_hist[k]);
      zeros.push_back((static_cast<double>(k - 1) + frac) * kDt);
    }
  }
  ASSERT_GE(zeros.size(), 18u);
  const double half_periods = static_cast<double>(zeros.size() - 1);
  const double f_meas = half_periods / (2.0 * (zeros.back() - zeros.front()));
  const double f_whole = kFreq * std::sqrt(1.0 - kZeta * kZeta);
  RecordProperty("frequency_rel_error", sci(f_meas / f_whole - 1.0));
  EXPECT_NEAR(f_meas / f_whole, 1.0, 2e-3);

  // Damping from the logarithmic decrement over the positive peaks.
  std::vector<double> peaks;
  for (std::size_t k = 1; k + 1 < u_hist.size(); ++k) {
    if (u_hist[k] > u_hist[k - 1] && u_hist[k] >= u_hist[k + 1] && u_hist[k] > 0.0) {
      peaks.push_back(u_hist[k]);
    }
  }
  ASSERT_GE(peaks.size(), 9u);
  const double delta =
      std::log(peaks.front() / peaks.back()) / static_cast<double>(peaks.size() - 1);
  const double zeta_meas = delta / std::sqrt(4.0 * kPi * kPi + delta * delta);
  const double zeta_zoh = kZeta - kColumn * kDt / (4.0 * s.m * 2.0 * kPi);
  RecordProperty("zeta_measured", sci(zeta_meas));
  RecordProperty("zeta_zoh_prediction", sci(zeta_zoh));
  EXPECT_NEAR(zeta_meas, kZeta, 1e-3);
  EXPECT_NEAR(zeta_meas, zeta_zoh, 1e-6);
}

// Test 2. Constant ground acceleration from rest, r_E = 0, model's own w, zeta:
//   u(t) = -(ag/w^2) (1 - e^{-zeta w t} (cos wd t + zeta/sqrt(1-zeta^2) sin wd t)).
// Measured max |error| over 10 s: 3.9e-13 m (|u| up to 4.6 cm); bound 4e-12 m.
TEST(NumsubModel, ConstantGroundAccelerationStep) {
  const LinearModel model = make_sdof(kColumn, kColumn, kFreq, kZeta);
  const Sdof s = sdof_of(model);
  Integrator integ(model, kDt);
  const double ag = 0.5;
  double max_err = 0.0;
  for (int k = 1; k <= 10 * 1024; ++k) {
    integ.step(ground_x(ag), ground_x(ag), kNoForce);
    const double t = k * kDt;
    const double u = -(ag / (s.omega * s.omega)) *
                     (1.0 - std::exp(-s.zeta * s.omega * t) *
                                (std::cos(s.omega_d * t) +
                                 s.zeta / std::sqrt(1.0 - s.zeta * s.zeta) * std::sin(s.omega_d * t)));
    max_err = std::max(max_err, std::abs(integ.displacement()(0) - u));
  }
  RecordProperty("max_error_m", sci(max_err));
  EXPECT_LT(max_err, 4e-12);
}

// Test 3. A ramp ag(t) = a t, from rest: u = u_p + e^{-zeta w t}(A cos + B sin)
// with u_p = -(a/w^2)(t - 2 zeta/w), A = -u_p(0), B = (a/w^2 + zeta w A)/wd
// (from u(0) = u'(0) = 0). Measured: 5.2e-14 m against the closed form (bound
// 1e-12 m) and 5.3e-14 m against the same integrator at dt/16 (bound 1e-10 m).
// Holding ag at its step-start value instead errs by ~a dt / (2 w^2) = 7e-6 m
// (measured 1.3e-5 m), so the bounds prove the in-step interpolation is used.
TEST(NumsubModel, LinearGroundAccelerationWithinStep) {
  const LinearModel model = make_sdof(kColumn, kColumn, kFreq, kZeta);
  const Sdof s = sdof_of(model);
  const double ramp = 0.3;  // m/s^3
  const double w2 = s.omega * s.omega;
  const double coef_a = -2.0 * s.zeta * ramp / (w2 * s.omega);
  const double coef_b = (ramp / w2 + s.zeta * s.omega * coef_a) / s.omega_d;
  auto exact = [&](double t) {
    return -(ramp / w2) * (t - 2.0 * s.zeta / s.omega) +
           std::exp(-s.zeta * s.omega * t) *
               (coef_a * std::cos(s.omega_d * t) + coef_b * std::sin(s.omega_d * t));
  };

  const int sub = 16;
  Integrator coarse(model, kDt), fine(model, kDt / sub), held(model, kDt);
  double err_exact = 0.0, err_fine = 0.0, err_held = 0.0;
  for (int k = 0; k < 10 * 1024; ++k) {
    const double t0 = k * kDt;
    coarse.step(ground_x(ramp * t0), ground_x(ramp * (t0 + kDt)), kNoForce);
    held.step(ground_x(ramp * t0), ground_x(ramp * t0), kNoForce);
    for (int j = 0; j < sub; ++j) {
      const double tf = t0 + j * kDt / sub;
      fine.step(ground_x(ramp * tf), ground_x(ramp * (tf + kDt / sub)), kNoForce);
    }
    const double u = exact(t0 + kDt);
    err_exact = std::max(err_exact, std::abs(coarse.displacement()(0) - u));
    err_fine = std::max(err_fine, std::abs(coarse.displacement()(0) - fine.displacement()(0)));
    err_held = std::max(err_held, std::abs(held.displacement()(0) - u));
  }
  RecordProperty("max_error_exact_m", sci(err_exact));
  RecordProperty("max_error_fine_m", sci(err_fine));
  EXPECT_LT(err_exact, 1e-12);
  EXPECT_LT(err_fine, 1e-10);
  RecordProperty("max_error_held_m", sci(err_held));
  EXPECT_GT(err_held, 1e-6);
}

// Test 4. Two DOFs, M diagonal, K coupled (two springs in series), Rayleigh
// damping heavy enough (zeta >= 0.24) that 60 s leaves e^{-46} of the transient.
// B puts DOF 1 on Cartesian y, so boundary() is zero except index 1, and the
// static response to a held r_E is u = -K^-1 B r_E (r_E enters as -B r_E).
// Tolerance 1e-6 relative; measured 6.5e-15 (the transient is gone).
TEST(NumsubModel, TwoDofBoundaryMappingAndStaticResponse) {
  LinearModel model;
  model.M = Eigen::Vector2d(1000.0, 500.0).asDiagonal();
  const double k1 = 2.0e4, k2 = 1.0e4;
  model.K.resize(2, 2);
  model.K << k1 + k2, -k2, -k2, k2;
  // Rayleigh coefficients for zeta = 0.3 at w = 2 and 8 rad/s; the modes, at
  // sqrt(10) and sqrt(40) rad/s, then get zeta = 0.247 and 0.266.
  const double wa = 2.0, wb = 8.0, z = 0.3;
  const double alpha = 2.0 * z * wa * wb / (wa + wb), beta = 2.0 * z / (wa + wb);
  model.C = alpha * model.M + beta * model.K;
  model.iota = Eigen::MatrixXd::Zero(2, 3);
  model.iota.col(0).setOnes();
  model.B = Eigen::MatrixXd::Zero(2, 6);
  model.B(1, 1) = 1.0;
  ASSERT_NO_THROW(model.validate());

  Integrator integ(model, kDt);
  // Components other than y are not attached to the model and must be ignored.
  const Vec6 r_e{7.0, 250.0, -3.0, 1.0, 2.0, 5.0};
  const std::array<double, 3> ag{0.0, 0.4, -9.0};  // y and z: not in iota

  // At rest the acceleration is -iota ag - M^-1 B r_E, exactly.
  const Eigen::VectorXd acc0 = integ.acceleration(ag, r_e);
  EXPECT_DOUBLE_EQ(acc0(0), 0.0);
  EXPECT_DOUBLE_EQ(acc0(1), -250.0 / 500.0);

  Vec6 x{}, v{}, a{};
  for (int k = 0; k < 60 * 1024; ++k) {
    integ.step(ag, ag, r_e);
    if (k == 100) {
      integ.boundary(ag, r_e, x, v, a);
      for (int i : {0, 2, 3, 4, 5}) {
        EXPECT_EQ(x[i], 0.0) << i;
        EXPECT_EQ(v[i], 0.0) << i;
        EXPECT_EQ(a[i], 0.0) << i;
      }
      EXPECT_EQ(x[1], integ.displacement()(1));
      EXPECT_EQ(v[1], integ.velocity()(1));
      EXPECT_NEAR(a[1], integ.acceleration(ag, r_e)(1), 1e-12);
      EXPECT_NE(v[1], 0.0);
    }
  }
  const Eigen::Matrix<double, 6, 1> re(r_e.data());
  const Eigen::VectorXd u_static = -model.K.lu().solve(model.B * re);
  const Eigen::VectorXd u = integ.displacement();
  RecordProperty("static_rel_error", sci((u - u_static).norm() / u_static.norm()));
  EXPECT_LT((u - u_static).norm(), 1e-6 * u_static.norm()) << u.transpose();
  EXPECT_LT(integ.velocity().norm(), 1e-9);
  EXPECT_LT(integ.acceleration(ag, r_e).norm(), 1e-9);

  integ.boundary(ag, r_e, x, v, a);
  EXPECT_NEAR(x[1], u_static(1), 1e-6 * std::abs(u_static(1)));
  EXPECT_NEAR(x[1], -(k1 + k2) * 250.0 / (k1 * k2), 1e-6 * std::abs(x[1]));
  for (int i : {0, 2, 3, 4, 5}) EXPECT_EQ(x[i], 0.0) << i;
  EXPECT_EQ(integ.steps_taken(), 60 * 1024);
}

}  // namespace
}  // namespace marths::numsub
