// A bad publisher for the fault tests: joins a running test's domain and
// partition and writes one loop sample that must be refused, either with a
// non-finite value or with the hash of another test definition.
//
//   inject_sample --test DIR/test.yaml --topic Target|Restoring|ActuatorCommand|DaqSample
//                 --bad nan|inf|hash
//
// It uses the services' own loop QoS (same deadline, so the endpoints
// match), waits until a reader has matched, writes, waits for the
// acknowledgement and exits 0; 1 if no reader matched within 10 s.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <thread>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "common/clock.hpp"
#include "common/config.hpp"
#include "common/dds/node.hpp"
#include "common/dds/qos.hpp"
#include "common/dds/topics.hpp"

namespace marths {
namespace {

template <typename T>
int publish(const dds::Participant& pp, const char* name, double rate_hz, int depth, const TestDefinition& t,
            T sample) {
  dds::Topic<T> topic(pp, name);
  qos::LoopTopic p;
  p.period_s = 1.0 / rate_hz;
  p.deadline_factor = t.qos.deadline_factor;
  p.depth = depth;
  p.lease_s = t.qos.lease_s;
  p.partition = t.name;
  dds::Writer<T> w(pp, topic, qos::loop_topic(p));
  for (int i = 0; i < 2000 && w.matched() == 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  if (w.matched() == 0) {
    fmt::print(stderr, "inject_sample: no reader of {} matched\n", name);
    return 1;
  }
  if (!w.write(sample)) {
    fmt::print(stderr, "inject_sample: write failed\n");
    return 1;
  }
  (void)dds_wait_for_acks(w.handle(), DDS_SECS(5));
  fmt::print("inject_sample: wrote one {} to {} readers\n", name, w.matched());
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  return 0;
}

int run(const std::string& test, const std::string& topic_name, const std::string& bad) {
  const TestDefinition t = load_test(test);
  dds::Domain domain(static_cast<dds_domainid_t>(t.domain_id), qos::loopback_config());
  dds::Participant pp(static_cast<dds_domainid_t>(t.domain_id));
  const double v = bad == "inf" ? std::numeric_limits<double>::infinity() : std::nan("");
  const bool value_bad = bad != "hash";
  // Another definition: this one's hash with one bit changed.
  const std::uint64_t hash = bad == "hash" ? t.hash ^ 0x1ULL : t.hash;
  const std::int64_t now = wall_ns();
  if (topic_name == "Target") {
    marths_Target s{};
    s.site = t.site;
    s.test_hash = hash;
    s.step = 1;
    s.last_step = 1;
    s.send_time_ns = now;
    s.x[0] = value_bad ? v : 0.01;
    return publish(pp, topic::kTarget, t.step_rate_hz(), 1024, t, s);
  }
  if (topic_name == "Restoring") {
    marths_Restoring s{};
    s.site = t.site;
    s.test_hash = hash;
    // The test's last step: ahead of any step numsub waits for (not skipped
    // as a duplicate), and still a plausible index for the supervisor.
    s.step = static_cast<std::uint64_t>(std::floor(t.duration_s * t.sim_rate_hz));
    s.send_time_ns = now;
    s.r_meas[0] = value_bad ? v : 1.0;
    return publish(pp, topic::kRestoring, t.step_rate_hz(), 1024, t, s);
  }
  if (topic_name == "ActuatorCommand") {
    marths_ActuatorCommand s{};
    s.site = t.site;
    s.test_hash = hash;
    s.tick = 0;  // were it applied, DaqSample.command_tick would fall back to 0
    s.send_time_ns = now;
    for (double& x : s.stroke_cmd) x = value_bad ? v : 0.02;
    return publish(pp, topic::kActuatorCommand, t.control_rate_hz, static_cast<int>(std::ceil(t.control_rate_hz)), t, s);
  }
  if (topic_name == "DaqSample") {
    marths_DaqSample s{};
    s.site = t.site;
    s.test_hash = hash;
    s.tick = 0;
    s.send_time_ns = now;
    s.ext[0] = value_bad ? v : 0.0;
    return publish(pp, topic::kDaqSample, t.control_rate_hz, static_cast<int>(std::ceil(t.control_rate_hz)), t, s);
  }
  fmt::print(stderr, "inject_sample: unknown topic '{}'\n", topic_name);
  return 2;
}

}  // namespace
}  // namespace marths

int main(int argc, char** argv) {
  CLI::App app{"inject_sample: write one bad loop sample into a running test"};
  std::string test, topic, bad = "nan";
  app.add_option("--test", test)->required();
  app.add_option("--topic", topic)->required();
  app.add_option("--bad", bad)->check(CLI::IsMember({"nan", "inf", "hash"}));
  CLI11_PARSE(app, argc, argv);
  try {
    return marths::run(test, topic, bad);
  } catch (const std::exception& e) {
    fmt::print(stderr, "inject_sample: {}\n", e.what());
    return 2;
  }
}
