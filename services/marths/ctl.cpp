// `marths ctl start|hold|resume|abort`: the operator's TestControl for
// services started by hand (or on several hosts), or beside `marths run`
// (give it the run's DIR/test.yaml, which has the same hash). hold, resume
// and abort wait for the controller's TestState to confirm that it accepted
// the command (the state carries the command's seq) and print the phase, or
// print why the controller refused. get and set read and change the
// controller's tunable parameters (param_client.hpp).
#include "services/marths/ctl.hpp"

#include <chrono>
#include <map>
#include <optional>
#include <thread>

#include <fmt/format.h>

#include "common/clock.hpp"
#include "common/config.hpp"
#include "common/dds/node.hpp"
#include "common/dds/qos.hpp"
#include "common/dds/security.hpp"
#include "common/dds/topics.hpp"
#include "services/marths/param_client.hpp"

namespace marths::launcher {
namespace {

// get: what the services publish, once they are there (transient-local:
// the current values come at once); set: the request and its answer.
int parameters(const CtlOptions& o, const TestDefinition& t, const dds::Participant& pp) {
  ParamClient client(pp, t);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(std::min(o.wait_s, 10.0));
  // Every parameter of a service comes in one burst: a little after the
  // first, the list is whole.
  std::optional<std::chrono::steady_clock::time_point> first;
  while (std::chrono::steady_clock::now() < deadline) {
    if (!client.poll().empty() && !first) first = std::chrono::steady_clock::now();
    if (first && std::chrono::steady_clock::now() - *first > std::chrono::milliseconds(300) &&
        (o.command == "get" || client.connected()))
      break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  if (client.parameters().empty()) {
    fmt::print(stderr, "marths ctl: no service of test {} ({:016x}, domain {}) publishes parameters\n", t.name,
               t.hash, t.domain_id);
    return 1;
  }
  if (o.command == "get") {
    for (const auto& [name, p] : client.parameters()) fmt::print("{}\n", format_parameter(p));
    return 0;
  }
  if (o.args.size() != 2) {
    fmt::print(stderr, "marths ctl set: give NAME VALUE (got {} arguments)\n", o.args.size());
    return 2;
  }
  double value = 0.0;
  try {
    value = parse_parameter_value(o.args[1]);
  } catch (const std::exception& e) {
    fmt::print(stderr, "marths ctl set {}: {}\n", o.args[0], e.what());
    return 2;
  }
  if (!client.connected()) {
    fmt::print(stderr, "marths ctl set: no service answers ParameterRequest for test {}\n", t.name);
    return 1;
  }
  const std::uint32_t seq = client.send(o.args[0], value);
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (std::chrono::steady_clock::now() < until) {
    if (const auto r = client.reply(seq)) {
      if (r->accepted) {
        fmt::print("marths ctl: {}: {}\n", r->service, r->reason);
        return 0;
      }
      fmt::print(stderr, "marths ctl: {} refused: {}\n", r->service, r->reason);
      return 1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  fmt::print(stderr, "marths ctl: no answer to the change of {} within 5 s\n", o.args[0]);
  return 1;
}

}  // namespace

int ctl(const CtlOptions& o) {
  const TestDefinition t = load_test(o.test, o.sets);
  dds::Domain domain(static_cast<dds_domainid_t>(t.domain_id), resolve_dds_config(o.dds_config));
  dds::Participant pp = security::make_participant(static_cast<dds_domainid_t>(t.domain_id), o.security, "launcher");
  if (o.command == "get" || o.command == "set") return parameters(o, t, pp);
  dds::Topic<marths_ServiceStatus> status_topic(pp, topic::kServiceStatus);
  dds::Topic<marths_TestControl> control_topic(pp, topic::kTestControl);
  dds::Reader<marths_ServiceStatus> status_reader(pp, status_topic, qos::status(t.name, 2.0 * t.qos.lease_s));
  dds::Writer<marths_TestControl> writer(pp, control_topic, qos::state(t.name));
  dds::Topic<marths_TestState> state_topic(pp, topic::kTestState);
  dds::Topic<marths_Event> event_topic(pp, topic::kEvent);
  dds::Reader<marths_TestState> state_reader(pp, state_topic, qos::state(t.name));
  dds::Reader<marths_Event> event_reader(pp, event_topic, qos::event(t.name));

  marths_TestControl c{};
  copy_bounded(c.test, t.name);
  // Distinct from any earlier command of another ctl or `marths run`.
  c.seq = static_cast<std::uint32_t>(wall_ns() / 1000000);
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
  } else if (o.command == "hold") {
    c.command = marths_CMD_HOLD;
  } else if (o.command == "resume") {
    c.command = marths_CMD_RESUME;
  } else {
    fmt::print(stderr, "marths ctl: unknown command '{}' (start, hold, resume, abort)\n", o.command);
    return 2;
  }
  // The refusals and phases from before this command are not its answer.
  const std::int64_t sent_ns = wall_ns();
  c.send_time_ns = wall_ns();
  if (!writer.write(c)) {
    fmt::print(stderr, "marths ctl: writing TestControl failed\n");
    return 1;
  }
  // Transient-local: late joiners get it too; stay until the readers have it.
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  (void)dds_wait_for_acks(writer.handle(), DDS_SECS(2));
  fmt::print("marths ctl: {} sent to test {} ({:016x})\n", o.command, t.name, t.hash);
  if (c.command == marths_CMD_START) return 0;
  // The controller stamps each TestState with the seq of the last command
  // it accepted: a state carrying ours is our command's answer, whatever
  // phase the test has reached from it since (a short test may have run to
  // its end after a resume before this reads its first state).
  static const char* kPhase[] = {"idle", "armed", "running", "held", "ramp-down", "done", "aborted"};
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  marths_TestState st{};
  bool have_state = false;
  while (std::chrono::steady_clock::now() < until) {
    marths_TestState s;
    while (state_reader.take(s)) {
      st = s;
      have_state = true;
    }
    if (have_state && st.command_seq == c.seq) {
      const marths_TestPhase led_to = c.command == marths_CMD_HOLD     ? marths_PHASE_HELD
                                      : c.command == marths_CMD_RESUME ? marths_PHASE_RUNNING
                                                                       : marths_PHASE_RAMP_DOWN;
      if (st.phase == led_to || c.command == marths_CMD_ABORT) {
        fmt::print("marths ctl: test {} is {} at step {}{}{}\n", t.name, kPhase[st.phase], st.step,
                   st.reason[0] ? ": " : "", st.reason);
      } else {
        fmt::print("marths ctl: test {} is {} by this command, and now {} at step {}{}{}\n", t.name,
                   kPhase[led_to], kPhase[st.phase], st.step, st.reason[0] ? ": " : "", st.reason);
      }
      return 0;
    }
    marths_Event e;
    while (event_reader.take(e)) {
      // refused: not allowed in this phase; config_mismatch: this ctl loaded
      // another definition than the services (the controller names both).
      const std::string code = e.code;
      if (e.send_time_ns >= sent_ns && (code == "refused" || code == "config_mismatch")) {
        fmt::print(stderr, "marths ctl: {}: {}\n", e.source, e.message);
        return 1;
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  fmt::print(stderr, "marths ctl: no confirmation from the controller within 5 s (last phase: {})\n",
             have_state ? kPhase[st.phase] : "none seen");
  return 1;
}

}  // namespace marths::launcher
