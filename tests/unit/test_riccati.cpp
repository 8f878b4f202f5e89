// The DARE solver and the ZOH discretisation against closed forms and
// against scipy (scipy.linalg.solve_discrete_are, scipy.signal.cont2discrete,
// Debian's python3-scipy) on the identified rig discretised at 4096 Hz.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <unistd.h>

#include "services/marths/design/feedforward.hpp"
#include "services/marths/design/riccati.hpp"

namespace marths::design {
namespace {

TEST(Riccati, ScalarClosedForm) {
  // x = a^2 x - a^2 x^2 / (1 + x) + 1  =>  x^2 - a^2 x - 1 = 0.
  const double a = 1.2;
  Eigen::MatrixXd am(1, 1), bm(1, 1), q(1, 1), r(1, 1);
  am << a;
  bm << 1;
  q << 1;
  r << 1;
  const DareResult d = solve_dare(am, bm, q, r);
  EXPECT_NEAR(d.x(0, 0), (a * a + std::sqrt(a * a * a * a + 4)) / 2, 1e-12);
  EXPECT_LT(std::abs(a - d.k(0, 0)), 1.0);  // closed loop stable
}

TEST(Riccati, ZohOfAFirstOrderSystem) {
  Eigen::MatrixXd a(1, 1), b(1, 1), ad, bd;
  a << -50.0;
  b << 50.0;
  zoh(a, b, 1.0 / 4096, ad, bd);
  EXPECT_NEAR(ad(0, 0), std::exp(-50.0 / 4096), 1e-15);
  EXPECT_NEAR(bd(0, 0), 1 - std::exp(-50.0 / 4096), 1e-15);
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

TEST(Riccati, AgreesWithScipyOnTheIdentifiedRig) {
  if (std::system("/usr/bin/python3 -c 'import scipy.linalg, scipy.signal' 2>/dev/null") != 0)
    GTEST_SKIP() << "python3-scipy not installed";
  const StateSpace m = load_model(std::filesystem::path(MARTHS_DATA_DIR) / "models/paper-sdof-model.json");
  const double dt = 1.0 / 4096;
  Eigen::MatrixXd ad, bd;
  zoh(m.a, m.b, dt, ad, bd);
  // LQR on the tracking output: Q = C' C (m^2, rad^2), R = 1e-2 I.
  const Eigen::MatrixXd q = m.c.transpose() * m.c;
  const Eigen::MatrixXd r = 1e-2 * Eigen::MatrixXd::Identity(6, 6);
  const DareResult d = solve_dare(ad, bd, q, r);
  EXPECT_LT(d.residual, 1e-9);
  const Eigen::VectorXcd ev = (ad - bd * d.k).eigenvalues();
  for (Eigen::Index i = 0; i < ev.size(); ++i) EXPECT_LT(std::abs(ev(i)), 1.0);

  const auto dir = std::filesystem::temp_directory_path() / ("marths_riccati_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  {
    std::ofstream o(dir / "in.txt");
    write(o, m.a);
    write(o, m.b);
    write(o, q);
    write(o, r);
    write(o, ad);
    write(o, bd);
  }
  const std::string py =
      "import numpy as np, scipy.linalg as L, scipy.signal as S, sys\n"
      "f = open(sys.argv[1]); t = f.read().split(); p = 0; M = []\n"
      "for _ in range(6):\n"
      "    r, c = int(t[p]), int(t[p + 1]); p += 2\n"
      "    M.append(np.array(t[p:p + r * c], float).reshape(r, c)); p += r * c\n"
      "A, B, Q, R, Ad0, Bd0 = M\n"
      "Ad, Bd, _, _, _ = S.cont2discrete((A, B, np.eye(A.shape[0]), np.zeros((A.shape[0], B.shape[1]))), "
      "1.0 / 4096, method='zoh')\n"
      "X = L.solve_discrete_are(Ad0, Bd0, Q, R)\n"
      "with open(sys.argv[2], 'w') as o:\n"
      "    for m in (Ad, Bd, X):\n"
      "        o.write('%d %d\\n' % m.shape); np.savetxt(o, m, fmt='%.17g')\n";
  { std::ofstream(dir / "dare.py") << py; }
  ASSERT_EQ(std::system(("/usr/bin/python3 " + (dir / "dare.py").string() + " " + (dir / "in.txt").string() + " " +
                         (dir / "out.txt").string())
                            .c_str()),
            0);
  std::ifstream in(dir / "out.txt");
  const Eigen::MatrixXd ad_s = read(in), bd_s = read(in), x_s = read(in);
  // Relative to the largest entry: the companion form's B holds numerator
  // coefficients up to ~1e8.
  EXPECT_LT((ad - ad_s).cwiseAbs().maxCoeff() / ad_s.cwiseAbs().maxCoeff(), 1e-10);
  EXPECT_LT((bd - bd_s).cwiseAbs().maxCoeff() / bd_s.cwiseAbs().maxCoeff(), 1e-10);
  // The DARE on the same (Ad, Bd): scipy's Schur method against the doubling.
  std::printf("ZOH: relative difference to scipy Ad %.3g Bd %.3g\n", (ad - ad_s).cwiseAbs().maxCoeff() / ad_s.cwiseAbs().maxCoeff(), (bd - bd_s).cwiseAbs().maxCoeff() / bd_s.cwiseAbs().maxCoeff());
  const double rel = (d.x - x_s).cwiseAbs().maxCoeff() / x_s.cwiseAbs().maxCoeff();
  std::printf("DARE: SDA %d iterations, relative difference to scipy %.3g, residual %.3g\n", d.iterations, rel, d.residual);
  EXPECT_LT(rel, 1e-9) << "SDA " << d.iterations << " iterations";
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace marths::design
