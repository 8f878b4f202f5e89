// marths-intruder: a participant that is not part of the test, for the DDS
// Security tests. Two roles on a test's domain and partition:
//   write    writes ActuatorCommand (X1 and X2 at --stroke) as fast as the
//            controller does, to move the plant. Exit 3 when DDS Security
//            refuses the writer (Not Allowed By Security), 0 after writing.
//   observe  reads the plant's DaqSample (a witness: did the plant move?) and
//            prints the largest |stroke| seen; it stops 2 s after the last
//            sample or after --duration.
//   watch    prints each participant that DCPSParticipant reports (process
//            and host where announced): what a service can see of others.
// With --security DIR --identity NAME it uses NAME's certificate and
// permissions from DIR; without, it has none.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <thread>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "common/clock.hpp"
#include "common/config.hpp"
#include "common/dds/node.hpp"
#include "common/dds/qos.hpp"
#include "common/dds/security.hpp"
#include "common/dds/topics.hpp"

namespace {

using namespace marths;

qos::LoopTopic loop_params(const TestDefinition& t) {
  // As Node::loop_qos, so that the endpoints match when nothing stops them.
  qos::LoopTopic p;
  p.period_s = 1.0 / t.control_rate_hz;
  p.deadline_factor = t.qos.deadline_factor;
  p.depth = std::max(16, static_cast<int>(std::ceil(t.control_rate_hz)));
  p.lease_s = t.qos.lease_s;
  p.partition = t.name;
  return p;
}

int write(const dds::Participant& pp, const TestDefinition& t, double duration_s, double stroke_m) {
  dds::Topic<marths_ActuatorCommand> topic(pp, topic::kActuatorCommand);
  const dds::Qos q = qos::loop_topic(loop_params(t));
  const dds_entity_t w = dds_create_writer(pp.handle(), topic.handle(), q.get(), nullptr);
  if (w < 0) {
    fmt::print("intruder: dds_create_writer({}) refused: {} ({})\n", topic::kActuatorCommand, dds_strretcode(w), w);
    return w == DDS_RETCODE_NOT_ALLOWED_BY_SECURITY ? 3 : 1;
  }
  dds::Entity writer(w);
  marths_ActuatorCommand c{};
  c.site = t.site;
  // The worst case: an intruder that knows the test's definition hash, so
  // that only DDS Security, not the plant's hash check, stands in its way.
  // Unsecured, every service's ServiceStatus tells it; secured, nothing
  // matches and it keeps the hash of the definition it was given.
  c.test_hash = t.hash;
  {
    dds::Topic<marths_ServiceStatus> status_topic(pp, topic::kServiceStatus);
    dds::Reader<marths_ServiceStatus> status(pp, status_topic, qos::status(t.name, 2.0 * t.qos.lease_s));
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(3);
    marths_ServiceStatus st{};
    bool heard = false;
    while (!heard && std::chrono::steady_clock::now() < until) {
      heard = status.take(st);
      if (!heard) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    if (heard) c.test_hash = st.test_hash;
    fmt::print("intruder: definition hash {:016x} ({})\n", c.test_hash,
               heard ? fmt::format("read from {}'s ServiceStatus", st.service) : "of --test; no ServiceStatus heard");
  }
  c.stroke_cmd[0] = c.stroke_cmd[1] = stroke_m;  // X1, X2: the platform in +x
  const auto period = std::chrono::nanoseconds(static_cast<std::int64_t>(1e9 / t.control_rate_hz));
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(duration_s);
  std::uint64_t written = 0, refused = 0;
  std::uint32_t max_matched = 0;
  auto next = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() < end) {
    c.tick = 1'000'000'000ull + written;  // far ahead of the controller's
    c.send_time_ns = wall_ns();
    if (dds_write(w, &c) >= 0) ++written;
    else ++refused;
    if ((written & 1023) == 0) {
      dds_publication_matched_status_t pm;
      if (dds_get_publication_matched_status(w, &pm) >= 0) max_matched = std::max(max_matched, pm.current_count);
    }
    next += period;
    std::this_thread::sleep_until(next);
  }
  fmt::print("intruder: wrote {} ActuatorCommand samples ({} refused), readers matched at most {}\n", written,
             refused, max_matched);
  return 0;
}

int observe(const dds::Participant& pp, const TestDefinition& t, double duration_s) {
  dds::Topic<marths_DaqSample> topic(pp, topic::kDaqSample);
  dds::Reader<marths_DaqSample> reader(pp, topic, qos::loop_topic(loop_params(t)));
  dds::WaitSet ws(pp);
  ws.attach(reader);
  const auto start = std::chrono::steady_clock::now();
  auto last = start;
  std::uint64_t n = 0;
  double max_abs = 0.0;
  marths_DaqSample s;
  for (;;) {
    (void)ws.wait(DDS_MSECS(50));
    while (reader.take(s)) {
      ++n;
      last = std::chrono::steady_clock::now();
      for (double v : s.stroke) max_abs = std::max(max_abs, std::abs(v));
    }
    const auto now = std::chrono::steady_clock::now();
    if (now - start > std::chrono::duration<double>(duration_s)) break;
    if (n > 0 && now - last > std::chrono::seconds(2)) break;
  }
  fmt::print("observer: {} DaqSample, max |stroke| {:.6e} m\n", n, max_abs);
  return n > 0 ? 0 : 4;
}

int watch(const dds::Participant& pp, double duration_s) {
  const dds_entity_t rd = dds::check(dds_create_reader(pp.handle(), DDS_BUILTIN_TOPIC_DCPSPARTICIPANT, nullptr, nullptr),
                                     "dds_create_reader(DCPSParticipant)");
  dds::Entity reader(rd);
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(duration_s);
  while (std::chrono::steady_clock::now() < end) {
    void* buf[8] = {};
    dds_sample_info_t info[8];
    const dds_return_t n = dds_take(rd, buf, info, 8, 8);
    for (int i = 0; i < n; ++i) {
      const auto* p = static_cast<const dds_builtintopic_participant_t*>(buf[i]);
      char* name = nullptr;
      char* host = nullptr;
      const bool hn = p->qos && dds_qget_prop(p->qos, "__ProcessName", &name);
      const bool hh = p->qos && dds_qget_prop(p->qos, "__Hostname", &host);
      fmt::print("watch: participant {:02x}{:02x}{:02x}{:02x} state {} valid {} process {} host {}\n", p->key.v[0], p->key.v[1],
                 p->key.v[2], p->key.v[3], static_cast<int>(info[i].instance_state), info[i].valid_data,
                 hn ? name : "-", hh ? host : "-");
      dds_free(name);
      dds_free(host);
    }
    if (n > 0) (void)dds_return_loan(rd, buf, n);
    std::fflush(stdout);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"marths-intruder: a participant outside the test (DDS Security tests)"};
  std::string role, test, dds_config = "auto", security, identity;
  std::vector<std::string> sets;
  double duration_s = 10.0, stroke_m = 0.01;
  app.add_option("role", role, "write | observe | watch")->required()->check(CLI::IsMember({"write", "observe", "watch"}));
  app.add_option("--test", test, "the test definition (its domain, partition, site, rates)")->required();
  app.add_option("--set", sets, "as for the test");
  app.add_option("--dds-config", dds_config, "as for the services");
  app.add_option("--security", security, "scripts/make_security.sh DIR (needs --identity)");
  app.add_option("--identity", identity, "whose certificate and permissions in DIR to use");
  app.add_option("--duration", duration_s, "seconds");
  app.add_option("--stroke", stroke_m, "write: commanded X1 and X2 stroke, m");
  CLI11_PARSE(app, argc, argv);
  try {
    if (security.empty() != identity.empty()) throw std::runtime_error("--security and --identity go together");
    const TestDefinition t = load_test(test, sets);
    const auto domain = static_cast<dds_domainid_t>(t.domain_id);
    dds::Domain d(domain, resolve_dds_config(dds_config));
    const dds::Participant pp = security::make_participant(domain, security, identity);
    dds_guid_t guid;
    dds::check(dds_get_guid(pp.handle(), &guid), "dds_get_guid");
    fmt::print("intruder: participant {} on domain {}\n", security::guid_string(guid), domain);
    std::fflush(stdout);
    if (role == "watch") return watch(pp, duration_s);
    return role == "write" ? write(pp, t, duration_s, stroke_m) : observe(pp, t, duration_s);
  } catch (const std::exception& e) {
    fmt::print("intruder: {}\n", e.what());
    return 1;
  }
}
