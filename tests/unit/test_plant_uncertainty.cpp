// plant.uncertainty.seed (services/plant/uncertainty.hpp): the benchmark's
// uncertainty drawn per seed, deterministic, within its bounds, applied by
// the emulated box's parameters, and nominal without a seed.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "common/config.hpp"
#include "services/plant/lbcb_config.hpp"
#include "services/plant/lbcb_plant.hpp"
#include "services/plant/uncertainty.hpp"

namespace marths::plant {
namespace {

const std::filesystem::path kExample = std::filesystem::path(MARTHS_SOURCE_DIR) / "deploy/examples/paper-sdof.yaml";

std::array<ActuatorParams, 6> nominal() { return std::array<ActuatorParams, 6>{}; }

TEST(PlantUncertainty, SameSeedSameDraw) {
  const UncertaintyDraw a = draw_uncertainty(7, nominal()), b = draw_uncertainty(7, nominal());
  EXPECT_EQ(a.beta1, b.beta1);
  EXPECT_EQ(a.beta2, b.beta2);
  EXPECT_EQ(a.a3, b.a3);
  EXPECT_EQ(a.stiffness_factor, b.stiffness_factor);
  EXPECT_EQ(describe(a), describe(b));
}

// The benchmark's k_e + 50e3 N(0,1) N/m (plant.uncertainty.stiffness_std):
// the same standard normal as the relative 20 %, scaled to 50e3 / k_e; over
// 4000 seeds its std is the benchmark's within sampling (the 3-sigma
// truncation takes 1.4 % off).
TEST(PlantUncertainty, AbsoluteStiffnessStdOfTheBenchmark) {
  UncertaintySigma abs;
  abs.stiffness_abs = 50e3;
  abs.stiffness_nominal = 1190e3;
  double sum = 0.0, sum2 = 0.0;
  const int n = 4000;
  for (std::uint64_t seed = 1; seed <= n; ++seed) {
    const UncertaintyDraw r = draw_uncertainty(seed, nominal()), a = draw_uncertainty(seed, nominal(), abs);
    EXPECT_NEAR((a.stiffness_factor - 1.0) * 1190e3, (r.stiffness_factor - 1.0) / 0.2 * 50e3, 1e-6);
    EXPECT_EQ(a.beta1, r.beta1);  // the actuators' draws are unchanged
    const double dk = (a.stiffness_factor - 1.0) * 1190e3;
    sum += dk;
    sum2 += dk * dk;
  }
  const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
  EXPECT_NEAR(sd, 50e3 * 0.9865, 50e3 * 0.04);
  EXPECT_LT(std::abs(mean), 50e3 * 0.05);
}

TEST(PlantUncertainty, DifferentSeedsDiffer) {
  const UncertaintyDraw a = draw_uncertainty(1, nominal());
  for (std::uint64_t s = 2; s < 20; ++s) {
    const UncertaintyDraw b = draw_uncertainty(s, nominal());
    for (int i = 0; i < 6; ++i) {
      EXPECT_NE(a.beta1[i], b.beta1[i]) << "seed " << s;
      EXPECT_NE(a.beta2[i], b.beta2[i]) << "seed " << s;
    }
    EXPECT_NE(a.stiffness_factor, b.stiffness_factor);
  }
}

TEST(PlantUncertainty, WithinBoundsAndOfTheStatedSpread) {
  const ActuatorParams n{};
  const int seeds = 400;
  double s1 = 0, s2 = 0, sk = 0, m1 = 0;
  for (int s = 0; s < seeds; ++s) {
    const UncertaintyDraw d = draw_uncertainty(static_cast<std::uint64_t>(s), nominal());
    for (int i = 0; i < 6; ++i) {
      EXPECT_LE(std::abs(d.beta1[i] - n.beta1), 3 * 3.3 + 1e-9);
      EXPECT_LE(std::abs(d.beta2[i] - n.beta2), 3 * 3.3e3 + 1e-6);
      EXPECT_GE(d.a3[i], 0.1);
      EXPECT_LE(d.a3[i], n.a3 + 3 * 1.3 + 1e-9);
      s1 += (d.beta1[i] - n.beta1) * (d.beta1[i] - n.beta1);
      s2 += (d.beta2[i] - n.beta2) * (d.beta2[i] - n.beta2);
      m1 += d.beta1[i] - n.beta1;
    }
    EXPECT_GE(d.stiffness_factor, 1 - 3 * 0.2 - 1e-12);
    EXPECT_LE(d.stiffness_factor, 1 + 3 * 0.2 + 1e-12);
    sk += (d.stiffness_factor - 1) * (d.stiffness_factor - 1);
  }
  // One sigma as stated (truncation at 3 sigma takes 1.4 % off it); the
  // tolerance is five standard errors of the estimate.
  const double nb = 6.0 * seeds;
  EXPECT_NEAR(std::sqrt(s1 / nb), 3.3 * 0.986, 5 * 3.3 / std::sqrt(2 * nb));
  EXPECT_NEAR(std::sqrt(s2 / nb), 3.3e3 * 0.986, 5 * 3.3e3 / std::sqrt(2 * nb));
  EXPECT_NEAR(std::sqrt(sk / seeds), 0.2 * 0.986, 5 * 0.2 / std::sqrt(2.0 * seeds));
  EXPECT_NEAR(m1 / nb, 0.0, 5 * 3.3 / std::sqrt(nb));
}

TEST(PlantUncertainty, AppliedToTheBoxOnlyWithASeed) {
  const TestDefinition nom = load_test(kExample);
  EXPECT_FALSE(nom.plant.uncertainty);
  const LbcbPlantParams pn = lbcb_params_from(nom);
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(pn.actuator[i].beta1, nom.plant.actuator[i].beta1);
    EXPECT_EQ(pn.actuator[i].a3, nom.plant.actuator[i].a3);
  }
  EXPECT_EQ(pn.column.lateral_stiffness, nom.plant.column.lateral_stiffness);

  const TestDefinition t = load_test(kExample, {"plant.uncertainty.seed=4"});
  EXPECT_TRUE(t.plant.uncertainty);
  EXPECT_EQ(t.plant.uncertainty_seed, 4u);
  EXPECT_NE(t.hash, nom.hash);  // the services agree on which plant this is
  const LbcbPlantParams p = lbcb_params_from(t);
  std::array<ActuatorParams, 6> a{};
  for (int i = 0; i < 6; ++i) a[i] = pn.actuator[i];
  const UncertaintyDraw d = draw_uncertainty(4, a);
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(p.actuator[i].beta1, d.beta1[i]);
    EXPECT_EQ(p.actuator[i].beta2, d.beta2[i]);
    EXPECT_EQ(p.actuator[i].a3, d.a3[i]);
    EXPECT_EQ(p.actuator[i].a1b0, pn.actuator[i].a1b0);  // not drawn
  }
  EXPECT_DOUBLE_EQ(p.column.lateral_stiffness, pn.column.lateral_stiffness * d.stiffness_factor);
  try {
    (void)load_test(kExample, {"plant.uncertainty.seed=-3"});
    FAIL() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("plant.uncertainty.seed"), std::string::npos) << e.what();
  }
  try {
    (void)load_test(kExample, {"plant.uncertainty.sed=3"});
    FAIL() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("sed"), std::string::npos) << e.what();
  }
}

TEST(PlantUncertainty, PerturbedBoxesAreStable) {
  // The box's constructor rejects a closed loop whose linearisation is not
  // stable: the draws the lockstep test runs must all build.
  for (std::uint64_t s = 1; s <= 5; ++s) {
    const TestDefinition t = load_test(kExample, {"plant.uncertainty.seed=" + std::to_string(s)});
    EXPECT_NO_THROW(LbcbPlant(lbcb_params_from(t), 1.0 / t.control_rate_hz)) << "seed " << s;
  }
}

}  // namespace
}  // namespace marths::plant
