// The LQG/LTR feedback design (services/marths/design/lqg.hpp) on the identified
// paper rig with the checked-in weights, against scipy
// (scipy.linalg.solve_discrete_are for both Riccati equations, numpy for the
// closed-loop eigenvalues and the input sensitivity), and the controller's
// real-time Feedback block against the design's compensator state space.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>

#include <unistd.h>

#include "common/config.hpp"
#include "services/controller/feedback.hpp"
#include "services/marths/design/feedforward.hpp"
#include "services/marths/design/lqg.hpp"
#include "services/marths/design/riccati.hpp"
#include "services/marths/sysid/emulator_frf.hpp"

namespace marths::design {
namespace {

const std::filesystem::path kData(MARTHS_DATA_DIR);

LqgDesign paper_design() {
  const StateSpace m = load_model(kData / "models/paper-sdof-model.json");
  return design_lqg(m, 1.0 / 4096, load_weights(kData / "models/paper-sdof-lqg.yaml"));
}

void write(std::ofstream& o, const Eigen::MatrixXd& m) {
  o.precision(17);
  o << m.rows() << " " << m.cols() << "\n" << m << "\n";
}

Eigen::MatrixXd read(std::ifstream& in) {
  Eigen::Index r = 0, c = 0;
  in >> r >> c;
  Eigen::MatrixXd m(r, c);
  for (Eigen::Index i = 0; i < r; ++i)
    for (Eigen::Index j = 0; j < c; ++j) in >> m(i, j);
  return m;
}

Eigen::MatrixXd diag6(const Array6d& v, bool sq = false) {
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(6, 6);
  for (int i = 0; i < 6; ++i) m(i, i) = sq ? v[static_cast<std::size_t>(i)] * v[static_cast<std::size_t>(i)] : v[static_cast<std::size_t>(i)];
  return m;
}

double rel(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).cwiseAbs().maxCoeff() / b.cwiseAbs().maxCoeff();
}

// Separation: the loop's poles are the LQR's (with the integral states) and
// the estimator's; each of those has a closed-loop pole next to it.
void expect_separation(const LqgDesign& d) {
  const Eigen::Index n = d.ad.rows();
  Eigen::MatrixXd aa = Eigen::MatrixXd::Zero(n + 6, n + 6), ba = Eigen::MatrixXd::Zero(n + 6, 6), ka(6, n + 6);
  aa.topLeftCorner(n, n) = d.ad;
  aa.bottomLeftCorner(6, n) = d.dt * d.c;
  aa.bottomRightCorner(6, 6) = Eigen::MatrixXd::Identity(6, 6);
  ba.topRows(n) = d.bd;
  ka << d.kx, d.kz;
  const Eigen::VectorXcd e_lqr = (aa - ba * ka).eigenvalues();
  const Eigen::VectorXcd e_kf = (d.ad * (Eigen::MatrixXd::Identity(n, n) - d.m * d.c)).eigenvalues();
  const Eigen::VectorXcd e_cl = closed_loop(d).eigenvalues();
  ASSERT_EQ(e_cl.size(), e_lqr.size() + e_kf.size());
  for (const Eigen::VectorXcd* set : {&e_lqr, &e_kf}) {
    for (Eigen::Index i = 0; i < set->size(); ++i) {
      double best = 1e9;
      for (Eigen::Index j = 0; j < e_cl.size(); ++j) best = std::min(best, std::abs((*set)(i) - e_cl(j)));
      EXPECT_LT(best, 1e-6) << "pole " << (*set)(i);
    }
  }
}

TEST(Lqg, StableClosedLoopAndSeparation) {
  const LqgDesign d = paper_design();
  const Eigen::Index n = d.ad.rows();
  EXPECT_EQ(n, 24);
  EXPECT_LT(d.max_closed_loop_pole, 1.0);
  EXPECT_LT(d.lqr_residual, 1e-9);
  EXPECT_LT(d.kalman_residual, 1e-9);
  // Separation: the loop's poles are the LQR's and the estimator's.
  expect_separation(d);
  // Margins: the MIMO disk margin (all inputs at once) cannot promise more
  // phase than any single loop has.
  for (int i = 0; i < 6; ++i) {
    EXPECT_LE(d.margins.disk_phase_margin_deg, d.margins.phase_margin_deg[static_cast<std::size_t>(i)] + 1e-6);
    EXPECT_GT(d.margins.phase_margin_deg[static_cast<std::size_t>(i)], 30.0) << "loop " << i;
    EXPECT_GT(d.margins.gain_margin_db[static_cast<std::size_t>(i)], 6.0) << "loop " << i;
  }
  EXPECT_GT(d.margins.disk_alpha, 0.4);
  std::printf("LQG: |z| max %.6f; PM x %.1f deg at %.2f Hz, GM x %.1f dB; disk alpha %.3f (+-%.1f dB, +-%.1f deg); "
              "Ms %.3f at %.2f Hz; |S_xx(1 Hz)| %.3f\n",
              d.max_closed_loop_pole, d.margins.phase_margin_deg[0], d.margins.crossover_hz[0],
              d.margins.gain_margin_db[0], d.margins.disk_alpha, d.margins.disk_gain_margin_db,
              d.margins.disk_phase_margin_deg, d.margins.peak_sensitivity, d.margins.peak_sensitivity_hz,
              d.margins.sensitivity_1hz[0]);
}

TEST(Lqg, AgreesWithScipy) {
  if (std::system("/usr/bin/python3 -c 'import scipy.linalg' 2>/dev/null") != 0)
    GTEST_SKIP() << "python3-scipy not installed";
  const LqgDesign d = paper_design();
  const LqgWeights& w = d.weights;
  const Eigen::Index n = d.ad.rows();
  // The equations as the header states them, built here independently.
  Eigen::MatrixXd aa = Eigen::MatrixXd::Zero(n + 6, n + 6), ba = Eigen::MatrixXd::Zero(n + 6, 6);
  aa.topLeftCorner(n, n) = d.ad;
  aa.bottomLeftCorner(6, n) = d.dt * d.c;
  aa.bottomRightCorner(6, 6) = Eigen::MatrixXd::Identity(6, 6);
  ba.topRows(n) = d.bd;
  Eigen::MatrixXd q = Eigen::MatrixXd::Zero(n + 6, n + 6);
  q.topLeftCorner(n, n) = d.c.transpose() * diag6(w.error) * d.c;
  q.bottomRightCorner(6, 6) = diag6(w.integral);
  const Eigen::MatrixXd r = diag6(w.command);
  const Eigen::MatrixXd wn = w.ltr_q * w.ltr_q * d.bd * diag6(w.input_noise, true) * d.bd.transpose();
  const Eigen::MatrixXd v = diag6(w.sensor_noise, true);
  Eigen::MatrixXd ak, bk, ck, dk;
  compensator_state_space(d, ak, bk, ck, dk);
  const auto dir = std::filesystem::temp_directory_path() / ("marths_lqg_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  {
    std::ofstream o(dir / "in.txt");
    for (const Eigen::MatrixXd* m : std::initializer_list<const Eigen::MatrixXd*>{
             &aa, &ba, &q, &r, &wn, &v, &d.ad, &d.bd, &d.c, &ak, &bk, &ck, &dk})
      write(o, *m);
  }
  const std::string py =
      "import numpy as np, scipy.linalg as L, sys\n"
      "t = open(sys.argv[1]).read().split(); p = 0; M = []\n"
      "while p < len(t):\n"
      "    r, c = int(t[p]), int(t[p + 1]); p += 2\n"
      "    M.append(np.array(t[p:p + r * c], float).reshape(r, c)); p += r * c\n"
      "Aa, Ba, Q, R, W, V, Ad, Bd, C, Ak, Bk, Ck, Dk = M\n"
      "X = L.solve_discrete_are(Aa, Ba, Q, R)\n"
      "K = np.linalg.solve(R + Ba.T @ X @ Ba, Ba.T @ X @ Aa)\n"
      "P = L.solve_discrete_are(Ad.T, C.T, W, V)\n"
      "Mk = P @ C.T @ np.linalg.inv(C @ P @ C.T + V)\n"
      "n = Ad.shape[0]; nk = Ak.shape[0]\n"
      "Acl = np.block([[Ad - Bd @ Dk @ C, Bd @ Ck], [-Bk @ C, Ak]])\n"
      "rho = np.max(np.abs(np.linalg.eigvals(Acl)))\n"
      "ms = 0.0\n"
      "for f in np.geomspace(0.01, 2048 * 0.999999, 2000):\n"
      "    z = np.exp(2j * np.pi * f / 4096)\n"
      "    G = C @ np.linalg.solve(z * np.eye(n) - Ad, Bd)\n"
      "    Kz = Ck @ np.linalg.solve(z * np.eye(nk) - Ak, Bk) + Dk\n"
      "    S = np.linalg.inv(np.eye(6) + Kz @ G)\n"
      "    ms = max(ms, np.linalg.svd(S, compute_uv=False)[0])\n"
      "with open(sys.argv[2], 'w') as o:\n"
      "    for m in (K, Mk, np.array([[rho, ms]])):\n"
      "        o.write('%d %d\\n' % m.shape); np.savetxt(o, m, fmt='%.17g')\n";
  { std::ofstream(dir / "lqg.py") << py; }
  ASSERT_EQ(std::system(("/usr/bin/python3 " + (dir / "lqg.py").string() + " " + (dir / "in.txt").string() + " " +
                         (dir / "out.txt").string())
                            .c_str()),
            0);
  std::ifstream in(dir / "out.txt");
  const Eigen::MatrixXd k_s = read(in), m_s = read(in), misc = read(in);
  Eigen::MatrixXd k(6, n + 6);
  k << d.kx, d.kz;
  std::printf("LQG vs scipy: K %.3g, M %.3g (relative to the largest entry); closed-loop |z| max %.9f (scipy %.9f); "
              "max sigma(S) %.6f (numpy %.6f)\n",
              rel(k, k_s), rel(d.m, m_s), d.max_closed_loop_pole, misc(0, 0), d.margins.peak_sensitivity, misc(0, 1));
  EXPECT_LT(rel(k, k_s), 1e-7);
  EXPECT_LT(rel(d.m, m_s), 1e-7);
  EXPECT_LT(misc(0, 0), 1.0);
  EXPECT_NEAR(d.max_closed_loop_pole, misc(0, 0), 1e-9);
  EXPECT_NEAR(d.margins.peak_sensitivity, misc(0, 1), 1e-6 * misc(0, 1));
  std::filesystem::remove_all(dir);
}

FeedbackMatrices matrices(const LqgDesign& d) {
  FeedbackMatrices f;
  f.dt = d.dt;
  f.ad = d.ad;
  f.bd = d.bd;
  f.c = d.c;
  f.kx = d.kx;
  f.kz = d.kz;
  f.m = d.m;
  f.limit = d.weights.limit;
  f.filter = d.filter;
  return f;
}

TEST(Feedback, RealTimeBlockIsTheDesignedCompensator) {
  const LqgDesign d = paper_design();
  FeedbackMatrices f = matrices(d);
  f.limit.fill(1e3);  // never reached here
  controller::Feedback fb(f, d.dt);
  Eigen::MatrixXd ak, bk, ck, dk;
  compensator_state_space(d, ak, bk, ck, dk);
  Eigen::VectorXd s = Eigen::VectorXd::Zero(ak.rows());
  std::mt19937_64 rng(3);
  std::normal_distribution<double> nd(0.0, 1e-4);
  double worst = 0, size = 0;
  for (int k = 0; k < 2000; ++k) {
    Vec6 e{}, u{};
    Eigen::VectorXd ev(6);
    for (int i = 0; i < 6; ++i) ev(i) = e[static_cast<std::size_t>(i)] = nd(rng) + 1e-4 * std::sin(0.003 * k);
    fb.update(e, u);
    const Eigen::VectorXd ur = ck * s + dk * ev;
    s = ak * s + bk * ev;
    for (int i = 0; i < 6; ++i) {
      worst = std::max(worst, std::abs(u[static_cast<std::size_t>(i)] - ur(i)));
      size = std::max(size, std::abs(ur(i)));
    }
  }
  EXPECT_GT(size, 1e-6);
  EXPECT_LT(worst, 1e-9 * size);
  EXPECT_EQ(fb.limited_ticks(), 0u);
}

TEST(Feedback, LimitsAndAntiWindup) {
  const LqgDesign d = paper_design();
  FeedbackMatrices f = matrices(d);
  f.limit.fill(1e-5);
  controller::Feedback fb(f, d.dt);
  const Vec6 e{1e-3, 0, 0, 0, 0, 0};  // a large constant error
  Vec6 u{};
  for (int k = 0; k < 4096; ++k) {
    fb.update(e, u);
    for (int i = 0; i < 6; ++i) EXPECT_LE(std::abs(u[static_cast<std::size_t>(i)]), 1e-5);
  }
  // Saturated from the start: nothing integrated.
  EXPECT_EQ(fb.limited_ticks(), 4096u);
  for (double z : fb.integral()) EXPECT_EQ(z, 0.0);
  EXPECT_DOUBLE_EQ(u[0], 1e-5);  // pushing towards the error, at the limit
}

TEST(Feedback, RefusesAnotherControlRate) {
  const LqgDesign d = paper_design();
  try {
    controller::Feedback fb(matrices(d), 1.0 / 2048);
    FAIL() << "no error";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("4096"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("2048"), std::string::npos) << e.what();
  }
}

TEST(Lqg, BadWeightsAreNamed) {
  const auto dir = std::filesystem::temp_directory_path() / ("marths_lqgw_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  auto expect = [&](const std::string& yaml, const std::string& needle) {
    const auto p = dir / "w.yaml";
    { std::ofstream(p) << yaml; }
    try {
      (void)load_weights(p);
      ADD_FAILURE() << "no error for " << yaml;
    } catch (const std::exception& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  expect("lqg: {eror: 1}\n", "lqg.eror");
  expect("lqg: {command: [1, 1, 0, 1, 1, 1]}\n", "lqg.command[2]");
  expect("lqg: {integral: [1, 1, 1, 0, 0, 0]}\n", "lqg.integral");
  expect("lqg: {sensor_noise: -1}\n", "lqg.sensor_noise[0]");
  expect("lqg: {ltr_q: abc}\n", "lqg.ltr_q");
  expect("weights: {}\n", "'lqg'");
  std::filesystem::remove_all(dir);
}

// The faster design of the README: data/models/paper-sdof-lqg-fast.yaml
// (error 10, integral 1000, a 5 Hz roll-off), or the same without the
// roll-off (what tripped the velocity interlock on the paper example).
LqgWeights fast_weights(bool rolloff) {
  LqgWeights w = load_weights(kData / "models/paper-sdof-lqg-fast.yaml");
  EXPECT_EQ(w.rolloff_hz[0], 5.0);
  if (!rolloff) w.rolloff_hz.fill(0.0);
  return w;
}

// Roll-off: F is the ZOH of the second-order Butterworth low-pass, per
// DOF, against scipy.signal (butter analog, cont2discrete zoh); unit DC gain.
TEST(Lqg, RolloffFilterAgreesWithScipy) {
  if (std::system("/usr/bin/python3 -c 'import scipy.signal' 2>/dev/null") != 0)
    GTEST_SKIP() << "python3-scipy not installed";
  const double dt = 1.0 / 4096;
  const Array6d fc{30, 30, 0, 50, 80, 120};  // z passes through
  const OutputFilter f = output_filter(fc, dt);
  ASSERT_EQ(f.states(), 10);
  const Eigen::MatrixXd dc =
      f.cf * (Eigen::MatrixXd::Identity(10, 10) - f.af).inverse() * f.bf + f.df;
  EXPECT_LT((dc - Eigen::MatrixXd::Identity(6, 6)).cwiseAbs().maxCoeff(), 1e-12);
  const double probe[5] = {1.0, 10.0, 30.0, 180.0, 1000.0};
  const auto dir = std::filesystem::temp_directory_path() / ("marths_lqgf_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::string py =
      "import numpy as np, scipy.signal as S, sys\n"
      "with open(sys.argv[1], 'w') as o:\n"
      "    for fc in (30.0, 50.0, 80.0, 120.0):\n"
      "        b, a = S.butter(2, 2 * np.pi * fc, analog=True)\n"
      "        num, den, _ = S.cont2discrete((b, a), 1 / 4096, method='zoh')\n"
      "        for f in (1.0, 10.0, 30.0, 180.0, 1000.0):\n"
      "            z = np.exp(2j * np.pi * f / 4096)\n"
      "            h = np.polyval(num[0], z) / np.polyval(den, z)\n"
      "            o.write('%.17g %.17g\\n' % (h.real, h.imag))\n";
  { std::ofstream(dir / "f.py") << py; }
  ASSERT_EQ(std::system(("/usr/bin/python3 " + (dir / "f.py").string() + " " + (dir / "out.txt").string()).c_str()), 0);
  std::ifstream in(dir / "out.txt");
  const int dofs[4] = {0, 3, 4, 5};
  double worst = 0;
  for (int k : dofs) {
    for (double fr : probe) {
      double re = 0, im = 0;
      in >> re >> im;
      const std::complex<double> z = std::exp(std::complex<double>(0.0, 2.0 * std::numbers::pi * fr * dt));
      const Eigen::MatrixXcd h =
          f.cf.cast<std::complex<double>>() *
              (z * Eigen::MatrixXcd::Identity(10, 10) - f.af.cast<std::complex<double>>()).inverse() *
              f.bf.cast<std::complex<double>>() +
          f.df.cast<std::complex<double>>();
      worst = std::max(worst, std::abs(h(k, k) - std::complex<double>(re, im)) / std::abs(std::complex<double>(re, im)));
      for (int j = 0; j < 6; ++j) {
        if (j != k) {
          EXPECT_EQ(std::abs(h(k, j)), 0.0);  // per DOF
        }
      }
    }
  }
  std::printf("roll-off vs scipy (butter 2, cont2discrete zoh): relative %.3g\n", worst);
  EXPECT_LT(worst, 1e-9);
  std::filesystem::remove_all(dir);
}

// With a roll-off the design plant is the model in series after F: the
// loop's poles are still the LQR's and the estimator's (separation), and
// the margins are those of K(z) G(z) F(z) computed here independently.
TEST(Lqg, RolloffIsPartOfTheDesignAndItsMargins) {
  const StateSpace model = load_model(kData / "models/paper-sdof-model.json");
  const LqgDesign d = design_lqg(model, 1.0 / 4096, fast_weights(true));
  ASSERT_EQ(d.ad.rows(), 24 + 12);
  EXPECT_LT(d.max_closed_loop_pole, 1.0);
  expect_separation(d);
  // max sigma(S) at the filter's input, from the unfiltered ZOH model and F
  // evaluated separately: (I + K G F)^-1.
  Eigen::MatrixXd gad, gbd;
  zoh(d.model.a, d.model.b, d.dt, gad, gbd);
  Eigen::MatrixXd ak, bk, ck, dk;
  compensator_state_space(d, ak, bk, ck, dk);
  using C = std::complex<double>;
  double ms = 0;
  for (int l = 0; l < 2000; ++l) {
    const double f = 0.01 * std::pow(2048.0 / 0.01, l / 1999.0) * (l == 1999 ? 0.999999 : 1.0);
    const C z = std::exp(C(0.0, 2.0 * std::numbers::pi * f * d.dt));
    auto res = [&](const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
      return Eigen::MatrixXcd((z * Eigen::MatrixXcd::Identity(a.rows(), a.rows()) - a.cast<C>()).partialPivLu().solve(b.cast<C>()));
    };
    const Eigen::MatrixXcd g = d.model.c.cast<C>() * res(gad, gbd);
    const Eigen::MatrixXcd ff = d.filter.cf.cast<C>() * res(d.filter.af, d.filter.bf) + d.filter.df.cast<C>();
    const Eigen::MatrixXcd k = ck.cast<C>() * res(ak, bk) + dk.cast<C>();
    const Eigen::MatrixXcd s = (Eigen::MatrixXcd::Identity(6, 6) + k * g * ff).inverse();
    ms = std::max(ms, Eigen::JacobiSVD<Eigen::MatrixXcd>(s).singularValues()(0));
  }
  EXPECT_NEAR(d.margins.peak_sensitivity, ms, 1e-9 * ms);
  // check_on_plant on the design's own (unfiltered) model is the design.
  const PlantCheck self = check_on_plant(d, gad, gbd, d.model.c);
  EXPECT_NEAR(self.max_pole, d.max_closed_loop_pole, 1e-9);
  EXPECT_NEAR(self.margins.peak_sensitivity, d.margins.peak_sensitivity, 1e-9);
  for (int i = 0; i < 6; ++i)
    EXPECT_NEAR(self.margins.phase_margin_deg[static_cast<std::size_t>(i)],
                d.margins.phase_margin_deg[static_cast<std::size_t>(i)], 1e-6);
}

// The cause of the README's failure (the faster design tripped the
// velocity interlock on the paper example): on the identified model it is
// stable with margins, closed on the emulator's own equations (which have
// the box above the model's 25 Hz band) it is not; with the roll-off it is
// stable on both with a disk margin above 0.6 on the emulator's loop
// (measured 0.842, 0.846 on the model). The checked-in gentle weights are
// stable on both.
TEST(Lqg, FastDesignOnTheEmulatorsEquations) {
  const StateSpace model = load_model(kData / "models/paper-sdof-model.json");
  const TestDefinition t = load_test(std::filesystem::path(MARTHS_SOURCE_DIR) / "deploy/examples/paper-sdof.yaml");
  const sysid::EmulatorTickModel em = sysid::emulator_tick_model(t);
  ASSERT_NEAR(em.dt, 1.0 / 4096, 1e-15);
  struct Case {
    const char* name;
    LqgWeights w;
    bool stable_on_emulator;
  };
  const Case cases[3] = {{"checked-in", load_weights(kData / "models/paper-sdof-lqg.yaml"), true},
                         {"fast", fast_weights(false), false},
                         {"fast + roll-off", fast_weights(true), true}};
  for (const Case& c : cases) {
    const LqgDesign d = design_lqg(model, em.dt, c.w);
    const PlantCheck pc = check_on_plant(d, em.phi, em.gamma, em.c);
    std::printf("%s: on the model |z| max %.6f, disk alpha %.3f; on the emulator's equations |z| max %.6f at %.1f Hz, "
                "disk alpha %.3f\n",
                c.name, d.max_closed_loop_pole, d.margins.disk_alpha, pc.max_pole, pc.max_pole_hz,
                pc.margins.disk_alpha);
    EXPECT_LT(d.max_closed_loop_pole, 1.0) << c.name;
    EXPECT_GT(d.margins.disk_alpha, 0.4) << c.name;
    if (c.stable_on_emulator) {
      EXPECT_LT(pc.max_pole, 1.0) << c.name;
      // The roll-off's point: the model's margins hold on the box (0.842).
      if (c.w.rolloff_hz[0] > 0.0) {
        EXPECT_GT(pc.margins.disk_alpha, 0.6) << c.name;
      }
    } else {
      EXPECT_GT(pc.max_pole, 1.0) << c.name;
    }
  }
}

// The real-time block with a roll-off is the designed compensator e -> v
// followed by F, both simulated here from the design's matrices.
TEST(Feedback, RealTimeBlockWithRolloff) {
  const StateSpace model = load_model(kData / "models/paper-sdof-model.json");
  const LqgDesign d = design_lqg(model, 1.0 / 4096, fast_weights(true));
  FeedbackMatrices f = matrices(d);
  f.limit.fill(1e3);
  controller::Feedback fb(f, d.dt);
  EXPECT_EQ(fb.states(), 36);
  Eigen::MatrixXd ak, bk, ck, dk;
  compensator_state_space(d, ak, bk, ck, dk);
  Eigen::VectorXd s = Eigen::VectorXd::Zero(ak.rows()), xf = Eigen::VectorXd::Zero(d.filter.states());
  std::mt19937_64 rng(5);
  std::normal_distribution<double> nd(0.0, 1e-4);
  double worst = 0, size = 0;
  for (int k = 0; k < 2000; ++k) {
    Vec6 e{}, u{};
    Eigen::VectorXd ev(6);
    for (int i = 0; i < 6; ++i) ev(i) = e[static_cast<std::size_t>(i)] = nd(rng) + 1e-4 * std::sin(0.003 * k);
    fb.update(e, u);
    const Eigen::VectorXd v = ck * s + dk * ev;
    s = ak * s + bk * ev;
    const Eigen::VectorXd ur = d.filter.cf * xf + d.filter.df * v;
    xf = d.filter.af * xf + d.filter.bf * v;
    for (int i = 0; i < 6; ++i) {
      worst = std::max(worst, std::abs(u[static_cast<std::size_t>(i)] - ur(i)));
      size = std::max(size, std::abs(ur(i)));
    }
  }
  EXPECT_GT(size, 1e-6);
  EXPECT_LT(worst, 1e-9 * size);
}

TEST(Lqg, BadRolloffIsNamed) {
  const StateSpace model = load_model(kData / "models/paper-sdof-model.json");
  LqgWeights w = fast_weights(false);
  w.rolloff_hz[3] = 2000.0;
  try {
    (void)design_lqg(model, 1.0 / 4096, w);
    FAIL() << "no error";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("lqg.rolloff_hz[3] (rx) = 2000"), std::string::npos) << e.what();
  }
  w.rolloff_hz[3] = -1.0;
  try {
    w.validate("w.yaml");
    FAIL() << "no error";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("lqg.rolloff_hz[3]"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace marths::design
