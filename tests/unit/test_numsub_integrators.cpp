// Integrators at scale against independent references, each bound stated:
//  - linear MDOF vs modal superposition in closed form (step force + ground
//    acceleration ramp, both exactly representable by ZOH / linear inputs),
//  - hysteretic SDOF/2DOF vs CVODE BDF at rtol 1e-10 (bilinear in rate form,
//    an independent formulation of the return mapping),
//  - energy balance over El Centro 1940 NS,
//  - reported (not hidden) Newton non-convergence.
#include "services/numsub/integrators.hpp"
#include "services/numsub/structure_models.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

namespace marths::numsub {
namespace {

constexpr double kDt = 1.0 / 1024.0;
constexpr double kG = 9.80665;

std::string sci(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6e", x);
  return buf;
}

// Closed form from rest of q'' + 2 z w q' + w^2 q = a + b t.
double modal_response(double w, double z, double a, double b, double t) {
  const double c1 = b / (w * w);
  const double c0 = (a - 2.0 * z * b / w) / (w * w);
  const double wd = w * std::sqrt(1.0 - z * z);
  const double A = -c0;
  const double B = (-c1 + z * w * A) / wd;
  return c0 + c1 * t + std::exp(-z * w * t) * (A * std::cos(wd * t) + B * std::sin(wd * t));
}

struct LinearCase {
  Structure s;
  Vec6 r;            // step force on interface 0
  double ag0, rate;  // ground a_g = ag0 + rate t (x)
};

// Modal superposition, with its own eigen-decomposition (not modal_analysis).
Eigen::VectorXd modal_reference(const LinearCase& lc, double t) {
  const Eigen::MatrixXd k(lc.s.K), m(lc.s.M), c(lc.s.C);
  const Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> es(k, m);
  const Eigen::MatrixXd phi = es.eigenvectors();
  const Eigen::MatrixXd b = Eigen::MatrixXd(boundary_matrix(lc.s));
  const Eigen::Map<const Eigen::Matrix<double, 6, 1>> rv(lc.r.data());
  const Eigen::VectorXd fr = -b * rv;
  const Eigen::VectorXd mi = m * lc.s.iota.col(0);
  Eigen::VectorXd u = Eigen::VectorXd::Zero(k.rows());
  for (Eigen::Index i = 0; i < k.rows(); ++i) {
    const double w = std::sqrt(es.eigenvalues()(i));
    const double z = phi.col(i).dot(c * phi.col(i)) / (2.0 * w);  // classical damping
    const double a = phi.col(i).dot(fr) - phi.col(i).dot(mi) * lc.ag0;
    const double bb = -phi.col(i).dot(mi) * lc.rate;
    u += phi.col(i) * modal_response(w, z, a, bb, t);
  }
  return u;
}

LinearCase benchmark_case() {
  LinearCase lc;
  lc.s = make_benchmark_3dof(1000.0);
  // 5 % in the first and third modes (case 1).
  const Modes md = modal_analysis(lc.s);
  apply_rayleigh(lc.s, md.omega(0) / (2 * std::numbers::pi), 0.05,
                 md.omega(2) / (2 * std::numbers::pi), 0.05);
  Interface itf{"top", {2}, Eigen::MatrixXd::Zero(6, 1)};
  itf.T(0, 0) = 1.0;
  lc.s.interfaces.push_back(itf);
  lc.r = {2e3, 0, 0, 0, 0, 0};
  lc.ag0 = 0.5;
  lc.rate = 2.0;
  return lc;
}

LinearCase shear_case() {
  LinearCase lc;
  std::vector<double> m(10), k(10);
  for (int i = 0; i < 10; ++i) {
    m[static_cast<std::size_t>(i)] = 2e5 - 1e4 * i;
    k[static_cast<std::size_t>(i)] = 3e8 - 2e7 * i;
  }
  lc.s = make_shear_building(m, k);
  apply_modal_damping(lc.s, {0.05});
  Interface itf{"floor5", {4}, Eigen::MatrixXd::Zero(6, 1)};
  itf.T(0, 0) = 1.0;
  lc.s.interfaces.push_back(itf);
  lc.r = {-5e4, 0, 0, 0, 0, 0};
  lc.ag0 = -0.3;
  lc.rate = 1.0;
  return lc;
}

// Largest error over 2 s relative to the peak |u| of the reference.
double linear_error(const LinearCase& lc, const IntegratorOptions& o) {
  StructuralIntegrator integ(lc.s, {}, kDt, o);
  const std::array<Vec6, 1> r{lc.r};
  double err = 0.0, peak = 0.0;
  for (int k = 0; k < 2048; ++k) {
    const double t0 = k * kDt, t1 = (k + 1) * kDt;
    const double a0 = lc.ag0 + lc.rate * t0, a1 = lc.ag0 + lc.rate * t1;
    EXPECT_EQ(integ.step({a0, 0, 0}, {a1, 0, 0}, r), StepStatus::ok);
    if (k % 8 == 7) {
      const Eigen::VectorXd ref = modal_reference(lc, t1);
      err = std::max(err, (integ.displacement() - ref).cwiseAbs().maxCoeff());
      peak = std::max(peak, ref.cwiseAbs().maxCoeff());
    }
  }
  EXPECT_NEAR(integ.time(), 2.0, 1e-12);
  return err / peak;
}

IntegratorOptions opts(Method m, LinearSolverKind ls) {
  IntegratorOptions o;
  o.method = m;
  o.linear_solver = ls;
  return o;
}

// Bounds: ERK4 error ~ (w dt)^4 with w dt <= 0.24 for the fastest mode of the
// benchmark; SDIRK-2 (L-stable, 2nd order) ~ (w dt)^2 on the dominant modes;
// ESDIRK-3 one order better. Dense and KLU solve the same Newton systems, so
// they must agree to round-off.
TEST(NumsubIntegrators, Benchmark3DofMatchesModalSuperposition) {
  const LinearCase lc = benchmark_case();
  const double erk = linear_error(lc, opts(Method::erk4, LinearSolverKind::dense));
  const double sd = linear_error(lc, opts(Method::sdirk2, LinearSolverKind::dense));
  const double sk = linear_error(lc, opts(Method::sdirk2, LinearSolverKind::klu));
  const double ek = linear_error(lc, opts(Method::esdirk3, LinearSolverKind::klu));
  const double ss = linear_error(lc, opts(Method::sdirk2, LinearSolverKind::schur));
  const double es = linear_error(lc, opts(Method::esdirk3, LinearSolverKind::schur));
  RecordProperty("sdirk2_schur", sci(ss));
  RecordProperty("esdirk3_schur", sci(es));
  std::printf("  schur: sdirk2 %.3e esdirk3 %.3e\n", ss, es);
  // The condensation is exact: same Newton solution as the 2n system.
  EXPECT_NEAR(ss, sd, 1e-9);
  EXPECT_NEAR(es, ek, 1e-9);
  RecordProperty("erk4", sci(erk));
  RecordProperty("sdirk2_dense", sci(sd));
  RecordProperty("sdirk2_klu", sci(sk));
  RecordProperty("esdirk3_klu", sci(ek));
  std::printf("benchmark 3-DOF rel. error: erk4 %.3e sdirk2 dense %.3e klu %.3e esdirk3 klu %.3e\n",
              erk, sd, sk, ek);
  EXPECT_LT(erk, 1e-6);  // measured 1.4e-7
  EXPECT_LT(sd, 1e-3);   // measured 2.2e-4
  EXPECT_LT(sk, 1e-3);
  EXPECT_NEAR(sd, sk, 1e-9);
  EXPECT_LT(ek, 2e-5);   // measured 2.4e-6
}

TEST(NumsubIntegrators, ShearBuildingMatchesModalSuperposition) {
  const LinearCase lc = shear_case();
  const double erk = linear_error(lc, opts(Method::erk4, LinearSolverKind::dense));
  const double sd = linear_error(lc, opts(Method::sdirk2, LinearSolverKind::dense));
  const double sk = linear_error(lc, opts(Method::sdirk2, LinearSolverKind::klu));
  const double ek = linear_error(lc, opts(Method::esdirk3, LinearSolverKind::klu));
  const double ss = linear_error(lc, opts(Method::sdirk2, LinearSolverKind::schur));
  const double es = linear_error(lc, opts(Method::esdirk3, LinearSolverKind::schur));
  RecordProperty("sdirk2_schur", sci(ss));
  RecordProperty("esdirk3_schur", sci(es));
  std::printf("  schur: sdirk2 %.3e esdirk3 %.3e\n", ss, es);
  // The condensation is exact: same Newton solution as the 2n system.
  EXPECT_NEAR(ss, sd, 1e-9);
  EXPECT_NEAR(es, ek, 1e-9);
  RecordProperty("erk4", sci(erk));
  RecordProperty("sdirk2_dense", sci(sd));
  RecordProperty("sdirk2_klu", sci(sk));
  RecordProperty("esdirk3_klu", sci(ek));
  std::printf("shear building rel. error: erk4 %.3e sdirk2 dense %.3e klu %.3e esdirk3 klu %.3e\n",
              erk, sd, sk, ek);
  EXPECT_LT(erk, 1e-8);  // measured 5.4e-10
  EXPECT_LT(sd, 1e-4);   // measured 1.4e-5
  EXPECT_LT(sk, 1e-4);
  EXPECT_NEAR(sd, sk, 1e-9);
  EXPECT_LT(ek, 5e-7);   // measured 3.8e-8
}

// The reference itself, on the linear case it can be checked against.
// Newmark average acceleration (trapezoidal): 2nd order, no numerical
// damping; its error is the period elongation (w dt)^2 / 12 of each mode, so
// about half of SDIRK-2's. Measured first, bounds about 3x above.
TEST(NumsubIntegrators, NewmarkMatchesModalSuperposition) {
  const double b3 = linear_error(benchmark_case(), opts(Method::newmark, LinearSolverKind::klu));
  const double sh = linear_error(shear_case(), opts(Method::newmark, LinearSolverKind::klu));
  std::printf("newmark vs modal: benchmark 3-DOF %.3e, shear building %.3e\n", b3, sh);
  RecordProperty("newmark_benchmark3dof", sci(b3));
  RecordProperty("newmark_shear", sci(sh));
  EXPECT_LT(b3, 3e-4);  // measured 1.15e-4
  EXPECT_LT(sh, 3e-5);  // measured 6.8e-6
}

TEST(NumsubIntegrators, CvodeReferenceMatchesModalSuperposition) {
  const LinearCase lc = benchmark_case();
  CvodeReference ref(lc.s, {}, kDt, {});
  const std::array<Vec6, 1> r{lc.r};
  double err = 0.0, peak = 0.0;
  for (int k = 0; k < 1024; ++k) {
    const double a0 = lc.ag0 + lc.rate * k * kDt, a1 = lc.ag0 + lc.rate * (k + 1) * kDt;
    ref.step({a0, 0, 0}, {a1, 0, 0}, r);
    if (k % 16 == 15) {
      const Eigen::VectorXd u = modal_reference(lc, ref.time());
      err = std::max(err, (ref.displacement() - u).cwiseAbs().maxCoeff());
      peak = std::max(peak, u.cwiseAbs().maxCoeff());
    }
  }
  RecordProperty("cvode_rel_error", sci(err / peak));
  std::printf("CVODE vs modal: %.3e\n", err / peak);
  EXPECT_LT(err / peak, 1e-7);
}

// Short synthetic ground motion: a 2 Hz burst with a 0.8 s envelope, 3 s long.
double synthetic_ag(double t, double amp) {
  const double env = t < 3.0 ? std::sin(std::numbers::pi * t / 3.0) : 0.0;
  return amp * env * env * (std::sin(2 * std::numbers::pi * 2.0 * t) +
                            0.5 * std::sin(2 * std::numbers::pi * 3.3 * t + 0.4));
}

struct NonlinearCase {
  Structure s;
  NonlinearElements el;
  double amp;
};

NonlinearCase bilinear_sdof() {
  NonlinearCase c;
  // 1 t on a bilinear spring, 1.5 Hz initial, yields at 0.25 g.
  c.s = make_shear_building({1000.0}, {1.0});  // 1 N/m: K must be positive; negligible
  const double k0 = 1000.0 * std::pow(2 * std::numbers::pi * 1.5, 2);
  c.el.bilinear.emplace_back(DofPair{0, -1}, BilinearParams{k0, 0.25 * kG * 1000.0, 0.05});
  apply_rayleigh(c.s, 1.0, 0.0, 2.0, 0.0);  // C = 0 in the shear matrix ...
  c.s.C = SparseMat(1, 1);
  c.s.C.insert(0, 0) = 2 * 0.02 * std::sqrt(k0 * 1000.0);  // ... 2 % on the initial stiffness
  c.amp = 4.0;
  return c;
}

NonlinearCase bouc_wen_2dof() {
  NonlinearCase c;
  c.s = make_shear_building({2000.0, 1500.0}, {1e3, 1e3});
  const double k1 = 3e6, k2 = 2e6;
  const double uy = 0.01;  // yield displacement ~ 1 cm
  // beta + gamma = 1/uy^n gives z_ult = uy; n = 2.
  const double bg = 1.0 / (uy * uy);
  c.el.bouc_wen.emplace_back(DofPair{0, -1}, BoucWenParams{k1, 0.1, 1.0, 0.6 * bg, 0.4 * bg, 2.0});
  c.el.bouc_wen.emplace_back(DofPair{1, 0}, BoucWenParams{k2, 0.1, 1.0, 0.6 * bg, 0.4 * bg, 2.0});
  Eigen::Matrix2d kk;
  kk << k1 + k2, -k2, -k2, k2;
  c.s.C = (0.02 * 2 * std::sqrt(k1 / 2000.0) * Eigen::MatrixXd(c.s.M)).sparseView();
  c.amp = 5.0;
  return c;
}

struct NlResult {
  double err_rel;
  double dissipated;
  long not_converged;
};

NlResult run_vs_cvode(const NonlinearCase& c, const IntegratorOptions& o, int steps) {
  StructuralIntegrator integ(c.s, c.el, kDt, o);
  CvodeReference ref(c.s, c.el, kDt, {});
  double err = 0.0, peak = 0.0;
  for (int k = 0; k < steps; ++k) {
    const double a0 = synthetic_ag(k * kDt, c.amp), a1 = synthetic_ag((k + 1) * kDt, c.amp);
    EXPECT_EQ(integ.step({a0, 0, 0}, {a1, 0, 0}, {}), StepStatus::ok) << "step " << k;
    ref.step({a0, 0, 0}, {a1, 0, 0}, {});
    err = std::max(err, (integ.displacement() - ref.displacement()).cwiseAbs().maxCoeff());
    peak = std::max(peak, ref.displacement().cwiseAbs().maxCoeff());
  }
  return {err / peak, integ.hysteretic_dissipated(), integ.stats().not_converged};
}

// Bounds: the return mapping is exact for the piecewise-linear path between
// step ends, but a yield point inside a step makes the RHS non-smooth there,
// so every method drops to ~1st order locally at those events: stated bounds
// 1e-3 (SDIRK-2), 5e-4 (ESDIRK-3), 2e-4 (ERK4) of the peak displacement.
TEST(NumsubIntegrators, BilinearSdofMatchesCvode) {
  const NonlinearCase c = bilinear_sdof();
  IntegratorOptions o = opts(Method::sdirk2, LinearSolverKind::dense);
  o.newton_iterations = 4;
  const NlResult sd = run_vs_cvode(c, o, 4096);
  o.method = Method::esdirk3;
  o.linear_solver = LinearSolverKind::klu;
  const NlResult ek = run_vs_cvode(c, o, 4096);
  const NlResult erk = run_vs_cvode(c, opts(Method::erk4, LinearSolverKind::dense), 4096);
  std::printf("bilinear SDOF vs CVODE: sdirk2 %.3e esdirk3 %.3e erk4 %.3e, E_h %.3f J\n",
              sd.err_rel, ek.err_rel, erk.err_rel, sd.dissipated);
  RecordProperty("sdirk2", sci(sd.err_rel));
  RecordProperty("esdirk3", sci(ek.err_rel));
  RecordProperty("erk4", sci(erk.err_rel));
  EXPECT_GT(sd.dissipated, 10.0);  // it does yield
  EXPECT_LT(sd.err_rel, 1e-3);   // measured 1.1e-4
  EXPECT_LT(ek.err_rel, 5e-4);   // measured 4.5e-5
  EXPECT_LT(erk.err_rel, 2e-4);  // measured 2.3e-5
  EXPECT_EQ(sd.not_converged + ek.not_converged, 0);
}

// Bouc-Wen is smooth except at d' = 0, so the methods keep close to their
// order: bounds 3e-3 (SDIRK-2), 5e-4 (ESDIRK-3), 1e-4 (ERK4) of the peak.
TEST(NumsubIntegrators, BoucWen2DofMatchesCvode) {
  const NonlinearCase c = bouc_wen_2dof();
  IntegratorOptions o = opts(Method::sdirk2, LinearSolverKind::klu);
  const NlResult sd = run_vs_cvode(c, o, 4096);
  o.method = Method::esdirk3;
  const NlResult ek = run_vs_cvode(c, o, 4096);
  const NlResult erk = run_vs_cvode(c, opts(Method::erk4, LinearSolverKind::dense), 4096);
  std::printf("Bouc-Wen 2DOF vs CVODE: sdirk2 %.3e esdirk3 %.3e erk4 %.3e, E_h %.3f J\n",
              sd.err_rel, ek.err_rel, erk.err_rel, sd.dissipated);
  RecordProperty("sdirk2", sci(sd.err_rel));
  RecordProperty("esdirk3", sci(ek.err_rel));
  RecordProperty("erk4", sci(erk.err_rel));
  EXPECT_GT(sd.dissipated, 10.0);
  EXPECT_LT(sd.err_rel, 3e-3);   // measured 5.5e-4
  EXPECT_LT(ek.err_rel, 5e-4);   // measured 4.9e-5
  EXPECT_LT(erk.err_rel, 1e-4);  // measured 9.7e-6
}

// Newmark's nonlinear path (exact Newton on the elements' deformations, one
// sparse solve per step): bilinear yield inside a step costs it the same
// ~1st-order local error as the Runge-Kutta methods, Bouc-Wen keeps 2nd order.
TEST(NumsubIntegrators, NewmarkHystereticMatchesCvode) {
  IntegratorOptions o = opts(Method::newmark, LinearSolverKind::klu);
  o.newton_iterations = 4;
  const NlResult bl = run_vs_cvode(bilinear_sdof(), o, 4096);
  const NlResult bw = run_vs_cvode(bouc_wen_2dof(), o, 4096);
  std::printf("newmark vs CVODE: bilinear SDOF %.3e (E_h %.3f J), Bouc-Wen 2DOF %.3e (E_h %.3f J)\n",
              bl.err_rel, bl.dissipated, bw.err_rel, bw.dissipated);
  RecordProperty("newmark_bilinear", sci(bl.err_rel));
  RecordProperty("newmark_bouc_wen", sci(bw.err_rel));
  EXPECT_GT(bl.dissipated, 10.0);
  EXPECT_GT(bw.dissipated, 10.0);
  EXPECT_LT(bl.err_rel, 3e-4);  // measured 6.9e-5
  EXPECT_LT(bw.err_rel, 1e-3);  // measured 2.9e-4
  EXPECT_EQ(bl.not_converged + bw.not_converged, 0);
}

std::vector<double> el_centro() {
  std::ifstream in(std::filesystem::path(MARTHS_DATA_DIR) / "ground_motions" /
                   "elcentro_chopra_0p02s.csv");
  std::vector<double> a;
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    std::istringstream ss(line);
    double t = 0, g = 0;
    char comma = 0;
    if (ss >> t >> comma >> g) a.push_back(g * kG);
  }
  return a;
}

double el_centro_at(const std::vector<double>& rec, double t) {
  const double x = t / 0.02;
  const auto i = static_cast<std::size_t>(x);
  if (i + 1 >= rec.size()) return 0.0;
  return rec[i] + (x - static_cast<double>(i)) * (rec[i + 1] - rec[i]);
}

// Energy balance (relative-motion form) over the El Centro record:
//   E_in = -int u'^T M iota a_g dt = KE + int u'^T C u' dt + E_strain + E_hyst,
// with E_strain = u^T K u / 2 + element recoverable energy and E_hyst the
// element's own dissipation bookkeeping (return mapping / Bouc-Wen state).
// The integrals are trapezoidal over the 1/1024 s steps (O(dt^2)); the bound
// is 1e-3 of the peak input energy (measured 1.2e-5 bilinear, 5.8e-5 Bouc-Wen).
void energy_balance(const NonlinearCase& c, const IntegratorOptions& o, const char* label) {
  const std::vector<double> rec = el_centro();
  ASSERT_GT(rec.size(), 1000u);
  StructuralIntegrator integ(c.s, c.el, kDt, o);
  const Eigen::MatrixXd m(c.s.M), cc(c.s.C), k(c.s.K);
  const Eigen::VectorXd mi = m * c.s.iota.col(0);
  double e_in = 0.0, e_d = 0.0, worst = 0.0, peak_in = 0.0;
  Eigen::VectorXd v0 = Eigen::VectorXd::Zero(m.rows());
  const int steps = static_cast<int>(31.0 / kDt);
  for (int s = 0; s < steps; ++s) {
    const double a0 = el_centro_at(rec, s * kDt), a1 = el_centro_at(rec, (s + 1) * kDt);
    ASSERT_EQ(integ.step({a0, 0, 0}, {a1, 0, 0}, {}), StepStatus::ok);
    const Eigen::VectorXd v1 = integ.velocity();
    e_in += -0.5 * kDt * (v0.dot(mi) * a0 + v1.dot(mi) * a1);
    e_d += 0.5 * kDt * (v0.dot(cc * v0) + v1.dot(cc * v1));
    v0 = v1;
    const Eigen::VectorXd u = integ.displacement();
    const double ke = 0.5 * v1.dot(m * v1);
    const double es = 0.5 * u.dot(k * u) + integ.hysteretic_stored();
    const double balance = e_in - (ke + e_d + es + integ.hysteretic_dissipated());
    worst = std::max(worst, std::abs(balance));
    peak_in = std::max(peak_in, std::abs(e_in));
  }
  const double hyst = integ.hysteretic_dissipated();
  std::printf("%s energy: E_in %.2f J, E_h %.2f J (%.0f %%), E_d %.2f J, worst imbalance %.3e of "
              "peak E_in\n",
              label, e_in, hyst, 100 * hyst / e_in, e_d, worst / peak_in);
  ::testing::Test::RecordProperty(std::string(label) + "_imbalance", sci(worst / peak_in));
  EXPECT_GT(hyst, 0.1 * e_in);  // the hysteresis matters
  EXPECT_LT(worst / peak_in, 1e-3);
}

TEST(NumsubIntegrators, EnergyBalanceBilinearElCentro) {
  NonlinearCase c = bilinear_sdof();
  energy_balance(c, opts(Method::sdirk2, LinearSolverKind::klu), "bilinear");
}

TEST(NumsubIntegrators, EnergyBalanceBoucWenElCentro) {
  NonlinearCase c = bouc_wen_2dof();
  energy_balance(c, opts(Method::esdirk3, LinearSolverKind::klu), "bouc-wen");
}

TEST(NumsubIntegrators, EnergyBalanceNewmarkElCentro) {
  IntegratorOptions o = opts(Method::newmark, LinearSolverKind::klu);
  o.newton_iterations = 5;
  energy_balance(bilinear_sdof(), o, "newmark bilinear");
  energy_balance(bouc_wen_2dof(), o, "newmark bouc-wen");
}

// A Newton budget too small for the yield transition must be reported, with
// the state held at the start of the step, not accepted.
TEST(NumsubIntegrators, NewtonNonConvergenceIsReported) {
  const NonlinearCase c = bilinear_sdof();
  IntegratorOptions o = opts(Method::sdirk2, LinearSolverKind::dense);
  o.newton_iterations = 1;
  o.newton_conv_coef = 1e-8;
  o.bilinear_tangent = IntegratorOptions::BilinearTangent::consistent;
  o.jacobian_every = 50;
  StructuralIntegrator integ(c.s, c.el, kDt, o);
  int failed_at = -1;
  for (int k = 0; k < 4096 && failed_at < 0; ++k) {
    const double a0 = synthetic_ag(k * kDt, c.amp), a1 = synthetic_ag((k + 1) * kDt, c.amp);
    const Eigen::VectorXd before = integ.displacement();
    const double t_before = integ.time();
    if (integ.step({a0, 0, 0}, {a1, 0, 0}, {}) == StepStatus::not_converged) {
      failed_at = k;
      EXPECT_EQ(integ.time(), t_before);
      EXPECT_EQ(Eigen::VectorXd(integ.displacement()), before);
    }
  }
  EXPECT_GE(failed_at, 0);
  EXPECT_GE(integ.stats().not_converged, 1);
}

TEST(NumsubIntegrators, NewmarkNonConvergenceIsReported) {
  const NonlinearCase c = bilinear_sdof();
  IntegratorOptions o = opts(Method::newmark, LinearSolverKind::klu);
  o.newton_iterations = 1;
  o.rtol = 1e-12;
  o.atol_u = 1e-15;
  StructuralIntegrator integ(c.s, c.el, kDt, o);
  int failed_at = -1;
  for (int k = 0; k < 4096 && failed_at < 0; ++k) {
    const double a0 = synthetic_ag(k * kDt, c.amp), a1 = synthetic_ag((k + 1) * kDt, c.amp);
    const Eigen::VectorXd before = integ.displacement();
    const double t_before = integ.time();
    if (integ.step({a0, 0, 0}, {a1, 0, 0}, {}) == StepStatus::not_converged) {
      failed_at = k;
      EXPECT_EQ(integ.time(), t_before);
      EXPECT_EQ(Eigen::VectorXd(integ.displacement()), before);
      EXPECT_NE(std::string(integ.last_error()).find("newmark"), std::string::npos);
    }
  }
  EXPECT_GE(failed_at, 0);
  EXPECT_EQ(integ.stats().not_converged, 1);
}

// The braced 2-story frame (bilinear and Bouc-Wen braces) against CVODE, and
// its cost: one sparse solve per step, whatever the yielding does.
TEST(NumsubIntegrators, NewmarkBracedFrameMatchesCvodeOneSolvePerStep) {
  Frame2dSpec p;
  p.stories = 2;
  p.bays = 1;
  NonlinearCase c;
  c.s = make_frame2d(p);
  apply_rayleigh(c.s, 1.0, 0.05, 20.0, 0.05);
  for (int st = 1; st <= 2; ++st) {
    const Eigen::Index below = st == 1 ? -1 : frame2d_dof(p, st - 1, 1, 0);
    c.el.bilinear.emplace_back(DofPair{frame2d_dof(p, st, 1, 0), below},
                               BilinearParams{2e7, 5e4, 0.05});
    const Eigen::Index below0 = st == 1 ? -1 : frame2d_dof(p, st - 1, 0, 0);
    c.el.bouc_wen.emplace_back(DofPair{frame2d_dof(p, st, 0, 0), below0},
                               BoucWenParams{2e7, 0.1, 1.0, 0.6e4, 0.4e4, 2.0});
  }
  c.amp = 6.0;
  IntegratorOptions o = opts(Method::newmark, LinearSolverKind::klu);
  o.newton_iterations = 5;
  StructuralIntegrator integ(c.s, c.el, kDt, o);
  CvodeOptions co;
  co.linear_solver = LinearSolverKind::klu;
  CvodeReference ref(c.s, c.el, kDt, co);
  double err = 0.0, peak = 0.0;
  const int steps = 3072;
  for (int k = 0; k < steps; ++k) {
    const double a0 = synthetic_ag(k * kDt, c.amp), a1 = synthetic_ag((k + 1) * kDt, c.amp);
    ASSERT_EQ(integ.step({a0, 0, 0}, {a1, 0, 0}, {}), StepStatus::ok) << "step " << k;
    ref.step({a0, 0, 0}, {a1, 0, 0}, {});
    err = std::max(err, (integ.displacement() - ref.displacement()).cwiseAbs().maxCoeff());
    peak = std::max(peak, ref.displacement().cwiseAbs().maxCoeff());
  }
  const IntegratorStats st = integ.stats();
  std::printf("newmark braced frame vs CVODE: %.3e of the peak %.3e m; E_h %.1f J; Newton %.2f "
              "per step, %ld solves in %ld steps\n",
              err / peak, peak, integ.hysteretic_dissipated(),
              static_cast<double>(st.newton_iters) / static_cast<double>(st.steps),
              st.linear_solves, st.steps);
  RecordProperty("newmark_braced_frame", sci(err / peak));
  EXPECT_GT(integ.hysteretic_dissipated(), 100.0);  // the braces do yield
  EXPECT_LT(err / peak, 1e-3);                        // measured 2.5e-4
  EXPECT_EQ(st.linear_solves, steps);
  EXPECT_EQ(st.factorisations, 1);
}

// A linear model: one Newton iteration, and the factorisation is not redone
// every step (bounded and flat cost).
TEST(NumsubIntegrators, LinearModelCostPerStepIsFlat) {
  const LinearCase lc = benchmark_case();
  StructuralIntegrator integ(lc.s, {}, kDt, opts(Method::sdirk2, LinearSolverKind::klu));
  const std::array<Vec6, 1> r{lc.r};
  for (int k = 0; k < 1000; ++k) integ.step({0, 0, 0}, {0, 0, 0}, r);
  const IntegratorStats st = integ.stats();
  std::printf("sdirk2 linear, 1000 steps: newton %ld, jac %ld, setups %ld, factorisations %ld, "
              "rhs %ld\n",
              st.newton_iters, st.jac_evals, st.lin_setups, st.factorisations, st.rhs_evals);
  EXPECT_EQ(st.steps, 1000);
  EXPECT_LE(st.newton_iters, 2 * 1000);  // 2 stages, 1 iteration each
  EXPECT_EQ(st.newton_conv_fails, 0);
  EXPECT_EQ(st.factorisations, 1);  // the constant Newton matrix is factored once
}

TEST(NumsubIntegrators, SchurFactorsOnceAndRefusesNonlinear) {
  const LinearCase lc = benchmark_case();
  StructuralIntegrator integ(lc.s, {}, kDt, opts(Method::esdirk3, LinearSolverKind::schur));
  const std::array<Vec6, 1> r{lc.r};
  for (int k = 0; k < 500; ++k) ASSERT_EQ(integ.step({0, 0, 0}, {0, 0, 0}, r), StepStatus::ok);
  EXPECT_EQ(integ.stats().factorisations, 1);
  const NonlinearCase c = bilinear_sdof();
  EXPECT_THROW(StructuralIntegrator(c.s, c.el, kDt, opts(Method::sdirk2, LinearSolverKind::schur)),
               std::invalid_argument);
}

// Bilinear braces in a 2-story frame, 3 Newton iterations, default tolerances:
// both tangents converge in every one of 3000 steps; the initial tangent
// factors the Newton matrix once, the consistent one at yield/unload events.
TEST(NumsubIntegrators, BilinearFrameInitialTangentConvergesFactorsOnce) {
  Frame2dSpec p;
  p.stories = 2;
  p.bays = 1;
  Structure s = make_frame2d(p);
  apply_rayleigh(s, 1.0, 0.05, 20.0, 0.05);
  NonlinearElements el;
  for (int st = 1; st <= 2; ++st) {
    const Eigen::Index below = st == 1 ? -1 : frame2d_dof(p, st - 1, 1, 0);
    el.bilinear.emplace_back(DofPair{frame2d_dof(p, st, 1, 0), below},
                             BilinearParams{2e7, 5e4, 0.05});
  }
  auto run = [&](IntegratorOptions::BilinearTangent tangent) {
    IntegratorOptions o = opts(Method::sdirk2, LinearSolverKind::klu);
    o.newton_iterations = 3;
    o.bilinear_tangent = tangent;
    StructuralIntegrator integ(s, el, kDt, o);
    long fails = 0;
    for (long k = 0; k < 3000 && fails == 0; ++k) {
      const double a0 = synthetic_ag(static_cast<double>(k) * kDt, 6.0);
      const double a1 = synthetic_ag(static_cast<double>(k + 1) * kDt, 6.0);
      if (integ.step({a0, 0, 0}, {a1, 0, 0}, {}) != StepStatus::ok) ++fails;
    }
    return std::make_pair(fails, integ.stats());
  };
  const auto [fails_init, st_init] = run(IntegratorOptions::BilinearTangent::initial);
  EXPECT_EQ(fails_init, 0);
  EXPECT_EQ(st_init.factorisations, 1);
  EXPECT_GT(st_init.steps, 2999);
  const auto [fails_cons, st_cons] = run(IntegratorOptions::BilinearTangent::consistent);
  EXPECT_EQ(fails_cons, 0);
  EXPECT_GT(st_cons.steps, 2999);
  EXPECT_GT(st_cons.factorisations, 1);  // refactored at yield/unload events
  std::printf("bilinear frame: initial tangent %ld failures, %ld factorisations; consistent "
              "%ld failures, %ld factorisations in %ld steps\n",
              fails_init, st_init.factorisations, fails_cons, st_cons.factorisations, st_cons.steps);
}

TEST(NumsubIntegrators, ErkRejectsUnstableStep) {
  Frame2dSpec p;
  p.bays = 2;
  p.stories = 3;
  p.rho_A = 0.5;  // light elements: tiny rotary inertia, joint rotation modes ~ kHz
  const Structure s = make_frame2d(p);
  try {
    StructuralIntegrator integ(s, {}, kDt, opts(Method::erk4, LinearSolverKind::dense));
    ADD_FAILURE() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("RK4 stability"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW(StructuralIntegrator(s, {}, kDt, opts(Method::sdirk2, LinearSolverKind::klu)));
}

TEST(NumsubIntegrators, OptionsAndElementsValidated) {
  const Structure s = make_benchmark_3dof();
  IntegratorOptions o;
  o.newton_iterations = 0;
  EXPECT_THROW(StructuralIntegrator(s, {}, kDt, o), std::invalid_argument);
  EXPECT_THROW(StructuralIntegrator(s, {}, -1.0, {}), std::invalid_argument);
  NonlinearElements el;
  el.bilinear.emplace_back(DofPair{5, -1}, BilinearParams{1e5, 1e3, 0.1});
  EXPECT_THROW(StructuralIntegrator(s, el, kDt, {}), std::invalid_argument);
  EXPECT_THROW(BilinearElement(DofPair{0, -1}, BilinearParams{1e5, -1.0, 0.1}),
               std::invalid_argument);
  EXPECT_THROW(BoucWenElement(DofPair{0, 0}, BoucWenParams{1e5, 0.1, 1, 1, 0.5, 1}),
               std::invalid_argument);
}

// Return mapping: a monotonic push past yield then unloading, exact values.
TEST(NumsubIntegrators, BilinearReturnMappingExact) {
  BilinearElement e(DofPair{0, -1}, BilinearParams{1000.0, 10.0, 0.1});
  EXPECT_DOUBLE_EQ(e.trial(0.005).force, 5.0);
  e.commit(0.03);  // yield at 0.01; f = 10 + 0.1*1000*0.02 = 12
  EXPECT_NEAR(e.trial(0.03).force, 12.0, 1e-12);
  EXPECT_DOUBLE_EQ(e.trial(0.03).tangent, 1000.0);  // unloading is elastic
  // Dissipated: plastic branch (0.9 fy = 9 N) over d_p = 0.02 m.
  EXPECT_NEAR(e.dissipated_energy(), 9.0 * 0.02, 1e-12);
  EXPECT_NEAR(e.trial(0.035).tangent, 100.0, 1e-12);
}

// One interface that moves all six Cartesian DOFs: the roof corner of a 3D
// frame seen through a loading box turned by R (30 deg about z, then 20 deg
// about x) whose control point is offset by d from the node:
//   x_c = R (u + theta x d),  theta_c = R theta,  i.e. T = [R, -R [d]x; 0, R].
// A constant wrench r_E (all six non-zero) held until the heavily damped
// frame is at rest must give x_c = -T K^-1 S^T T^T r_E, solved here with a
// dense LDL^T (independent of the integrator's sparse Newton path).
// Bound: 1e-9 of |x_static| (at rest Newton's increments vanish; measured
// 5e-12). Each component must move by more
// than 1e-3 of the largest, so none is left out.
TEST(NumsubIntegrators, SixDofBoundaryMappingMatchesStatics) {
  Frame3dSpec p;
  p.stories = 2;
  Structure s = make_frame3d(p);
  apply_rayleigh(s, 1.0, 2.0, 200.0, 2.0);  // overdamped sway: at rest in 2 s
  const Eigen::Index node = frame3d_dof(p, 2, 1, 1, 0);
  Interface itf;
  itf.name = "roof corner";
  for (int k = 0; k < 6; ++k) itf.dofs.push_back(node + k);
  const double az = 30.0 * std::numbers::pi / 180.0, ax = 20.0 * std::numbers::pi / 180.0;
  const Eigen::Matrix3d R = (Eigen::AngleAxisd(ax, Eigen::Vector3d::UnitX()) *
                             Eigen::AngleAxisd(az, Eigen::Vector3d::UnitZ())).toRotationMatrix();
  const Eigen::Vector3d d(0.2, -0.1, 0.3);
  Eigen::Matrix3d dx;
  dx << 0, -d.z(), d.y(), d.z(), 0, -d.x(), -d.y(), d.x(), 0;
  itf.T = Eigen::MatrixXd::Zero(6, 6);
  itf.T.block<3, 3>(0, 0) = R;
  itf.T.block<3, 3>(0, 3) = -R * dx;
  itf.T.block<3, 3>(3, 3) = R;
  s.interfaces = {itf};
  ASSERT_NO_THROW(s.validate());

  const Vec6 r{2e4, -1.5e4, 3e4, 4e3, -3e3, 5e3};  // N, N m
  Eigen::VectorXd f = Eigen::VectorXd::Zero(s.dofs());
  const Eigen::Matrix<double, 6, 1> rv = Eigen::Map<const Eigen::Matrix<double, 6, 1>>(r.data());
  const Eigen::Matrix<double, 6, 1> fb = -itf.T.transpose() * rv;
  for (int k = 0; k < 6; ++k) f(node + k) = fb(k);
  const Eigen::VectorXd u = Eigen::MatrixXd(s.K).ldlt().solve(f);
  const Eigen::Matrix<double, 6, 1> x_static = itf.T * u.segment<6>(node);

  IntegratorOptions o;
  o.method = Method::sdirk2;
  o.linear_solver = LinearSolverKind::klu;
  StructuralIntegrator integ(s, {}, kDt, o);
  const std::vector<Vec6> re{r};
  for (int k = 0; k < 2048; ++k) ASSERT_EQ(integ.step({0, 0, 0}, {0, 0, 0}, re), StepStatus::ok) << k;
  Vec6 x{}, v{};
  integ.boundary(0, x, v);
  double err = 0.0;
  for (int c = 0; c < 6; ++c) err = std::max(err, std::abs(x[static_cast<std::size_t>(c)] - x_static(c)));
  const double scale = x_static.cwiseAbs().maxCoeff();
  RecordProperty("six_dof_rel_error", sci(err / scale));
  EXPECT_LT(err, 1e-9 * scale);
  for (int c = 0; c < 6; ++c) EXPECT_GT(std::abs(x_static(c)), 1e-3 * scale) << "Cartesian DOF " << c;
}

}  // namespace
}  // namespace marths::numsub
