// What each loop service does with a received sample, as the pure functions
// the nodes call (the fuzz targets of tests/fuzz feed them any values): the
// plant's ActuatorCommand, numsub's Restoring, the controller's
// TestControl after the start and the calibration's ReferencePose.
#include <gtest/gtest.h>

#include <cstdint>
#include <limits>

#include "common/reference_check.hpp"
#include "services/controller/test_state_machine.hpp"
#include "services/numsub/restoring_check.hpp"
#include "services/plant/command_check.hpp"

namespace marths {
namespace {

constexpr std::uint64_t kHash = 0xabcdef0123456789ULL;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

TEST(PlantCommandCheck, AppliesAFiniteCommandOfThisTest) {
  const double s[6] = {0.01, -0.01, 0.0, 0.002, 0.0, -0.02};
  const plant::CommandCheck c = plant::check_command(kHash, 1, s, kHash, 0);
  EXPECT_EQ(c.verdict, plant::CommandVerdict::apply);
  EXPECT_EQ(c.gap, 0u);
}

TEST(PlantCommandCheck, RefusesAForeignCommandBeforeLookingAtIt) {
  const double s[6] = {kNaN, 0, 0, 0, 0, 0};
  const plant::CommandCheck c = plant::check_command(kHash + 1, 100, s, kHash, 5);
  EXPECT_EQ(c.verdict, plant::CommandVerdict::foreign);
  EXPECT_EQ(c.gap, 0u);  // a foreign tick is not counted as a gap
}

TEST(PlantCommandCheck, RefusesEveryNonFiniteStrokeAndCountsTheGap) {
  for (int i = 0; i < 6; ++i) {
    for (double bad : {kNaN, kInf, -kInf}) {
      double s[6] = {0, 0, 0, 0, 0, 0};
      s[i] = bad;
      const plant::CommandCheck c = plant::check_command(kHash, 10, s, kHash, 6);
      EXPECT_EQ(c.verdict, plant::CommandVerdict::non_finite) << "actuator " << i;
      EXPECT_EQ(c.gap, 3u);
    }
  }
}

TEST(PlantCommandCheck, NoGapBeforeTheFirstCommandNorForAnOldTick) {
  const double s[6] = {0, 0, 0, 0, 0, 0};
  EXPECT_EQ(plant::check_command(kHash, 1000, s, kHash, 0).gap, 0u);
  EXPECT_EQ(plant::check_command(kHash, 3, s, kHash, 7).gap, 0u);
  EXPECT_EQ(plant::check_command(kHash, ~std::uint64_t{0}, s, kHash, 1).gap, ~std::uint64_t{0} - 2);
}

numsub::RestoringFields restoring(long interface, std::uint64_t step, std::uint64_t hash, const double* x,
                                  const double* r) {
  numsub::RestoringFields f;
  f.interface = interface;
  f.step = step;
  f.test_hash = hash;
  f.x_meas = x;
  f.r_meas = r;
  return f;
}

TEST(NumsubRestoringCheck, AcceptsTheStepWaitedForAndALaterOne) {
  const double x[6] = {0.001, 0, 0, 0, 0, 0}, r[6] = {20, 0, 0, 0, 0, 0};
  EXPECT_EQ(numsub::check_restoring(restoring(0, 7, kHash, x, r), kHash, 7, false), numsub::RestoringVerdict::accept);
  EXPECT_EQ(numsub::check_restoring(restoring(1, 9, kHash, x, r), kHash, 7, false), numsub::RestoringVerdict::accept);
}

TEST(NumsubRestoringCheck, IgnoresOtherSitesAndSkipsStaleOrRepeatedSamples) {
  const double x[6] = {}, r[6] = {};
  EXPECT_EQ(numsub::check_restoring(restoring(-1, 7, kHash + 1, x, r), kHash, 7, false),
            numsub::RestoringVerdict::other_site);
  EXPECT_EQ(numsub::check_restoring(restoring(0, 6, kHash, x, r), kHash, 7, false), numsub::RestoringVerdict::stale);
  EXPECT_EQ(numsub::check_restoring(restoring(0, 7, kHash, x, r), kHash, 7, true), numsub::RestoringVerdict::stale);
}

TEST(NumsubRestoringCheck, RefusesAForeignSampleBeforeItsStepAndValues) {
  const double x[6] = {kNaN, 0, 0, 0, 0, 0}, r[6] = {};
  EXPECT_EQ(numsub::check_restoring(restoring(0, 0, kHash - 1, x, r), kHash, 7, true),
            numsub::RestoringVerdict::foreign);
}

TEST(NumsubRestoringCheck, RefusesANonFiniteMeasurement) {
  for (int i = 0; i < 6; ++i) {
    for (int which = 0; which < 2; ++which) {
      double x[6] = {}, r[6] = {};
      (which ? r : x)[i] = which ? -kInf : kNaN;
      EXPECT_EQ(numsub::check_restoring(restoring(0, 7, kHash, x, r), kHash, 7, false),
                numsub::RestoringVerdict::non_finite)
          << (which ? "r_meas" : "x_meas") << "[" << i << "]";
    }
  }
}

TEST(ControllerTestControl, StartIsSkippedHoldAndResumeAreReadAnythingElseAborts) {
  using controller::Input;
  Input in = Input::peers_ready;
  EXPECT_FALSE(controller::input_after_start(controller::kCommandStart, in));
  ASSERT_TRUE(controller::input_after_start(controller::kCommandHold, in));
  EXPECT_EQ(in, Input::hold);
  ASSERT_TRUE(controller::input_after_start(controller::kCommandResume, in));
  EXPECT_EQ(in, Input::resume);
  for (std::int64_t other : {std::int64_t{3}, std::int64_t{4}, std::int64_t{-1}, std::int64_t{1} << 40}) {
    ASSERT_TRUE(controller::input_after_start(other, in)) << other;
    EXPECT_EQ(in, Input::abort) << other;
  }
}

TEST(ReferencePoseCheck, UsesAFiniteSampleOfThisTest) {
  const double q[6] = {0.01, -0.002, 0.003, 0.01, -0.02, 0.0};
  EXPECT_EQ(check_reference(kHash, 12.5, q, 2e-5, 1.3e-4, kHash), ReferenceVerdict::use);
}

TEST(ReferencePoseCheck, RefusesBadFields) {
  const double q[6] = {0.01, -0.002, 0.003, 0.01, -0.02, 0.0};
  EXPECT_EQ(check_reference(kHash + 1, 12.5, q, 2e-5, 1.3e-4, kHash), ReferenceVerdict::foreign);
  // Another definition is refused before anything else is looked at.
  const double nan_pose[6] = {kNaN, 0, 0, 0, 0, 0};
  EXPECT_EQ(check_reference(kHash + 1, kNaN, nan_pose, kNaN, kNaN, kHash), ReferenceVerdict::foreign);
  for (double t : {kNaN, kInf, -kInf, -0.001})
    EXPECT_EQ(check_reference(kHash, t, q, 2e-5, 1.3e-4, kHash), ReferenceVerdict::bad_time) << t;
  for (int i = 0; i < 6; ++i)
    for (double bad : {kNaN, kInf, -kInf}) {
      double p[6] = {0, 0, 0, 0, 0, 0};
      p[i] = bad;
      EXPECT_EQ(check_reference(kHash, 1.0, p, 2e-5, 1.3e-4, kHash), ReferenceVerdict::non_finite_pose) << i;
    }
  for (double a : {0.0, -1e-5, kNaN, kInf}) {
    EXPECT_EQ(check_reference(kHash, 1.0, q, a, 1.3e-4, kHash), ReferenceVerdict::bad_accuracy) << a;
    EXPECT_EQ(check_reference(kHash, 1.0, q, 2e-5, a, kHash), ReferenceVerdict::bad_accuracy) << a;
  }
  EXPECT_STREQ(to_string(ReferenceVerdict::non_finite_pose), "pose not finite");
}

}  // namespace
}  // namespace marths
