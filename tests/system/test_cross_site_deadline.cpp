// The deadline of the cross-site topics (Target, Restoring: the step rate)
// follows qos.link_latency, the controller-plant topics keep theirs; and
// since it changes the hash, writers and readers that disagree on it never
// meet in one test. Real Cyclone DDS participants on loopback, domain 84.
#include <gtest/gtest.h>

#include "common/dds/node.hpp"

namespace marths {
namespace {

const std::string kExample = std::string(MARTHS_SOURCE_DIR) + "/deploy/examples/paper-sdof.yaml";

dds_duration_t deadline_of(const dds::Qos& q) {
  dds_duration_t d = 0;
  EXPECT_TRUE(dds_qget_deadline(q.get(), &d));
  return d;
}

NodeOptions options(const std::vector<std::string>& extra) {
  NodeOptions o;
  o.test = kExample;
  o.sets = {"test.domain_id=84", "rates.simulation=64 Hz", "rates.control=2048 Hz", "rates.time_scale=4"};
  o.sets.insert(o.sets.end(), extra.begin(), extra.end());
  o.dds_config = "loopback";
  return o;
}

TEST(CrossSiteDeadline, StepRateTopicsAllowTheLinksRoundTrip) {
  // One domain per process at a time: one node after the other.
  dds_duration_t near_step = 0, near_control = 0;
  std::uint64_t near_hash = 0;
  {
    Node near("numsub", options({}));
    near_step = deadline_of(near.loop_qos(near.test().step_rate_hz()));
    near_control = deadline_of(near.loop_qos(2048.0));
    near_hash = near.test().hash;
  }
  Node far("numsub", options({"qos.link_latency=25 ms"}));
  const double step = 4.0 / 64.0;  // s of wall time per step
  // deadline_factor 4: 4 x 62.5 ms; plus 2 x 25 ms across the link.
  EXPECT_NEAR(static_cast<double>(near_step), 4 * step * 1e9, 1e3);
  EXPECT_NEAR(static_cast<double>(deadline_of(far.loop_qos(far.test().step_rate_hz()))), (4 * step + 0.05) * 1e9, 1e3);
  // The control-rate topics stay beside the rig: unchanged.
  EXPECT_EQ(deadline_of(far.loop_qos(2048.0)), near_control);
  EXPECT_NEAR(static_cast<double>(near_control), 4.0 / 2048.0 * 1e9, 1e3);
  // Part of the definition, so a host that disagrees is refused at the start.
  EXPECT_NE(near_hash, far.test().hash);
}

}  // namespace
}  // namespace marths
