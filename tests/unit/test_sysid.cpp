// System identification math, each part alone: the excitation, the H1
// estimator against a known discrete system, the MIMO fit against a known
// rational model, and the emulator's linearised response against the
// emulator itself (LbcbPlant stepped directly, no DDS).
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <numbers>
#include <random>

#include "common/config.hpp"
#include "common/lbcb_geometry.hpp"
#include "common/lbcb_kinematics.hpp"
#include "services/plant/lbcb_config.hpp"
#include "services/plant/lbcb_plant.hpp"
#include "services/marths/sysid/emulator_frf.hpp"
#include "common/excitation.hpp"
#include "services/marths/sysid/fit.hpp"
#include "services/marths/sysid/frf.hpp"

namespace marths::sysid {
namespace {

using cd = std::complex<double>;
constexpr double kPi = std::numbers::pi;
const std::string kPaper = std::string(MARTHS_SOURCE_DIR) + "/deploy/examples/paper-sdof.yaml";

// ------------------------------------------------------------- excitation

TEST(Excitation, BandLimitedIndependentAndFaded) {
  ExcitationParams p;
  p.rate_hz = 1024.0;
  p.duration_s = 40.0;
  p.band_low_hz = 0.1;
  p.band_high_hz = 25.0;
  p.rms = {1e-3, 2e-3, 0.5e-3, 0.004, 0.004, 0.002};
  p.fade_s = 1.0;
  const Excitation e = make_excitation(p);
  const auto n = static_cast<int>(e.x.size());
  ASSERT_EQ(n, 40 * 1024 + 1);
  const int fade = 1024;
  for (int d = 0; d < 6; ++d) {
    // Starts and ends at rest: nothing steps.
    EXPECT_EQ(e.x.front()[d], 0.0);
    EXPECT_NEAR(e.x.back()[d], 0.0, 1e-12);
    double ss = 0.0;
    for (int k = fade; k < n - fade; ++k) ss += e.x[k][d] * e.x[k][d];
    // The rms is that of the whole record before the fades: the middle
    // keeps it to within the fades' share (2 s of 40).
    EXPECT_NEAR(std::sqrt(ss / (n - 2 * fade)), p.rms[d], 0.06 * p.rms[d]) << d;
    // v and a are the derivatives of x: central differences agree.
    double err_v = 0.0, max_v = 0.0, err_a = 0.0, max_a = 0.0;
    for (int k = 1; k + 1 < n; ++k) {
      const double dv = (e.x[k + 1][d] - e.x[k - 1][d]) / (2 * e.dt);
      const double da = (e.x[k + 1][d] - 2 * e.x[k][d] + e.x[k - 1][d]) / (e.dt * e.dt);
      err_v = std::max(err_v, std::abs(dv - e.v[k][d]));
      max_v = std::max(max_v, std::abs(e.v[k][d]));
      err_a = std::max(err_a, std::abs(da - e.a[k][d]));
      max_a = std::max(max_a, std::abs(e.a[k][d]));
    }
    // Central differences are off by (ωh)²/6 (velocity) and (ωh)²/12
    // (acceleration): at 25 Hz of 1024 Hz, 3.9e-3 and 2.0e-3.
    EXPECT_LT(err_v, 3.9e-3 * max_v) << d;
    EXPECT_LT(err_a, 2.0e-3 * max_a) << d;
  }
  // Independent across DOF: sample correlations near zero.
  for (int a = 0; a < 6; ++a)
    for (int b = a + 1; b < 6; ++b) {
      double sab = 0.0, saa = 0.0, sbb = 0.0;
      for (int k = 0; k < n; ++k) {
        sab += e.x[k][a] * e.x[k][b];
        saa += e.x[k][a] * e.x[k][a];
        sbb += e.x[k][b] * e.x[k][b];
      }
      EXPECT_LT(std::abs(sab) / std::sqrt(saa * sbb), 0.06) << a << " " << b;
    }
  // Band-limited: the H1 estimate's input spectrum has (almost) no power
  // above the band; the fades leak a little.
  Eigen::MatrixXd u(n, 6);
  for (int k = 0; k < n; ++k)
    for (int d = 0; d < 6; ++d) u(k, d) = e.x[k][d];
  const FrfEstimate est = estimate_h1(u, u, p.rate_hz, {2048, 1024});
  for (int d = 0; d < 6; ++d) {
    double in_band = 0.0, above = 0.0;
    for (std::size_t b = 0; b < est.f.size(); ++b) {
      const double g = est.guu[b](d, d).real();
      (est.f[b] <= 25.0 ? in_band : above) += est.f[b] > 30.0 || est.f[b] <= 25.0 ? g : 0.0;
    }
    EXPECT_LT(above, 1e-4 * in_band) << d;
  }
}

TEST(Excitation, BadParametersNameTheField) {
  ExcitationParams p;
  p.rms.fill(1e-3);
  p.band_high_hz = 600.0;
  try {
    make_excitation(p);
    FAIL() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("sysid.band_high"), std::string::npos) << e.what();
  }
  p.band_high_hz = 25.0;
  p.duration_s = 1.5;
  EXPECT_THROW(make_excitation(p), ConfigError);
}

TEST(Excitation, LimitsAreCheckedBeforeAnythingMoves) {
  TestDefinition t = load_test(kPaper, {"sysid.rms=[20 mm, 1 mm, 1 mm, 0.1 deg, 0.1 deg, 0.1 deg]", "sysid.duration=10"});
  const Excitation e = make_excitation(excitation_params(t));
  try {
    check_limits(e, t);
    FAIL() << "no error";
  } catch (const ConfigError& err) {
    EXPECT_NE(std::string(err.what()).find("sysid.rms[0]"), std::string::npos) << err.what();
  }
  t = load_test(kPaper, {"sysid.duration=10"});
  EXPECT_NO_THROW(check_limits(make_excitation(excitation_params(t)), t));
}

// ------------------------------------------------------------- H1

// A known 2-input, 2-output discrete system:
//   y0 = G1(z) u0 + 0.3 z⁻³ u1,   y1 = 0.5 u0 + G2(z) u1,
// G1 = 0.2 / (1 − 0.8 z⁻¹), G2 = (0.1 + 0.1 z⁻¹) / (1 − 1.2 z⁻¹ + 0.5 z⁻²).
struct KnownSystem {
  static Eigen::Matrix2cd h(double f, double fs) {
    const cd zi = std::exp(cd(0.0, -2.0 * kPi * f / fs));
    Eigen::Matrix2cd g;
    g(0, 0) = 0.2 / (1.0 - 0.8 * zi);
    g(0, 1) = 0.3 * zi * zi * zi;
    g(1, 0) = 0.5;
    g(1, 1) = (0.1 + 0.1 * zi) / (1.0 - 1.2 * zi + 0.5 * zi * zi);
    return g;
  }
  static void simulate(const Eigen::MatrixXd& u, Eigen::MatrixXd& y) {
    const Eigen::Index n = u.rows();
    y = Eigen::MatrixXd::Zero(n, 2);
    double g1 = 0.0, g2a = 0.0, g2b = 0.0;
    for (Eigen::Index k = 0; k < n; ++k) {
      g1 = 0.8 * g1 + 0.2 * u(k, 0);
      const double g2 = 1.2 * g2a - 0.5 * g2b + 0.1 * u(k, 1) + (k > 0 ? 0.1 * u(k - 1, 1) : 0.0);
      g2b = g2a;
      g2a = g2;
      y(k, 0) = g1 + (k >= 3 ? 0.3 * u(k - 3, 1) : 0.0);
      y(k, 1) = 0.5 * u(k, 0) + g2;
    }
  }
};

TEST(H1, MatchesTheAnalyticResponseOfAKnownSystem) {
  const double fs = 1000.0;
  const Eigen::Index n = 200000;
  std::mt19937_64 rng(7);
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::MatrixXd u(n, 2), y;
  for (Eigen::Index k = 0; k < n; ++k) {
    u(k, 0) = normal(rng);
    u(k, 1) = 2.0 * normal(rng);
  }
  KnownSystem::simulate(u, y);
  const FrfEstimate e = estimate_h1(u, y, fs, {1024, 512});
  EXPECT_EQ(e.averages, (n - 512) / 512);
  double worst = 0.0, min_coh = 1.0, ss = 0.0;
  int lines = 0;
  for (std::size_t b = 2; b + 1 < e.f.size(); ++b) {
    const Eigen::Matrix2cd ht = KnownSystem::h(e.f[b], fs);
    worst = std::max(worst, (e.h[b] - ht).cwiseAbs().maxCoeff());
    ss += (e.h[b] - ht).squaredNorm() / 4.0;
    ++lines;
    min_coh = std::min(min_coh, e.coherence[b].minCoeff());
  }
  // Noise-free: what is left is the window's leakage of the transients
  // (scipy's csd gives the same, rms 4e-4, max 5.5e-3 on the first line
  // beside DC, where the constant detrend takes part of the signal: that
  // line is left out here).
  EXPECT_LT(worst, 2e-3);
  EXPECT_LT(std::sqrt(ss / lines), 1e-3);
  EXPECT_GT(min_coh, 0.999);
  // The density scale (scipy's 'density'): white noise of variance σ² has
  // the one-sided density 2σ²/fs.
  double mean0 = 0.0, mean1 = 0.0;
  for (std::size_t b = 1; b + 1 < e.f.size(); ++b) {
    mean0 += e.guu[b](0, 0).real();
    mean1 += e.guu[b](1, 1).real();
  }
  mean0 /= static_cast<double>(e.f.size() - 2);
  mean1 /= static_cast<double>(e.f.size() - 2);
  EXPECT_NEAR(mean0, 2.0 / fs, 0.02 * 2.0 / fs);
  EXPECT_NEAR(mean1, 8.0 / fs, 0.02 * 8.0 / fs);
}

TEST(H1, CoherenceDropsAsOutputNoiseSays) {
  // y0 = u0 + u1 + noise of variance 1, inputs of variance 1 each:
  // γ² = 2 / (2 + 1) at every line; y1 = u0 - u1 with no noise: γ² = 1.
  const Eigen::Index n = 400000;
  std::mt19937_64 rng(9);
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::MatrixXd u(n, 2), y(n, 2);
  for (Eigen::Index k = 0; k < n; ++k) {
    u(k, 0) = normal(rng);
    u(k, 1) = normal(rng);
    y(k, 0) = u(k, 0) + u(k, 1) + normal(rng);
    y(k, 1) = u(k, 0) - u(k, 1);
  }
  const FrfEstimate e = estimate_h1(u, y, 1.0, {256, 128});
  double mean = 0.0;
  for (std::size_t b = 1; b + 1 < e.f.size(); ++b) {
    mean += e.coherence[b](0);
    EXPECT_NEAR(e.coherence[b](1), 1.0, 1e-9);
    EXPECT_NEAR(std::abs(e.h[b](0, 0) - 1.0), 0.0, 0.08);
  }
  mean /= static_cast<double>(e.f.size() - 2);
  EXPECT_NEAR(mean, 2.0 / 3.0, 0.01);
}

TEST(H1, BadRecordsAreRefused) {
  Eigen::MatrixXd u = Eigen::MatrixXd::Random(100, 2), y = Eigen::MatrixXd::Random(99, 2);
  EXPECT_THROW(estimate_h1(u, y, 1.0, {64, 32}), std::invalid_argument);
  EXPECT_THROW(estimate_h1(u, u, 1.0, {128, 64}), std::invalid_argument);
  EXPECT_THROW(estimate_h1(u, u, 1.0, {64, 64}), std::invalid_argument);
}

// ------------------------------------------------------------- fit

// A known 3x3 model of order 4 per row, with the servo loop's character
// (unity DC on the diagonal, lag), sampled on the lines of a Welch estimate.
MimoModel known_model() {
  MimoModel m;
  m.inputs = 3;
  const double w1 = 2 * kPi * 12.0, w2 = 2 * kPi * 45.0;
  for (int i = 0; i < 3; ++i) {
    const double a = w1 * (1.0 + 0.1 * i), b = w2 * (1.0 - 0.05 * i);
    const double z1 = 0.7, z2 = 0.4;
    // (s² + 2 z1 a s + a²)(s² + 2 z2 b s + b²), ascending.
    const Eigen::Vector3d p1(a * a, 2 * z1 * a, 1.0), p2(b * b, 2 * z2 * b, 1.0);
    Eigen::VectorXd den = Eigen::VectorXd::Zero(5);
    for (int x = 0; x < 3; ++x)
      for (int y = 0; y < 3; ++y) den(x + y) += p1(x) * p2(y);
    RowModel r;
    r.den = den.head(4);
    r.num = Eigen::MatrixXd::Zero(3, 4);
    for (int j = 0; j < 3; ++j) {
      const double g = i == j ? 1.0 : 0.02 * (1 + i + 2 * j);
      r.num(j, 0) = g * den(0);
      r.num(j, 1) = i == j ? 0.0 : g * den(0) / (2 * kPi * 30.0);  // a zero in the coupling
    }
    m.rows.push_back(r);
  }
  return m;
}

TEST(Fit, RecoversAKnownRationalModel) {
  const MimoModel truth = known_model();
  std::vector<double> f;
  std::vector<Eigen::MatrixXcd> h;
  std::vector<Eigen::VectorXd> coh;
  for (int k = 0; k <= 120; ++k) {
    f.push_back(0.5 * k);
    h.push_back(truth.eval(0.5 * k));
    coh.push_back(Eigen::VectorXd::Constant(3, 0.99));
  }
  FitOptions o;
  o.order = 4;
  o.f_min = 0.5;
  o.f_max = 25.0;
  o.in_scale = Eigen::VectorXd::Ones(3);
  o.out_scale = Eigen::VectorXd::Ones(3);
  const MimoModel m = fit_mimo(f, h, coh, o);
  double worst = 0.0;
  for (int k = 1; k <= 50; ++k) worst = std::max(worst, (m.eval(0.5 * k) - truth.eval(0.5 * k)).cwiseAbs().maxCoeff());
  EXPECT_LT(worst, 1e-6);
  // Stable, and the DC gains of the truth.
  for (const RowModel& r : m.rows)
    for (Eigen::Index k = 0; k < r.poles.size(); ++k) EXPECT_LT(r.poles(k).real(), 0.0);
  EXPECT_LT((m.eval(0.0) - truth.eval(0.0)).cwiseAbs().maxCoeff(), 1e-6);
  // The state-space realisation has the same response: C (jωI − A)⁻¹ B.
  const StateSpace ss = m.realize();
  ASSERT_EQ(ss.a.rows(), 12);
  for (double fq : {0.0, 3.0, 17.5, 40.0}) {
    const cd s(0.0, 2 * kPi * fq);
    const Eigen::MatrixXcd x = (s * Eigen::MatrixXcd::Identity(12, 12) - ss.a.cast<cd>()).partialPivLu().solve(ss.b.cast<cd>());
    const Eigen::MatrixXcd hs = ss.c.cast<cd>() * x + ss.d.cast<cd>();
    EXPECT_LT((hs - m.eval(fq)).cwiseAbs().maxCoeff(), 1e-9 * (1.0 + m.eval(fq).cwiseAbs().maxCoeff())) << fq;
  }
}

TEST(Fit, TooFewLinesIsAnError) {
  std::vector<double> f{1.0, 2.0};
  std::vector<Eigen::MatrixXcd> h(2, Eigen::MatrixXcd::Ones(1, 1));
  std::vector<Eigen::VectorXd> c(2, Eigen::VectorXd::Ones(1));
  FitOptions o;
  o.order = 4;
  o.in_scale = Eigen::VectorXd::Ones(1);
  o.out_scale = Eigen::VectorXd::Ones(1);
  EXPECT_THROW(fit_mimo(f, h, c, o), std::invalid_argument);
}

// ------------------------------------------------------------- the emulator

// The emulator stepped directly (its own nonlinear equations, RK4), driven
// as the controller drives it in lockstep: commands linearly interpolated
// between simulation steps through the nominal inverse kinematics, the
// measurement by the nominal forward kinematics of the true (noise-free)
// string pots after the command of tick kN. A sine of 0.5 mm or 0.1° in one
// DOF; its steady-state response must be emulator_frf's column.
TEST(EmulatorFrf, AgreesWithTheEmulatorDrivenBySines) {
  const TestDefinition t = load_test(kPaper);
  const int n = t.ticks_per_step();
  const double dt_c = 1.0 / t.control_rate_hz, dt_s = 1.0 / t.sim_rate_hz;
  const lbcb::Geometry nominal = lbcb::load_pin_file(t.plant.lbcb.pins.string());
  const lbcb::LbcbKinematics ctrl(nominal, lbcb::string_pots_along_axes(nominal, t.plant.lbcb.string_pot_offset));
  const std::vector<double> freqs{1.0, 8.0, 20.0};
  const std::vector<Eigen::MatrixXcd> ref = emulator_frf(t, freqs);
  for (int dof : {0, 2, 4}) {
    for (std::size_t q = 0; q < freqs.size(); ++q) {
      plant::LbcbPlant p(plant::lbcb_params_from(t), dt_c);
      const double f = freqs[q];
      const double amp = dof < 3 ? 0.5e-3 : 0.1 * kPi / 180.0;
      // 2 s to settle, then whole periods over 1 s.
      const int settle = 2 * static_cast<int>(t.sim_rate_hz), span = static_cast<int>(t.sim_rate_hz);
      auto target = [&](int k) { return amp * std::sin(2 * kPi * f * k * dt_s); };
      Eigen::VectorXcd acc = Eigen::VectorXcd::Zero(6);
      lbcb::Vec6 pose{};
      for (int k = 0; k < settle + span; ++k) {
        // Measurement of step k: the state after the command of tick kN.
        if (k >= settle) {
          lbcb::Vec6 meas = pose;
          ASSERT_TRUE(ctrl.forward(p.string_pot_lengths(), meas));
          pose = meas;
          const cd ph = std::exp(cd(0.0, -2 * kPi * f * k * dt_s));
          for (int i = 0; i < 6; ++i) acc(i) += meas[i] * ph;
        }
        for (int j = 1; j <= n; ++j) {
          lbcb::Vec6 c{}, s{};
          c[dof] = target(k) + (static_cast<double>(j) / n) * (target(k + 1) - target(k));
          ctrl.inverse(c, s);
          p.step(s);
        }
      }
      // amp·sin(ωt) = amp/(2j) e^{jωt} + c.c.: the mean of y e^{−jωt} is H amp/(2j).
      const Eigen::VectorXcd h_sim = acc / static_cast<double>(span) * cd(0.0, 2.0 / amp);
      for (int i = 0; i < 6; ++i) {
        const cd r = ref[q](i, dof);
        const double scale = i == dof ? std::abs(r) : std::abs(ref[q](dof, dof));
        // What is left: the geometry's second-order terms at 0.5 mm or 0.1°
        // (the sine's harmonics do not project on e^{jωt}) and FK's tolerance.
        EXPECT_LT(std::abs(h_sim(i) - r), 1e-4 * scale) << "output " << i << " input " << dof << " f " << f
                                                          << ": sim " << h_sim(i) << " linearised " << r;
      }
    }
  }
}

TEST(EmulatorFrf, DiagonalIsNearUnityAtLowFrequencyWithLag) {
  const TestDefinition t = load_test(kPaper);
  const std::vector<Eigen::MatrixXcd> h = emulator_frf(t, {0.05, 1.0, 10.0, 20.0});
  for (int i = 0; i < 6; ++i) {
    EXPECT_NEAR(std::abs(h[0](i, i)), 1.0, 0.1) << i;   // pin errors: the box is uncalibrated here
    EXPECT_LT(std::arg(h[1](i, i)), 0.0) << i;          // lag
    EXPECT_LT(std::arg(h[2](i, i)), std::arg(h[1](i, i))) << i;
  }
}

}  // namespace
}  // namespace marths::sysid
