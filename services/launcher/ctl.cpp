// `marths ctl start|abort`: the operator's TestControl for services started
// by hand (or on several hosts).
#include "services/launcher/ctl.hpp"

#include <chrono>
#include <map>
#include <thread>

#include <fmt/format.h>

#include "common/clock.hpp"
#include "common/config.hpp"
#include "common/node.hpp"
#include "common/qos.hpp"
#include "common/topics.hpp"

namespace marths::launcher {

int ctl(const CtlOptions& o) {
  const TestDefinition t = load_test(o.test, o.sets);
  dds::Domain domain(static_cast<dds_domainid_t>(t.domain_id), resolve_dds_config(o.dds_config));
  dds::Participant pp(static_cast<dds_domainid_t>(t.domain_id));
  dds::Topic<marths_ServiceStatus> status_topic(pp, topic::kServiceStatus);
  dds::Topic<marths_TestControl> control_topic(pp, topic::kTestControl);
  dds::Reader<marths_ServiceStatus> status_reader(pp, status_topic, qos::status(t.name, 2.0 * t.qos.lease_s));
  dds::Writer<marths_TestControl> writer(pp, control_topic, qos::state(t.name));

  marths_TestControl c{};
  copy_bounded(c.test, t.name);
  c.seq = 1;
  c.test_hash = t.hash;
  if (o.command == "start") {
    c.command = marths_CMD_START;
    std::map<std::string, marths_ServiceStatus> seen;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(o.wait_s);
    for (;;) {
      marths_ServiceStatus s;
      while (status_reader.take(s)) seen[s.service] = s;
      int ready = 0;
      std::string missing;
      for (const char* name : {"numsub", "controller", "plant"}) {
        auto it = seen.find(name);
        if (it == seen.end()) {
          missing += fmt::format(" {} (not seen)", name);
        } else if (it->second.test_hash != t.hash) {
          fmt::print(stderr, "marths ctl: {} on {} loaded definition {:016x}, this one is {:016x}: not starting\n",
                     name, it->second.host, it->second.test_hash, t.hash);
          return 1;
        } else if (it->second.state == marths_SERVICE_READY) {
          ++ready;
        } else {
          missing += fmt::format(" {} (state {})", name, static_cast<int>(it->second.state));
        }
      }
      if (ready == 3) break;
      if (std::chrono::steady_clock::now() > deadline) {
        fmt::print(stderr, "marths ctl: not all services ready within {:g} s:{}\n", o.wait_s, missing);
        return 1;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  } else if (o.command == "abort") {
    c.command = marths_CMD_ABORT;
  } else {
    fmt::print(stderr, "marths ctl: unknown command '{}' (start, abort)\n", o.command);
    return 2;
  }
  c.send_time_ns = wall_ns();
  if (!writer.write(c)) {
    fmt::print(stderr, "marths ctl: writing TestControl failed\n");
    return 1;
  }
  // Transient-local: late joiners get it too; stay until the readers have it.
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  (void)dds_wait_for_acks(writer.handle(), DDS_SECS(2));
  fmt::print("marths ctl: {} sent to test {} ({:016x})\n", o.command, t.name, t.hash);
  return 0;
}

}  // namespace marths::launcher
