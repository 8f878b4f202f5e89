// The monitor's arithmetic, without DDS: totals per topic from the services'
// endpoints, rates between refreshes, "recent" misses over the window, and the
// recorder's takes kept apart from the loop's.
#include <gtest/gtest.h>

#include <cstring>

#include "services/marths/monitor.hpp"

namespace {

using marths::launcher::MonitorModel;
using marths::launcher::ServiceView;

marths_EndpointCounters endpoint(const char* topic, bool writer, std::uint64_t samples, std::uint32_t missed) {
  marths_EndpointCounters c{};
  std::strncpy(c.topic, topic, sizeof c.topic - 1);
  c.is_writer = writer;
  c.samples = samples;
  c.deadline_missed = missed;
  return c;
}

std::map<std::string, ServiceView> services(std::uint64_t written, std::uint32_t offered, std::uint32_t requested) {
  std::map<std::string, ServiceView> m;
  ServiceView numsub;
  numsub.status.n_endpoints = 1;
  numsub.status.endpoints[0] = endpoint("marths_Target", true, written, offered);
  m["numsub"] = numsub;
  ServiceView controller;
  controller.status.n_endpoints = 1;
  controller.status.endpoints[0] = endpoint("marths_Target", false, written, requested);
  m["controller"] = controller;
  ServiceView recorder;
  recorder.status.n_endpoints = 1;
  recorder.status.endpoints[0] = endpoint("marths_Target", false, written, 0);
  m["recorder"] = recorder;
  return m;
}

constexpr std::int64_t kSecond = 1'000'000'000;

TEST(MonitorModel, TotalsRatesAndRecentMisses) {
  MonitorModel model(5.0);
  auto v = model.update(0, services(0, 0, 0));
  EXPECT_EQ(v.topics["Target"].rate_hz, 0.0);
  v = model.update(kSecond, services(1024, 0, 0));
  EXPECT_DOUBLE_EQ(v.topics["Target"].rate_hz, 1024.0);
  EXPECT_EQ(v.topics["Target"].taken, 1024u);     // the controller only
  EXPECT_EQ(v.topics["Target"].recorded, 1024u);  // the recorder, apart
  EXPECT_EQ(v.missed_total, 0u);
  v = model.update(2 * kSecond, services(2048, 3, 4));
  EXPECT_EQ(v.missed_total, 7u);
  EXPECT_EQ(v.missed_recent, 7u);
  // No new misses for more than the window: recent falls back to zero.
  for (int s = 3; s <= 8; ++s) v = model.update(s * kSecond, services(1024u * s, 3, 4));
  EXPECT_EQ(v.missed_total, 7u);
  EXPECT_EQ(v.missed_recent, 0u);
}

TEST(MonitorModel, JsonIsOneLine) {
  MonitorModel model;
  const auto v = model.update(0, services(10, 1, 2));
  const std::string j = marths::launcher::to_json(v, 1.0, "t", 3, nullptr, {});
  EXPECT_EQ(j.find('\n'), std::string::npos);
  EXPECT_NE(j.find("\"deadline_missed_total\": 3"), std::string::npos) << j;
  EXPECT_NE(j.find("\"Target\": {\"written\": 10"), std::string::npos) << j;
}

}  // namespace
