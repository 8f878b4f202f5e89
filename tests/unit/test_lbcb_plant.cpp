#include "services/plant/lbcb_plant.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <set>
#include <stdexcept>
#include <string>

// Counts heap allocations so the real-time calls can be shown to make none.
namespace {
std::atomic<long> g_allocations{0};
}  // namespace

// GCC 12 sees malloc in the replaced new and free in the replaced delete and
// warns of a mismatch that is not there (they are a pair).
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void* operator new(std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

namespace marths::plant {
namespace {

using lbcb::Mat6;
using lbcb::Vec6;

constexpr double kDt = 1.0 / 4096.0;
const std::string kPins = std::string(MARTHS_DATA_DIR) + "/lbcb/small_lbcb_pin_positions_in.txt";

void run(LbcbPlant& plant, const Vec6& cmd, double seconds) {
  const int n = static_cast<int>(seconds / plant.dt());
  for (int k = 0; k < n; ++k) plant.step(cmd);
}

// Linear statics, independent of the plant's integrator: each servo loop
// settles where β2·q = a1b0·kp·(cmd − s) with q = a3·f, so the LVDT sits
// f·β2·a3/(a1b0·kp) short of its command, and the pin-to-pin length another
// f/k_frame short (frame yield). Actuators are thus springs of compliance
// c = 1/k_frame + β2·a3/(a1b0·kp) about the commanded length. With the
// command IK(q0): f = −J δq / c, and Jᵀ f = K (q0 + δq) (column), so
// δq = −(JᵀJ/c + K)⁻¹ K q0.
Eigen::Matrix<double, 6, 1> expected_deflection(const LbcbPlantParams& p,
                                                const lbcb::LbcbKinematics& k, const Vec6& q0) {
  const ActuatorParams& a = p.actuator[0];
  const double c = 1.0 / p.frame_stiffness[0] + a.beta2 * a.a3 / (a.a1b0 * a.kp);
  Mat6 j;
  k.jacobian(q0, j);
  const Mat6 kc = p.column.stiffness();
  const Eigen::Map<const Eigen::Matrix<double, 6, 1>> q(q0.data());
  return -(j.transpose() * j / c + kc).fullPivLu().solve(kc * q);
}

TEST(LbcbPlant, ColumnStiffnessFromBeamTheory) {
  const ColumnParams col;
  const Mat6 k = col.stiffness();
  const double ei = 19902.6 * 0.027 / 12.0;
  EXPECT_NEAR(k(0, 0), 19902.6, 1e-9);
  EXPECT_NEAR(k(1, 1), 19902.6, 1e-9);
  EXPECT_NEAR(k(0, 4), -6.0 * ei / 0.09, 1e-9);
  EXPECT_NEAR(k(1, 3), 6.0 * ei / 0.09, 1e-9);
  EXPECT_NEAR(k(4, 4), 4.0 * ei / 0.3, 1e-9);
  EXPECT_NEAR(k(3, 3), 4.0 * ei / 0.3, 1e-9);
  EXPECT_EQ(k, k.transpose());
  // Positive definite: a column fixed at its base has no free motion.
  EXPECT_EQ(Eigen::LLT<Mat6>(k).info(), Eigen::Success);
  // E from I = π d⁴/64 with d = 0.1 m: about 9.1 MPa, a stiff rubber.
  const double e = ei / (3.14159265358979 * 1e-4 / 64.0);
  EXPECT_NEAR(k(2, 2), e * 3.14159265358979 * 0.01 / 4.0 / 0.3, 1e-6);
}

TEST(LbcbPlant, StaticPoseSettlesWithFrameAndSpecimenDeflection) {
  const LbcbPlantParams p = LbcbPlantParams::small_lbcb(kPins);
  LbcbPlant plant(p, kDt);
  EXPECT_EQ(plant.substeps(), 2);
  // Commanded with the TRUE geometry, so that only flexibility and load
  // separate the pose from its target.
  const Vec6 q0 = {0.010, 0.005, -0.003, 0.0, 0.0, 0.0};
  Vec6 cmd{};
  plant.true_kinematics().inverse(q0, cmd);
  run(plant, cmd, 4.0);
  ASSERT_FALSE(plant.interlock().tripped) << to_string(plant.interlock().reason);
  const Vec6 q = plant.pose();
  const Eigen::Matrix<double, 6, 1> dq = expected_deflection(p, plant.true_kinematics(), q0);
  std::printf("deflection (um, urad):");
  for (int j = 0; j < 6; ++j) std::printf(" %.3f/%.3f", (q[j] - q0[j]) * 1e6, dq(j) * 1e6);
  std::printf("\n");
  const double scale = dq.cwiseAbs().maxCoeff();
  EXPECT_GT(scale, 1e-6);  // load on the specimen shows
  EXPECT_LT(scale, 1e-4);  // ...but it is small
  for (int j = 0; j < 6; ++j) EXPECT_NEAR(q[j] - q0[j], dq(j), 0.01 * scale) << "dof " << j;
  // Settled.
  for (double v : plant.velocity()) EXPECT_LT(std::abs(v), 1e-7);
  // The LVDT reads the frame yield on top of the true length.
  const Vec6 s = plant.strokes();
  const Vec6 l = plant.lengths();
  const Vec6 f = plant.forces();
  for (int i = 0; i < 6; ++i) {
    EXPECT_NEAR(s[i] - l[i], f[i] / p.frame_stiffness[i], 1e-15);
    EXPECT_GT(std::abs(s[i] - l[i]), 1e-7) << lbcb::kLegNames[i];
  }
  // Static equilibrium of the platform: actuators balance the column.
  Vec6 w{};
  plant.true_kinematics().wrench(q, f, w);
  const Vec6 ws = plant.specimen_wrench();
  for (int j = 0; j < 6; ++j) EXPECT_NEAR(w[j] + ws[j], 0.0, 1e-3) << "dof " << j;

  // Stiffer frame, smaller deflection.
  LbcbPlantParams stiff = p;
  for (double& k : stiff.frame_stiffness) k = 1e12;
  LbcbPlant plant2(stiff, kDt);
  run(plant2, cmd, 4.0);
  const Eigen::Matrix<double, 6, 1> dq2 = expected_deflection(stiff, plant2.true_kinematics(), q0);
  EXPECT_LT(dq2.cwiseAbs().maxCoeff(), 0.5 * scale);
  for (int j = 0; j < 6; ++j) {
    EXPECT_NEAR(plant2.pose()[j] - q0[j], dq2(j), 0.01 * scale) << "dof " << j;
  }
}

TEST(LbcbPlant, CommandInXAloneCouplesIntoYAndRzWithPinErrors) {
  const lbcb::Geometry nominal = lbcb::load_pin_file(kPins);
  const lbcb::LbcbKinematics controller(nominal, lbcb::string_pots_along_axes(nominal));
  Vec6 cmd{};
  controller.inverse({0.010, 0, 0, 0, 0, 0}, cmd);

  LbcbPlant exact(LbcbPlantParams::small_lbcb(kPins, 0.0), kDt);
  LbcbPlant as_built(LbcbPlantParams::small_lbcb(kPins, 0.003, 1), kDt);
  run(exact, cmd, 3.0);
  run(as_built, cmd, 3.0);
  const Vec6 qe = exact.pose();
  const Vec6 qb = as_built.pose();
  std::printf("x-only command: exact y %.3g m rz %.3g rad; as built y %.3g m rz %.3g rad\n",
              qe[1], qe[5], qb[1], qb[5]);
  EXPECT_NEAR(qb[0], 0.010, 1e-3);
  // Not zero...
  EXPECT_GT(std::abs(qb[1]), 1e-6);
  EXPECT_GT(std::abs(qb[5]), 1e-5);
  // ...but a little, and due to the pin errors, not to the nominal box.
  EXPECT_LT(std::abs(qb[1]), 1e-3);
  EXPECT_LT(std::abs(qb[5]), 0.01);
  EXPECT_GT(std::abs(qb[1]), 10.0 * std::abs(qe[1]));
  EXPECT_GT(std::abs(qb[5]), 10.0 * std::abs(qe[5]));
}

TEST(LbcbPlant, InterlockTripsOnStrokeCommandAndRampsToRest) {
  const LbcbPlantParams p = LbcbPlantParams::small_lbcb(kPins);
  LbcbPlant plant(p, kDt);
  // The three Z actuators driven at 50 mm/s past their ±25.4 mm stroke
  // (they are near vertical, so the command, ahead of the lagging platform,
  // reaches its limit before z does).
  Vec6 cmd{};
  int k = 0;
  while (!plant.interlock().tripped && k < 4096 * 3) {
    cmd[3] = cmd[4] = cmd[5] = 0.05 * k * kDt;
    plant.step(cmd);
    ++k;
  }
  const InterlockStatus& st = plant.interlock();
  ASSERT_TRUE(st.tripped);
  EXPECT_EQ(st.reason, InterlockReason::kCommandStroke);
  EXPECT_EQ(st.index, 3);
  EXPECT_GT(st.value, 0.0254);
  EXPECT_DOUBLE_EQ(st.limit, 0.0254);
  EXPECT_NE(std::string(to_string(st.reason)).find("stroke"), std::string::npos);
  const Vec6 held = plant.applied_command();
  EXPECT_LE(held[3], 0.0254);  // the last safe command, not the breaching one
  EXPECT_NEAR(held[3], cmd[3] - 0.05 * kDt, 1e-12);

  // Whatever is commanded now, the applied command holds, then ramps to
  // rest with bounded velocity: no step anywhere.
  Vec6 prev = held;
  double v_max = 0.0;
  double a_max = 0.0;
  double v_prev = 0.0;
  int hold_steps = 0;
  const Vec6 wild = {0.04, -0.04, 0.02, 0.02, -0.02, 0.02};
  for (int n = 0; n < 4096 * 8; ++n) {
    plant.step(wild);
    const Vec6& a = plant.applied_command();
    double v = 0.0;
    for (int i = 0; i < 6; ++i) v = std::max(v, std::abs(a[i] - prev[i]) / kDt);
    if (v == 0.0 && !plant.interlock().at_rest) ++hold_steps;
    v_max = std::max(v_max, v);
    a_max = std::max(a_max, std::abs(v - v_prev) / kDt);
    v_prev = v;
    prev = a;
  }
  EXPECT_EQ(plant.interlock().reason, InterlockReason::kCommandStroke);  // latched
  EXPECT_LE(v_max, p.interlock_velocity * (1 + 1e-9));
  EXPECT_GT(v_max, 0.9 * p.interlock_velocity);
  // The last tick lands exactly on rest, a fraction of a tick's braking
  // early: slack for that one tick.
  EXPECT_LE(a_max, 1.25 * p.interlock_acceleration);
  EXPECT_NEAR(hold_steps * kDt, p.interlock_hold, 2 * kDt);
  EXPECT_TRUE(plant.interlock().at_rest);
  for (double a : plant.applied_command()) EXPECT_EQ(a, 0.0);
  for (double x : plant.pose()) EXPECT_LT(std::abs(x), 2e-4);
  std::printf("after trip: v_max %.4g m/s, a_max %.4g m/s^2, hold %d steps\n", v_max, a_max,
              hold_steps);
  EXPECT_TRUE(plant.reset_interlock());
  EXPECT_FALSE(plant.interlock().tripped);
}

TEST(LbcbPlant, InterlockTripsOnNonFiniteCommandWithoutMoving) {
  LbcbPlant plant(LbcbPlantParams::small_lbcb(kPins), kDt);
  Vec6 cmd{};
  cmd[4] = std::nan("");
  plant.step(cmd);
  EXPECT_TRUE(plant.interlock().tripped);
  EXPECT_EQ(plant.interlock().reason, InterlockReason::kCommandNotFinite);
  EXPECT_EQ(plant.interlock().index, 4);
  EXPECT_EQ(plant.interlock().step, 0u);
  for (double a : plant.applied_command()) EXPECT_EQ(a, 0.0);
  EXPECT_FALSE(plant.reset_interlock());  // not at rest yet: still holding
}

TEST(LbcbPlant, StepAndMeasureDoNotAllocate) {
  LbcbPlant plant(LbcbPlantParams::small_lbcb(kPins), kDt);
  DaqReading r;
  Vec6 cmd{};
  const long before = g_allocations.load();
  for (int k = 0; k < 4096; ++k) {
    cmd[0] = cmd[1] = 0.01 * std::sin(2 * 3.14159 * k * kDt);
    plant.step(cmd);
    plant.measure(r);
  }
  cmd[2] = 1.0;  // trips the interlock: also on the real-time path
  plant.step(cmd);
  plant.step(cmd);
  plant.measure(r);
  EXPECT_EQ(g_allocations.load() - before, 0);
  EXPECT_TRUE(plant.interlock().tripped);
}

TEST(LbcbPlant, NoiseAndQuantisationOnEveryChannel) {
  const LbcbPlantParams p = LbcbPlantParams::small_lbcb(kPins);
  LbcbPlant plant(p, kDt);
  Vec6 cmd{};
  plant.true_kinematics().inverse({0.005, 0.002, -0.001, 0.01, 0.0, 0.0}, cmd);
  run(plant, cmd, 2.0);
  std::array<std::set<double>, 18> seen;
  std::array<double, 18> sum{};
  const int n = 2000;
  for (int k = 0; k < n; ++k) {
    DaqReading r;
    plant.measure(r);
    for (int i = 0; i < 6; ++i) {
      const double vals[3] = {r.stroke[i], r.force[i], r.ext[i]};
      const SensorParams* sp[3] = {&p.stroke[i], &p.force[i], &p.ext[i]};
      for (int c = 0; c < 3; ++c) {
        const double lsb = 2.0 * sp[c]->range / 65536.0;
        const double code = vals[c] / lsb;
        EXPECT_NEAR(code, std::round(code), 1e-6) << "channel " << c << " leg " << i;
        seen[3 * i + c].insert(vals[c]);
        sum[3 * i + c] += vals[c];
      }
    }
  }
  const Vec6 s = plant.strokes(), f = plant.forces(), e = plant.string_pot_lengths();
  for (int i = 0; i < 6; ++i) {
    for (int c = 0; c < 3; ++c) {
      EXPECT_GE(seen[3 * i + c].size(), 5u) << "channel " << c << " leg " << i << ": no noise";
    }
    // Unbiased: the mean is within a few noise/√n plus an LSB of the truth.
    EXPECT_NEAR(sum[3 * i] / n, s[i], 2e-6);
    EXPECT_NEAR(sum[3 * i + 1] / n, f[i], 0.5);
    EXPECT_NEAR(sum[3 * i + 2] / n, e[i], 2e-6);
  }
}

TEST(LbcbPlant, ConstructorNamesTheOffendingField) {
  const LbcbPlantParams good = LbcbPlantParams::small_lbcb(kPins);
  const auto message = [](const LbcbPlantParams& p, double dt = kDt) -> std::string {
    try {
      const LbcbPlant plant(p, dt);
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "no error";
  };
  LbcbPlantParams p = good;
  p.platform.mass = -1.0;
  EXPECT_NE(message(p).find("lbcb_plant.platform.mass = -1"), std::string::npos) << message(p);
  p = good;
  p.frame_stiffness[2] = 0.0;
  EXPECT_NE(message(p).find("lbcb_plant.frame_stiffness[2] = 0"), std::string::npos)
      << message(p);
  p = good;
  p.column.poisson = 0.5;
  EXPECT_NE(message(p).find("lbcb_plant.column.poisson"), std::string::npos) << message(p);
  p = good;
  p.force[3].bits = 40;
  EXPECT_NE(message(p).find("lbcb_plant.force[3].bits = 40"), std::string::npos) << message(p);
  p = good;
  p.substeps = 1;
  EXPECT_NE(message(p, 1.0 / 256.0).find("lbcb_plant.substeps = 1"), std::string::npos)
      << message(p, 1.0 / 256.0);
  p = good;
  p.platform.mass = 60.0;  // too heavy for the benchmark loop
  EXPECT_NE(message(p).find("not stable"), std::string::npos) << message(p);
  EXPECT_NE(message(good, -1.0).find("lbcb_plant.dt = -1"), std::string::npos);
}

}  // namespace
}  // namespace marths::plant
