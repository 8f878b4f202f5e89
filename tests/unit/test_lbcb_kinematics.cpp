#include "common/lbcb_kinematics.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>

namespace marths::lbcb {
namespace {

const std::string kDataDir = MARTHS_DATA_DIR;
const std::string kSmall = kDataDir + "/lbcb/small_lbcb_pin_positions_in.txt";
const std::string kFull = kDataDir + "/lbcb/full_lbcb_pin_positions_in.txt";
constexpr double kDeg = std::numbers::pi / 180.0;

LbcbKinematics small_box() {
  const Geometry act = load_pin_file(kSmall);
  return LbcbKinematics(act, string_pots_along_axes(act));
}

// Writes `text` to a temporary file and returns its path.
std::string temp_file(const std::string& name, const std::string& text) {
  const auto path = std::filesystem::temp_directory_path() / ("marths_lbcb_" + name);
  std::ofstream(path) << text;
  return path.string();
}

std::string load_error(const std::string& path) {
  try {
    (void)load_pin_file(path);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "no error";
}

// The convention written out again, independently of the implementation.
Vec6 reference_strokes(const Geometry& g, const Vec6& q) {
  const double a = q[3], b = q[4], c = q[5];
  Eigen::Matrix3d rx, ry, rz;
  rx << 1, 0, 0, 0, std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a);
  ry << std::cos(b), 0, std::sin(b), 0, 1, 0, -std::sin(b), 0, std::cos(b);
  rz << std::cos(c), -std::sin(c), 0, std::sin(c), std::cos(c), 0, 0, 0, 1;
  const Eigen::Matrix3d r = rx * ry * rz;
  const Eigen::Vector3d t(q[0], q[1], q[2]);
  Vec6 s{};
  for (int i = 0; i < 6; ++i) {
    s[i] = (r * g.platform[i] + t - g.fixed[i]).norm() - (g.platform[i] - g.fixed[i]).norm();
  }
  return s;
}

TEST(LbcbGeometry, LoadsSmallBoxInMetres) {
  const Geometry g = load_pin_file(kSmall);
  // Row X1 of the file: -19.184 4.8039 -7.0262 | -5.4347 4.7978 -2.594 (in).
  EXPECT_DOUBLE_EQ(g.fixed[0](0), -19.184 * 0.0254);
  EXPECT_DOUBLE_EQ(g.fixed[0](1), 4.8039 * 0.0254);
  EXPECT_DOUBLE_EQ(g.platform[0](2), -2.594 * 0.0254);
  // Last row, last value (the file has no trailing newline).
  EXPECT_DOUBLE_EQ(g.platform[5](2), -2.62 * 0.0254);
  EXPECT_NEAR(g.rest_length(3), (13.63 - 2.62) * 0.0254, 1e-3);
  const Geometry full = load_pin_file(kFull);
  EXPECT_DOUBLE_EQ(full.fixed[0](0), -96.375 * 0.0254);
  EXPECT_DOUBLE_EQ(full.platform[5](2), -12.875 * 0.0254);
}

TEST(LbcbGeometry, ErrorsNameFileLineAndValue) {
  const std::string missing = "/nonexistent/marths_pins.txt";
  EXPECT_NE(load_error(missing).find(missing), std::string::npos) << load_error(missing);

  const std::string rows5 = temp_file("rows5.txt",
                                      "1 0 0 2 0 0\n1 0 0 2 0 0\n1 0 0 2 0 0\n"
                                      "1 0 0 2 0 0\n1 0 0 2 0 0");
  const std::string e5 = load_error(rows5);
  EXPECT_NE(e5.find(rows5), std::string::npos) << e5;
  EXPECT_NE(e5.find("5 rows"), std::string::npos) << e5;

  const std::string rows7 = temp_file("rows7.txt",
                                      "1 0 0 2 0 0\n1 0 0 2 0 0\n1 0 0 2 0 0\n1 0 0 2 0 0\n"
                                      "1 0 0 2 0 0\n1 0 0 2 0 0\n9 9 9 8 8 8\n");
  const std::string e7 = load_error(rows7);
  EXPECT_NE(e7.find(rows7 + ":7"), std::string::npos) << e7;

  const std::string cols = temp_file("cols.txt", "1 0 0 2 0 0\n1 0 0 2 0\n");
  const std::string ec = load_error(cols);
  EXPECT_NE(ec.find(cols + ":2"), std::string::npos) << ec;
  EXPECT_NE(ec.find("X2"), std::string::npos) << ec;
  EXPECT_NE(ec.find("5 columns"), std::string::npos) << ec;

  const std::string nan = temp_file("nonnum.txt", "1 0 0 2 0 0\n1 0 0 2 0 0\n1 0 abc 2 0 0\n");
  const std::string en = load_error(nan);
  EXPECT_NE(en.find(nan + ":3"), std::string::npos) << en;
  EXPECT_NE(en.find("'abc'"), std::string::npos) << en;
  EXPECT_NE(en.find("column 3"), std::string::npos) << en;

  const std::string same = temp_file("coincident.txt",
                                     "1 0 0 2 0 0\n1 0 0 2 0 0\n1 0 0 2 0 0\n"
                                     "# a comment line\n1 0 0 2 0 0\n3 4 5 3 4 5\n1 0 0 2 0 0");
  const std::string es = load_error(same);
  EXPECT_NE(es.find(same + ":6"), std::string::npos) << es;
  EXPECT_NE(es.find("Z2"), std::string::npos) << es;
  EXPECT_NE(es.find("coincide"), std::string::npos) << es;

  // CRLF and a trailing space are fine.
  const std::string crlf = temp_file("crlf.txt",
                                     "1 0 0 2 0 0\r\n1 1 0 2 1 0\r\n0 -1 0 0 1 0 \r\n"
                                     "0 0 -1 0 0 1\r\n1 1 -1 1 1 1\r\n1 -1 -1 1 -1 1\r\n");
  EXPECT_NO_THROW((void)load_pin_file(crlf));
}

TEST(LbcbGeometry, PinErrorsAreReproducibleAndOfTheRequestedSize) {
  const Geometry g = load_pin_file(kSmall);
  const Geometry a = g.with_pin_errors(0.003, 7);
  const Geometry b = g.with_pin_errors(0.003, 7);
  const Geometry c = g.with_pin_errors(0.003, 8);
  double sum2 = 0.0;
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(a.fixed[i], b.fixed[i]);
    EXPECT_EQ(a.platform[i], b.platform[i]);
    EXPECT_NE(a.fixed[i], c.fixed[i]);
    sum2 += (a.fixed[i] - g.fixed[i]).squaredNorm() + (a.platform[i] - g.platform[i]).squaredNorm();
  }
  const double rms = std::sqrt(sum2 / 36.0);
  EXPECT_GT(rms, 0.0015);
  EXPECT_LT(rms, 0.006);
  EXPECT_THROW((void)g.with_pin_errors(-1e-3), std::invalid_argument);
  EXPECT_THROW((void)string_pots_along_axes(g, 0.0), std::invalid_argument);
}

TEST(LbcbGeometry, StringPotsAlongCartesianAxes) {
  const Geometry g = load_pin_file(kSmall);
  const Geometry pots = string_pots_along_axes(g, 0.5);
  const int axis[6] = {0, 0, 1, 2, 2, 2};
  for (int i = 0; i < 6; ++i) {
    const Eigen::Vector3d d = pots.platform[i] - pots.fixed[i];
    EXPECT_NEAR(d.norm(), 0.5, 1e-15);
    EXPECT_NEAR(std::abs(d(axis[i])), 0.5, 1e-15) << kLegNames[i];
    // Same sense as the actuator: both extend together.
    EXPECT_GT(d(axis[i]) * (g.platform[i] - g.fixed[i])(axis[i]), 0.0) << kLegNames[i];
  }
}

TEST(LbcbKinematics, InverseMatchesTheConvention) {
  const LbcbKinematics k = small_box();
  const Vec6 q = {0.02, -0.01, 0.015, 5 * kDeg, -7 * kDeg, 9 * kDeg};
  Vec6 s{};
  k.inverse(q, s);
  const Vec6 ref = reference_strokes(k.actuators(), q);
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(s[i], ref[i], 1e-15) << kLegNames[i];
  Vec6 zero{};
  k.inverse(Vec6{}, zero);
  for (double v : zero) EXPECT_EQ(v, 0.0);
  // A pure x translation extends both X actuators by about the same amount.
  k.inverse({0.01, 0, 0, 0, 0, 0}, s);
  EXPECT_NEAR(s[0], s[1], 1e-12);
  EXPECT_GT(s[0], 0.009);
}

// Round trip over the Table 1 working range: every corner and mid-point of
// the 6-D box (3^6 poses) plus random interior poses; cold start (from rest)
// for the grid, warm start (from a pose one control tick away) for the rest.
TEST(LbcbKinematics, InverseForwardRoundTripOverWorkingRange) {
  const LbcbKinematics k = small_box();
  const Capacity cap = small_lbcb_capacity();
  int poses = 0;
  int worst_iterations = 0;
  double worst_t = 0.0;
  double worst_r = 0.0;
  const auto check = [&](const Vec6& q, const Vec6& start) {
    Vec6 pots{};
    k.sensor_inverse(q, pots);
    Vec6 got = start;
    int it = 0;
    ASSERT_TRUE(k.solve(k.sensors(), pots, got, &it))
        << "q = " << q[0] << " " << q[1] << " " << q[2] << " " << q[3] << " " << q[4] << " "
        << q[5];
    worst_iterations = std::max(worst_iterations, it);
    for (int j = 0; j < 3; ++j) worst_t = std::max(worst_t, std::abs(got[j] - q[j]));
    for (int j = 3; j < 6; ++j) worst_r = std::max(worst_r, std::abs(got[j] - q[j]));
    // Through the interface as well, and from the actuator strokes.
    Vec6 via_forward = start;
    ASSERT_TRUE(k.forward(pots, via_forward));
    Vec6 strokes{};
    k.inverse(q, strokes);
    Vec6 via_act = start;
    ASSERT_TRUE(k.forward_actuators(strokes, via_act));
    for (int j = 0; j < 6; ++j) {
      EXPECT_NEAR(via_forward[j], q[j], 1e-9);
      EXPECT_NEAR(via_act[j], q[j], 1e-9);
    }
    ++poses;
  };
  for (int code = 0; code < 729; ++code) {
    Vec6 q{};
    int c = code;
    for (int j = 0; j < 6; ++j) {
      q[j] = (c % 3 - 1) * cap.pose[j];
      c /= 3;
    }
    check(q, Vec6{});
  }
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int n = 0; n < 500; ++n) {
    Vec6 q{};
    Vec6 start{};
    for (int j = 0; j < 6; ++j) {
      q[j] = u(rng) * cap.pose[j];
      // 1/4096 s at 0.5 m/s or 0.5 rad/s: a fast tick.
      start[j] = q[j] - 0.5 / 4096.0 * u(rng);
    }
    check(q, start);
  }
  EXPECT_EQ(poses, 729 + 500);
  EXPECT_LT(worst_t, 1e-9);
  EXPECT_LT(worst_r, 1e-9);
  EXPECT_LE(worst_iterations, 10);
  std::printf("round trip: %d poses, worst error %.2e m, %.2e rad, worst %d iterations\n", poses,
              worst_t, worst_r, worst_iterations);
}

TEST(LbcbKinematics, ForwardFailsLoudlyAndLeavesPoseUnchanged) {
  const LbcbKinematics k = small_box();
  const Vec6 before = {0.001, 0.002, 0.003, 0.01, 0.02, 0.03};
  Vec6 pose = before;
  Vec6 bad = {0, 0, std::nan(""), 0, 0, 0};
  EXPECT_FALSE(k.forward(bad, pose));
  EXPECT_EQ(pose, before);
  // Readings no pose can produce (a pot 0.4 m longer, the other barely moved).
  Vec6 impossible = {0.4, -0.4, 0, 0, 0, 0};
  EXPECT_FALSE(k.forward(impossible, pose));
  EXPECT_EQ(pose, before);
  // One iteration is not enough from rest to a far pose.
  LbcbKinematics::Options opt;
  opt.max_iterations = 1;
  const LbcbKinematics k1(k.actuators(), k.sensors(), opt);
  Vec6 pots{};
  k.sensor_inverse({0.04, 0.02, -0.02, 0.2, 0.1, -0.1}, pots);
  Vec6 p1{};
  EXPECT_FALSE(k1.forward(pots, p1));
  EXPECT_EQ(p1, Vec6{});
}

TEST(LbcbKinematics, JacobianMatchesCentralDifferences) {
  const LbcbKinematics k = small_box();
  const Capacity cap = small_lbcb_capacity();
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int n = 0; n < 50; ++n) {
    Vec6 q{};
    for (int j = 0; j < 6; ++j) q[j] = u(rng) * cap.pose[j];
    for (int which = 0; which < 2; ++which) {
      Mat6 j;
      if (which == 0) {
        k.jacobian(q, j);
      } else {
        k.sensor_jacobian(q, j);
      }
      const double h = 1e-6;
      for (int c = 0; c < 6; ++c) {
        Vec6 qp = q, qm = q;
        qp[c] += h;
        qm[c] -= h;
        Vec6 sp{}, sm{};
        if (which == 0) {
          k.inverse(qp, sp);
          k.inverse(qm, sm);
        } else {
          k.sensor_inverse(qp, sp);
          k.sensor_inverse(qm, sm);
        }
        for (int r = 0; r < 6; ++r) {
          const double fd = (sp[r] - sm[r]) / (2 * h);
          // Relative to the row's scale: entries that are structurally ~0
          // (a z actuator's x sensitivity at rest) are compared absolutely.
          const double scale = std::max(1.0, j.row(r).cwiseAbs().maxCoeff());
          EXPECT_NEAR(j(r, c), fd, 1e-6 * scale) << "row " << r << " col " << c;
        }
      }
    }
  }
}

// Skew part of dR Rᵀ: the angular velocity from a rotation-angle rate, by
// finite differences of R alone (independent of the implementation's E).
Eigen::Matrix3d angular_map(const Vec6& q) {
  Eigen::Matrix3d e;
  const Eigen::Matrix3d r = rotation_xyz(q[3], q[4], q[5]);
  for (int c = 0; c < 3; ++c) {
    Vec6 qp = q, qm = q;
    const double h = 1e-6;
    qp[3 + c] += h;
    qm[3 + c] -= h;
    const Eigen::Matrix3d dr =
        (rotation_xyz(qp[3], qp[4], qp[5]) - rotation_xyz(qm[3], qm[4], qm[5])) / (2 * h);
    const Eigen::Matrix3d w = dr * r.transpose();
    e.col(c) = Eigen::Vector3d(w(2, 1), w(0, 2), w(1, 0));
  }
  return e;
}

TEST(LbcbKinematics, ForceTransformIsInStaticEquilibrium) {
  const LbcbKinematics k = small_box();
  const Vec6 q = {0.03, -0.015, 0.01, 10 * kDeg, -8 * kDeg, 6 * kDeg};
  // An external wrench on the platform at the reference point.
  const Eigen::Vector3d f_ext(1500.0, -800.0, 3000.0);
  const Eigen::Vector3d m_ext(120.0, -250.0, 90.0);
  // Its generalized force conjugate to q is (F, Eᵀ M); the actuators must
  // supply the opposite: Jᵀ f = −w.
  const Eigen::Matrix3d e = angular_map(q);
  Eigen::Matrix<double, 6, 1> w;
  w.head<3>() = -f_ext;
  w.tail<3>() = -(e.transpose() * m_ext);
  Mat6 j;
  k.jacobian(q, j);
  const Eigen::Matrix<double, 6, 1> f = j.transpose().fullPivLu().solve(w);
  Vec6 fa{};
  for (int i = 0; i < 6; ++i) fa[i] = f(i);
  // force() gives back Jᵀ f.
  Vec6 r{};
  k.force(q, fa, r);
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(r[i], w(i), 1e-9 * 3000.0);

  // Equilibrium from the geometry alone: each actuator pushes along its
  // pin-to-pin axis at its platform pin.
  const Eigen::Matrix3d rot = rotation_xyz(q[3], q[4], q[5]);
  const Eigen::Vector3d t(q[0], q[1], q[2]);
  Eigen::Vector3d sum_f = f_ext;
  Eigen::Vector3d sum_m = m_ext;
  for (int i = 0; i < 6; ++i) {
    const Eigen::Vector3d pin = rot * k.actuators().platform[i] + t;
    const Eigen::Vector3d axis = (pin - k.actuators().fixed[i]).normalized();
    sum_f += f(i) * axis;
    sum_m += (pin - t).cross(f(i) * axis);
  }
  EXPECT_LT(sum_f.norm(), 1e-6 * f_ext.norm()) << sum_f.transpose();
  EXPECT_LT(sum_m.norm(), 1e-6 * m_ext.norm()) << sum_m.transpose();

  // wrench() is the physical (F, M) of the actuators: minus the external one.
  Vec6 wr{};
  k.wrench(q, fa, wr);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(wr[i], -f_ext(i), 1e-6 * f_ext.norm());
    EXPECT_NEAR(wr[i + 3], -m_ext(i), 1e-6 * m_ext.norm());
  }
}

TEST(LbcbKinematics, ConstructorRejectsDegenerateGeometry) {
  const Geometry g = load_pin_file(kSmall);
  Geometry parallel = g;
  // X2 made identical to X1: two coincident legs, pose not observable.
  parallel.fixed[1] = parallel.fixed[0];
  parallel.platform[1] = parallel.platform[0];
  try {
    const LbcbKinematics k(parallel, string_pots_along_axes(g));
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("kinematics.actuators"), std::string::npos) << e.what();
  }
  Geometry nan = g;
  nan.platform[2](1) = std::nan("");
  try {
    const LbcbKinematics k(nan, string_pots_along_axes(g));
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("platform[Y1][1]"), std::string::npos) << e.what();
  }
  LbcbKinematics::Options opt;
  opt.max_iterations = 0;
  EXPECT_THROW(LbcbKinematics(g, string_pots_along_axes(g), opt), std::invalid_argument);
}

}  // namespace
}  // namespace marths::lbcb
