// Structural models at scale: Matrix Market reader, generators, damping and
// boundary mapping. Each check compares with a hand/closed-form value.
#include "services/numsub/integrators.hpp"
#include "services/numsub/structure_models.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <string>
#include <vector>

#include <Eigen/Eigenvalues>
#include <Eigen/SparseCholesky>

#include <unistd.h>

namespace marths::numsub {
namespace {

constexpr double kPi = std::numbers::pi;

std::string sci(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6e", x);
  return buf;
}

std::filesystem::path write_tmp(const std::string& name, const std::string& text) {
  const auto p = std::filesystem::temp_directory_path() /
                 ("marths_numsub_" + std::to_string(::getpid()) + "_" + name);
  std::ofstream(p) << text;
  return p;
}

template <class Ex, class Fn>
std::string what_of(Fn&& fn) {
  try {
    fn();
  } catch (const Ex& e) {
    return e.what();
  }
  return "<no exception>";
}

TEST(NumsubStructure, MatrixMarketGeneralAndSymmetric) {
  const auto g = write_tmp("g.mtx",
                           "%%MatrixMarket matrix coordinate real general\n"
                           "% comment\n"
                           "2 3 3\n"
                           "1 1 1.5\n"
                           "2 3 -2e3\n"
                           "1 1 0.5\n");  // duplicates sum
  const SparseMat a = read_matrix_market(g.string());
  EXPECT_EQ(a.rows(), 2);
  EXPECT_EQ(a.cols(), 3);
  EXPECT_DOUBLE_EQ(a.coeff(0, 0), 2.0);
  EXPECT_DOUBLE_EQ(a.coeff(1, 2), -2000.0);
  const auto s = write_tmp("s.mtx",
                           "%%MatrixMarket matrix coordinate real symmetric\n"
                           "3 3 4\n1 1 4\n2 1 -1\n2 2 4\n3 3 2\n");
  const SparseMat b = read_matrix_market(s.string());
  EXPECT_DOUBLE_EQ(b.coeff(0, 1), -1.0);
  EXPECT_DOUBLE_EQ(b.coeff(1, 0), -1.0);
  EXPECT_DOUBLE_EQ(b.coeff(2, 2), 2.0);
  std::filesystem::remove(g);
  std::filesystem::remove(s);
}

TEST(NumsubStructure, MatrixMarketErrorsNameFileAndLine) {
  const auto bad = write_tmp("bad.mtx",
                             "%%MatrixMarket matrix coordinate real general\n"
                             "2 2 2\n1 1 1\n3 1 2\n");
  const std::string w = what_of<std::runtime_error>([&] { read_matrix_market(bad.string()); });
  EXPECT_NE(w.find(bad.string() + ":4:"), std::string::npos) << w;
  EXPECT_NE(w.find("outside 2x2"), std::string::npos) << w;
  const auto arr = write_tmp("arr.mtx", "%%MatrixMarket matrix array real general\n2 2\n");
  const std::string w2 = what_of<std::runtime_error>([&] { read_matrix_market(arr.string()); });
  EXPECT_NE(w2.find(arr.string() + ":1:"), std::string::npos) << w2;
  EXPECT_NE(w2.find("array"), std::string::npos) << w2;
  const auto trunc = write_tmp("t.mtx",
                               "%%MatrixMarket matrix coordinate real symmetric\n3 3 3\n1 1 1\n");
  const std::string w3 = what_of<std::runtime_error>([&] { read_matrix_market(trunc.string()); });
  EXPECT_NE(w3.find("expected 3 entries, found 1"), std::string::npos) << w3;
  const std::string w4 = what_of<std::runtime_error>([] { read_matrix_market("/nonexistent.mtx"); });
  EXPECT_NE(w4.find("/nonexistent.mtx: cannot open"), std::string::npos) << w4;
  for (const auto& p : {bad, arr, trunc}) std::filesystem::remove(p);
}

TEST(NumsubStructure, ShearBuildingMatrices) {
  const Structure s = make_shear_building({1.0, 2.0, 3.0}, {10.0, 20.0, 30.0});
  Eigen::Matrix3d k;
  k << 30, -20, 0, -20, 50, -30, 0, -30, 30;
  EXPECT_TRUE(Eigen::MatrixXd(s.K).isApprox(Eigen::MatrixXd(k)));
  EXPECT_EQ(Eigen::MatrixXd(s.M), Eigen::MatrixXd(Eigen::Vector3d(1, 2, 3).asDiagonal()));
  EXPECT_TRUE(s.lumped_mass());
  EXPECT_NO_THROW(s.validate());
  const std::string w =
      what_of<std::invalid_argument>([] { make_shear_building({1.0, -2.0}, {1.0, 1.0}); });
  EXPECT_NE(w.find("masses[1] = -2"), std::string::npos) << w;
}

// A portal frame with a (nearly) rigid beam sways with k = 2 * 12 E I_c / h^3.
TEST(NumsubStructure, Frame2dPortalSwayStiffness) {
  Frame2dSpec p;
  p.bays = 1;
  p.stories = 1;
  p.I_beam = 1e4 * p.I_col;
  p.A_beam = 1e3;
  p.A_col = 1e3;  // axial shortening of the columns negligible
  const Structure s = make_frame2d(p);
  ASSERT_EQ(s.dofs(), 6);
  EXPECT_NO_THROW(s.validate());
  Eigen::VectorXd f = Eigen::VectorXd::Zero(6);
  f(frame2d_dof(p, 1, 0, 0)) = 0.5;
  f(frame2d_dof(p, 1, 1, 0)) = 0.5;
  const Eigen::VectorXd u = Eigen::MatrixXd(s.K).ldlt().solve(f);
  const double k_expected = 24.0 * p.E * p.I_col / std::pow(p.story_height, 3);
  const double k_model = 1.0 / u(0);
  RecordProperty("portal_rel_error", sci(std::abs(k_model / k_expected - 1.0)));
  EXPECT_NEAR(k_model / k_expected, 1.0, 1e-3);  // beam 1e4 x stiffer: ~1e-4 flexibility
}

TEST(NumsubStructure, Frame2dSizeAndSymmetry) {
  Frame2dSpec p;
  p.bays = 4;
  p.stories = 10;
  const Structure s = make_frame2d(p);
  EXPECT_EQ(s.dofs(), 3 * 10 * 5);
  EXPECT_NO_THROW(s.validate());
  const SparseMat asym = SparseMat(s.K.transpose()) - s.K;
  EXPECT_LT(asym.norm(), 1e-9 * s.K.norm());
  // Positive definite (fixed base removes the rigid-body modes).
  Eigen::SimplicialLDLT<SparseMat> ldlt(s.K);
  ASSERT_EQ(ldlt.info(), Eigen::Success);
  EXPECT_GT(ldlt.vectorD().minCoeff(), 0.0);
  p.E = -1.0;
  const std::string w = what_of<std::invalid_argument>([&] { make_frame2d(p); });
  EXPECT_NE(w.find("E = -1"), std::string::npos) << w;
}

TEST(NumsubStructure, RayleighHitsBothAnchors) {
  Structure s = make_benchmark_3dof();
  const Modes md0 = modal_analysis(s);
  const double f1 = md0.omega(0) / (2 * kPi), f2 = md0.omega(2) / (2 * kPi);
  apply_rayleigh(s, f1, 0.05, f2, 0.05);
  const Eigen::MatrixXd c = Eigen::MatrixXd(s.C);
  for (int i : {0, 2}) {
    const double zeta = md0.phi.col(i).dot(c * md0.phi.col(i)) / (2.0 * md0.omega(i));
    EXPECT_NEAR(zeta, 0.05, 1e-12) << "mode " << i;
  }
  // Between the anchors Rayleigh damping is lower than the target.
  const double z1 = md0.phi.col(1).dot(c * md0.phi.col(1)) / (2.0 * md0.omega(1));
  EXPECT_LT(z1, 0.05);
  EXPECT_GT(z1, 0.0);
}

TEST(NumsubStructure, ModalDampingPerMode) {
  Structure s = make_shear_building(std::vector<double>(5, 1e4), std::vector<double>(5, 4e6));
  apply_modal_damping(s, {0.02, 0.03, 0.04, 0.05, 0.06});
  const Modes md = modal_analysis(s);
  const Eigen::MatrixXd cm = md.phi.transpose() * Eigen::MatrixXd(s.C) * md.phi;
  for (int i = 0; i < 5; ++i) {
    EXPECT_NEAR(cm(i, i) / (2 * md.omega(i)), 0.02 + 0.01 * i, 1e-12) << i;
    for (int j = 0; j < 5; ++j) {
      if (j != i) {
        EXPECT_NEAR(cm(i, j), 0.0, 1e-9 * cm(0, 0));
      }
    }
  }
}

TEST(NumsubStructure, BenchmarkThreeDof) {
  const Structure s = make_benchmark_3dof();
  EXPECT_DOUBLE_EQ(s.K.coeff(0, 0), 26054883.88);
  EXPECT_DOUBLE_EQ(s.K.coeff(1, 2), -14419970.78);
  EXPECT_DOUBLE_EQ(s.K.coeff(2, 0), 5937035.46);
  EXPECT_DOUBLE_EQ(s.M.coeff(1, 1), 1000.0);
  const Modes md = modal_analysis(s);
  // Hand check: det(K - w^2 M) = 0 at every modal frequency.
  for (int i = 0; i < 3; ++i) {
    const Eigen::MatrixXd a =
        Eigen::MatrixXd(s.K) - md.omega(i) * md.omega(i) * Eigen::MatrixXd(s.M);
    EXPECT_LT(std::abs(a.determinant()) / std::pow(Eigen::MatrixXd(s.K).norm(), 3), 1e-10);
  }
}

// A node of a 3D model: six DOFs (3 translations, 3 rotations) with an interface
// whose transformation is a rotation of the box axes plus a lever arm. Every
// Cartesian DOF must move and match T u_b, and a static r_E must give
// u = -K^-1 T^T r_E.
TEST(NumsubStructure, BoundaryMappingMovesAllSixDofs) {
  Structure s;
  const int n = 6;
  Eigen::MatrixXd k = Eigen::MatrixXd::Zero(n, n);
  const Eigen::VectorXd kd = (Eigen::VectorXd(6) << 2e6, 3e6, 4e6, 5e5, 6e5, 7e5).finished();
  k = kd.asDiagonal();
  k(0, 4) = k(4, 0) = 1e5;  // translation-rotation coupling of an eccentric column
  k(1, 3) = k(3, 1) = -1e5;
  s.K = k.sparseView();
  s.M = (Eigen::VectorXd(6) << 1e3, 1e3, 1e3, 50, 60, 70).finished().asDiagonal();
  s.M.makeCompressed();
  s.C = SparseMat(n, n);
  s.iota = Eigen::MatrixXd::Zero(n, 3);
  {
    // 70 % at the first and last mode: every mode decays at >= ~25 s^-1.
    const Modes md = modal_analysis(s);
    apply_rayleigh(s, md.omega(0) / (2 * kPi), 0.7, md.omega(5) / (2 * kPi), 0.7);
  }
  Interface itf;
  itf.name = "lbcb";
  itf.dofs = {0, 1, 2, 3, 4, 5};
  const Eigen::Matrix3d r =
      (Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitX()))
          .toRotationMatrix();
  const Eigen::Vector3d arm(0.1, -0.2, 0.5);
  Eigen::Matrix3d skew;
  skew << 0, -arm.z(), arm.y(), arm.z(), 0, -arm.x(), -arm.y(), arm.x(), 0;
  itf.T = Eigen::MatrixXd::Zero(6, 6);
  itf.T.topLeftCorner(3, 3) = r;
  itf.T.topRightCorner(3, 3) = -r * skew;  // point displacement = u + theta x arm
  itf.T.bottomRightCorner(3, 3) = r;
  s.interfaces.push_back(itf);
  ASSERT_NO_THROW(s.validate());

  IntegratorOptions o;
  o.method = Method::sdirk2;
  o.linear_solver = LinearSolverKind::klu;
  StructuralIntegrator integ(s, {}, 1.0 / 1024.0, o);
  const Vec6 r_e{1e3, -2e3, 1.5e3, 100.0, -200.0, 50.0};
  const std::array<Vec6, 1> inputs{r_e};
  for (int i = 0; i < 8192; ++i) {
    ASSERT_EQ(integ.step({0, 0, 0}, {0, 0, 0}, inputs), StepStatus::ok);
  }
  const Eigen::Map<const Eigen::Matrix<double, 6, 1>> rv(r_e.data());
  const Eigen::VectorXd u_static = -k.ldlt().solve(itf.T.transpose() * rv);
  const Eigen::VectorXd x_expected = itf.T * u_static;
  Vec6 x{}, v{}, a{};
  integ.boundary(0, {0, 0, 0}, inputs, x, v, a);
  double err = 0.0;
  for (int c = 0; c < 6; ++c) {
    EXPECT_GT(std::abs(x_expected(c)), 1e-5) << "Cartesian DOF " << c << " does not move";
    err = std::max(err, std::abs(x[static_cast<std::size_t>(c)] - x_expected(c)) /
                            x_expected.cwiseAbs().maxCoeff());
    EXPECT_LT(std::abs(v[static_cast<std::size_t>(c)]), 1e-9);
    EXPECT_LT(std::abs(a[static_cast<std::size_t>(c)]), 1e-6);
  }
  RecordProperty("six_dof_static_rel_error", sci(err));
  EXPECT_LT(err, 1e-6);  // 8 s at >= 25 s^-1 decay: transients gone; SDIRK static limit exact

  // The mapping itself: x = T u_b exactly for an arbitrary state.
  Eigen::VectorXd uu(6), vv(6);
  uu << 1, 2, 3, 4, 5, 6;
  vv << -1, 0.5, 2, 0, 1, -3;
  integ.set_state(uu * 1e-3, vv);
  integ.boundary(0, x, v);
  const Eigen::VectorXd xe = itf.T * uu * 1e-3, ve = itf.T * vv;
  for (int c = 0; c < 6; ++c) {
    EXPECT_NEAR(x[static_cast<std::size_t>(c)], xe(c), 1e-15);
    EXPECT_NEAR(v[static_cast<std::size_t>(c)], ve(c), 1e-13);
  }
}

// Two interfaces on one model, each a subset of the six Cartesian DOFs with
// its own T: forces superpose as B = [S1^T T1^T, S2^T T2^T].
TEST(NumsubStructure, TwoInterfacesEachWithItsOwnMapping) {
  Structure s = make_shear_building({1e3, 1e3, 1e3}, {1e6, 1e6, 1e6});
  Interface a{"floor1-x", {0}, Eigen::MatrixXd::Zero(6, 1)};
  a.T(0, 0) = 1.0;
  Interface b{"roof-y", {2}, Eigen::MatrixXd::Zero(6, 1)};
  b.T(1, 0) = -2.0;  // box y axis reversed, 2:1 scale
  s.interfaces = {a, b};
  const SparseMat bm = boundary_matrix(s);
  ASSERT_EQ(bm.rows(), 3);
  ASSERT_EQ(bm.cols(), 12);
  EXPECT_DOUBLE_EQ(bm.coeff(0, 0), 1.0);
  EXPECT_DOUBLE_EQ(bm.coeff(2, 7), -2.0);
  EXPECT_DOUBLE_EQ(bm.norm(), std::sqrt(5.0));
  apply_rayleigh(s, 1.0, 0.5, 20.0, 0.5);
  StructuralIntegrator integ(s, {}, 1.0 / 1024.0, {});
  const std::array<Vec6, 2> r{Vec6{100.0, 0, 0, 0, 0, 0}, Vec6{0, 30.0, 0, 0, 0, 0}};
  for (int i = 0; i < 8192; ++i) ASSERT_EQ(integ.step({0, 0, 0}, {0, 0, 0}, r), StepStatus::ok);
  Eigen::Vector3d f(-100.0, 0.0, 60.0);  // -B r
  const Eigen::Vector3d u = Eigen::MatrixXd(s.K).ldlt().solve(f);
  Vec6 x{}, v{};
  integ.boundary(0, x, v);
  EXPECT_NEAR(x[0], u(0), 1e-9);
  integ.boundary(1, x, v);
  EXPECT_NEAR(x[1], -2.0 * u(2), 1e-9);
  EXPECT_DOUBLE_EQ(x[0], 0.0);
  const std::array<Vec6, 1> one{};
  EXPECT_THROW(integ.step({0, 0, 0}, {0, 0, 0}, one), std::invalid_argument);
}

TEST(NumsubStructure, ValidateNamesInterfaceProblems) {
  Structure s = make_benchmark_3dof();
  s.interfaces.push_back({"box", {0, 7}, Eigen::MatrixXd::Zero(6, 2)});
  std::string w = what_of<std::invalid_argument>([&] { s.validate(); });
  EXPECT_NE(w.find("'box': dof 7 outside 0..2"), std::string::npos) << w;
  s.interfaces[0] = {"box", {0}, Eigen::MatrixXd::Zero(5, 1)};
  w = what_of<std::invalid_argument>([&] { s.validate(); });
  EXPECT_NE(w.find("T is 5x1, must be 6x1"), std::string::npos) << w;
}

TEST(NumsubStructure, ToLinearModelFeedsTheExistingIntegrator) {
  Structure s = make_benchmark_3dof();
  apply_rayleigh(s, 5.0, 0.05, 30.0, 0.05);
  s.interfaces.push_back({"top", {2}, Eigen::MatrixXd::Zero(6, 1)});
  s.interfaces[0].T(0, 0) = 1.0;
  const LinearModel lm = to_linear_model(s);
  EXPECT_NO_THROW(lm.validate());
  EXPECT_DOUBLE_EQ(lm.B(2, 0), 1.0);
  EXPECT_NO_THROW(Integrator(lm, 1.0 / 1024.0));
}

}  // namespace
}  // namespace marths::numsub

namespace marths::numsub {
namespace {

// Two identical x-z planes joined by y-beams and loaded alike move alike, so
// the y-beams and the columns' torsion carry nothing: in-plane, the 3D frame
// is the 2D one (an independent generator, checked against the portal above).
// The same in y (the sections are doubly symmetric). Translations only: the 2D
// rotation is counterclockwise in x-z, the 3D ry the opposite sign.
TEST(NumsubStructure, Frame3dInPlaneIsFrame2dInBothDirections) {
  for (int dir : {0, 1}) {
    Frame3dSpec p3;
    p3.bays = dir == 0 ? 2 : 1;
    p3.bays_y = dir == 0 ? 1 : 2;
    p3.stories = 3;
    Frame2dSpec p2;
    p2.bays = 2;
    p2.stories = 3;
    const Structure s3 = make_frame3d(p3);
    const Structure s2 = make_frame2d(p2);
    ASSERT_EQ(s3.dofs(), 6 * 3 * 3 * 2);
    EXPECT_NO_THROW(s3.validate());
    EXPECT_LT((SparseMat(s3.K.transpose()) - s3.K).norm(), 1e-9 * s3.K.norm());
    Eigen::VectorXd f3 = Eigen::VectorXd::Zero(s3.dofs()), f2 = Eigen::VectorXd::Zero(s2.dofs());
    for (int st = 1; st <= 3; ++st) {
      for (int c = 0; c <= 2; ++c) {
        const double fx = 1e4 * st, fz = -2e3 * (c + 1);  // lateral and gravity-like
        f2(frame2d_dof(p2, st, c, 0)) = fx;
        f2(frame2d_dof(p2, st, c, 1)) = fz;
        for (int other = 0; other <= 1; ++other) {
          const int cx = dir == 0 ? c : other, cy = dir == 0 ? other : c;
          f3(frame3d_dof(p3, st, cx, cy, dir)) = fx;
          f3(frame3d_dof(p3, st, cx, cy, 2)) = fz;
        }
      }
    }
    const Eigen::VectorXd u3 = Eigen::MatrixXd(s3.K).ldlt().solve(f3);
    const Eigen::VectorXd u2 = Eigen::MatrixXd(s2.K).ldlt().solve(f2);
    double worst = 0.0, peak = 0.0;
    for (int st = 1; st <= 3; ++st) {
      for (int c = 0; c <= 2; ++c) {
        for (int other = 0; other <= 1; ++other) {
          const int cx = dir == 0 ? c : other, cy = dir == 0 ? other : c;
          worst = std::max(worst, std::abs(u3(frame3d_dof(p3, st, cx, cy, dir)) - u2(frame2d_dof(p2, st, c, 0))));
          worst = std::max(worst, std::abs(u3(frame3d_dof(p3, st, cx, cy, 2)) - u2(frame2d_dof(p2, st, c, 1))));
          // Out of plane: nothing.
          worst = std::max(worst, std::abs(u3(frame3d_dof(p3, st, cx, cy, 1 - dir))));
          peak = std::max(peak, std::abs(u2(frame2d_dof(p2, st, c, 0))));
        }
      }
    }
    RecordProperty(dir == 0 ? "x_rel_error" : "y_rel_error", sci(worst / peak));
    EXPECT_LT(worst, 1e-9 * peak) << "direction " << dir;  // round-off of two factorisations
  }
}

// Bad specs are refused, naming the field.
TEST(NumsubStructure, Frame3dRejectsBadSpecs) {
  Frame3dSpec p;
  p.bays_y = 0;
  EXPECT_THROW(make_frame3d(p), std::invalid_argument);
  p.bays_y = 1;
  p.J_col = -1;
  EXPECT_THROW(make_frame3d(p), std::invalid_argument);
}

}  // namespace
}  // namespace marths::numsub

#include <fstream>

#include <unistd.h>

#include "common/config.hpp"
#include "services/numsub/structure_config.hpp"

namespace marths::numsub {
namespace {

// The YAML's model is the generator's: a 3D frame with Rayleigh damping from
// its own modes, a bilinear element and one six-DOF interface.
TEST(NumsubStructure, ModelFromDefinitionFrame3d) {
  const auto dir = std::filesystem::temp_directory_path() / ("marths_nsd_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "t.yaml") << "test: {name: t1}\n"
                                   "ground_motion:\n"
                                   "  x: {file: " MARTHS_DATA_DIR "/ground_motions/I-ELC180.AT2, scale: 0.1}\n"
                                   "  y: {file: " MARTHS_DATA_DIR "/ground_motions/I-ELC180.AT2, scale: 0.05}\n"
                                   "plant: {model: axis}\n"
                                   "structure:\n"
                                   "  type: frame3d\n"
                                   "  bays: 2\n  bays_y: 1\n  stories: 2\n"
                                   "  damping: {type: rayleigh, modes: [1, 4], ratio: 5 %}\n"
                                   "  elements: [{type: bilinear, dofs: [0], k0: 1e6, fy: 1e4, alpha: 0.1}]\n"
                                   "  integrator: {method: sdirk2, linear_solver: klu, newton_iterations: 4}\n"
                                   "  interfaces:\n"
                                   "    - {site: 0, dofs: [36, 37, 38, 39, 40, 41], transformation: [[1, 0, 0, 0, 0.3, 0],"
                                   " [0, 1, 0, -0.3, 0, 0], [0, 0, 1, 0, 0, 0], [0, 0, 0, 1, 0, 0], [0, 0, 0, 0, 1, 0],"
                                   " [0, 0, 0, 0, 0, 1]]}\n";
  const TestDefinition t = load_test(dir / "t.yaml");
  const ModelFromDefinition m = model_from_definition(t);
  std::filesystem::remove_all(dir);
  Frame3dSpec p;
  p.bays = 2;
  p.stories = 2;
  const Structure g = make_frame3d(p);
  ASSERT_EQ(m.structure.dofs(), g.dofs());
  EXPECT_EQ(m.structure.dofs(), 6 * 2 * 3 * 2);
  EXPECT_LT((SparseMat(m.structure.K) - g.K).norm(), 1e-12 * g.K.norm());
  // Rayleigh at modes 1 and 4 gives 5 % there.
  const Modes md = modal_analysis(m.structure);
  for (int k : {0, 3}) {
    const Eigen::VectorXd ph = md.phi.col(k);
    const double zeta = ph.dot(m.structure.C * ph) / (2.0 * md.omega(k));
    EXPECT_NEAR(zeta, 0.05, 1e-9) << "mode " << k + 1;
  }
  ASSERT_EQ(m.structure.interfaces.size(), 1u);
  EXPECT_EQ(m.structure.interfaces[0].dofs.front(), 36);
  EXPECT_DOUBLE_EQ(m.structure.interfaces[0].T(0, 4), 0.3);
  EXPECT_DOUBLE_EQ(m.structure.interfaces[0].T(1, 3), -0.3);
  EXPECT_EQ(m.elements.bilinear.size(), 1u);
  EXPECT_EQ(m.options.method, Method::sdirk2);
  EXPECT_EQ(m.options.linear_solver, LinearSolverKind::klu);
  EXPECT_EQ(m.options.newton_iterations, 4);
  EXPECT_EQ(m.sites, std::vector<int>{0});
}

}  // namespace
}  // namespace marths::numsub
