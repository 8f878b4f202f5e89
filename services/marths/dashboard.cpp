#include "services/marths/dashboard.hpp"

#include <malloc.h>
#include <signal.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>

#include <fmt/format.h>
#include <httplib.h>
#include <nlohmann/json.hpp>

#include "common/clock.hpp"
#include "common/config.hpp"
#include "common/rt_loop.hpp"
#include "common/dds/dds.hpp"
#include "common/dds/node.hpp"
#include "common/dds/qos.hpp"
#include "common/dds/security.hpp"
#include "common/dds/topics.hpp"
#include "services/marths/dashboard_assets.hpp"
#include "services/marths/dashboard_history.hpp"
#include "services/marths/monitor.hpp"
#include "services/marths/param_client.hpp"

namespace marths::launcher {
namespace {

using Json = nlohmann::json;

volatile sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

const char* kPhase[] = {"idle", "armed", "running", "held", "ramp-down", "done", "aborted"};
const char* kSeverity[] = {"info", "warning", "error", "fatal"};

// A best-effort reader: it never slows a reliable writer of the loop down
// (a dashboard that falls behind loses samples of its plots, nothing else).
dds::Qos plot_qos(const std::string& partition) {
  dds::Qos q;
  dds_qset_reliability(q.get(), DDS_RELIABILITY_BEST_EFFORT, 0);
  dds_qset_history(q.get(), DDS_HISTORY_KEEP_LAST, 4096);
  dds_qset_partition1(q.get(), partition.c_str());
  return q;
}

// Cyclone DDS keeps a packet whose data is still needed (a sample not yet
// taken, a fragment) at the next free place of its receive buffer and
// reuses the buffer's space only once the buffer is replaced, so the pages
// of a buffer become resident one after the other as the test goes on, a
// few kB a second here. With Cyclone's default, a receive buffer of 1 MiB
// for each of two receive threads, that was the dashboard's resident memory
// growing by 100-150 kB a minute through the longest runs measured (14 min
// of a test, still growing; BENCHMARKS.md). The dashboard is no loop: one
// receive thread and a buffer of 256 KiB (two ReceiveBufferChunkSize of
// 128 KiB) are plenty, and the same filling-in ends within the first three
// minutes. Added after the chosen configuration, so that it overrides only
// these two settings.
std::string with_small_receive_buffers(const std::string& config) {
  constexpr const char* kReceive =
      "<CycloneDDS><Domain id=\"any\"><Internal><MultipleReceiveThreads>false</MultipleReceiveThreads></Internal>"
      "<Sizing><ReceiveBufferSize>256KiB</ReceiveBufferSize></Sizing></Domain></CycloneDDS>";
  std::string base = config;
  if (base.empty()) {  // CYCLONEDDS_URI or Cyclone's defaults, as dds::Domain would have taken
    const char* uri = std::getenv("CYCLONEDDS_URI");
    base = uri ? uri : "";
  }
  return base.empty() ? std::string(kReceive) : base + "," + kReceive;
}

bool is_loopback(const std::string& a) { return a == "127.0.0.1" || a == "localhost" || a == "::1"; }

constexpr const char* kTokenCookie = "marths_token";

// Compares in a time that does not depend on where the strings differ, so
// that the token cannot be guessed a character at a time.
bool same_token(const std::string& given, const std::string& token) {
  unsigned diff = given.size() == token.size() ? 0u : 1u;
  for (std::size_t i = 0; i < token.size(); ++i) {
    const unsigned char g = i < given.size() ? static_cast<unsigned char>(given[i]) : 0u;
    diff |= static_cast<unsigned>(g ^ static_cast<unsigned char>(token[i]));
  }
  return diff == 0;
}

// The value of one cookie in a Cookie header ("a=1; b=2"), or empty.
std::string cookie_value(const std::string& header, const std::string& name) {
  std::size_t at = 0;
  while (at < header.size()) {
    const std::size_t end = std::min(header.find(';', at), header.size());
    std::size_t b = at;
    while (b < end && header[b] == ' ') ++b;
    const std::size_t eq = header.find('=', b);
    if (eq < end && header.compare(b, eq - b, name) == 0) return header.substr(eq + 1, end - eq - 1);
    at = end + 1;
  }
  return {};
}

std::string random_token() {
  std::ifstream f("/dev/urandom", std::ios::binary);
  unsigned char b[16] = {};
  f.read(reinterpret_cast<char*>(b), sizeof b);
  if (!f) throw std::runtime_error("marths dashboard: cannot read /dev/urandom for the access token");
  std::string s;
  for (unsigned char c : b) s += fmt::format("{:02x}", c);
  return s;
}

class Station {
 public:
  Station(const DashboardOptions& o, const TestDefinition& t)
      : o_(o),
        t_(t),
        pp_(security::make_participant(static_cast<dds_domainid_t>(t.domain_id), o.security,
                                       o.security.empty() ? "launcher" : o.identity)),
        status_topic_(pp_, topic::kServiceStatus),
        event_topic_(pp_, topic::kEvent),
        state_topic_(pp_, topic::kTestState),
        control_topic_(pp_, topic::kTestControl),
        target_topic_(pp_, topic::kTarget),
        restoring_topic_(pp_, topic::kRestoring),
        param_topic_(pp_, topic::kParameter),
        status_reader_(pp_, status_topic_, qos::state(t.name)),
        event_reader_(pp_, event_topic_, qos::event(t.name)),
        state_reader_(pp_, state_topic_, qos::state(t.name)),
        target_reader_(pp_, target_topic_, plot_qos(t.name)),
        restoring_reader_(pp_, restoring_topic_, plot_qos(t.name)),
        param_reader_(pp_, param_topic_, qos::state(t.name)) {
    // The writers need the identity's permission: without it the page
    // still shows everything, and says why a command is refused.
    try {
      control_writer_.emplace(pp_, control_topic_, qos::state(t.name));
      params_.emplace(pp_, t);
    } catch (const std::exception& e) {
      control_writer_.reset();
      no_commands_ = fmt::format("identity '{}' may not send commands or parameters ({})", o.identity, e.what());
    }
  }

  const std::string& no_commands() const { return no_commands_; }

  // The data thread: takes what arrived, keeps the bounded history.
  void poll() {
    const std::int64_t now = monotonic_ns();
    std::lock_guard lock(mutex_);
    for (;;) {
      marths_ServiceStatus s{};
      void* buf[1] = {&s};
      dds_sample_info_t info;
      if (dds_take(status_reader_.handle(), buf, &info, 1, 1) <= 0) break;
      ServiceView& v = services_[s.service];
      if (info.valid_data) {
        v.status = s;
        last_seen_[s.service] = now;
        if (std::string(s.service) == "controller" && s.loop.cycles > 0) {
          wake_.push_back({elapsed(now), static_cast<double>(s.loop.wake_late_p99_ns) / 1e3,
                           static_cast<double>(s.loop.wake_late_max_ns) / 1e3});
        }
      }
      v.alive = info.instance_state == DDS_IST_ALIVE;
    }
    for (auto& [name, v] : services_) {
      v.age_s = static_cast<double>(now - last_seen_[name]) / 1e9;
      if (v.age_s > 2.0 * t_.qos.lease_s + 1.0) v.alive = false;
    }
    for (marths_Event e; event_reader_.take(e);) events_.push_back(e);
    for (marths_TestState s; state_reader_.take(s);) {
      if (!state_ || s.phase != state_->phase) {
        if (s.phase == marths_PHASE_RUNNING && !running_since_) running_since_ = now;
      }
      state_ = s;
    }
    for (marths_Target s; target_reader_.take(s);) {
      if (s.site != t_.site) continue;
      last_step_ = s.last_step;
      history_.target(s.step, s.t, s.x);
    }
    for (marths_Restoring s; restoring_reader_.take(s);) {
      if (s.site != t_.site) continue;
      if (history_.restoring(s.step, s.x_meas, s.r_meas)) last_restoring_step_ = s.step;
    }
    for (marths_Parameter p; param_reader_.take(p);)
      if (p.test_hash == t_.hash) parameters_[p.name] = p;
    if (params_) {
      std::lock_guard plock(param_mutex_);
      params_->poll();
    }
    if (now - last_view_ns_ >= 200'000'000) {
      view_ = model_.update(now, services_);
      last_view_ns_ = now;
    }
  }

  // What the page shows, as JSON, appended to `out`; the plots over the
  // last `window_s`. A caller that keeps `out` (a page's event stream)
  // reuses its storage from one snapshot to the next.
  void snapshot(double window_s, std::string& out) {
    std::lock_guard lock(mutex_);
    const std::int64_t now = monotonic_ns();
    Json j;
    const marths_TestState* st = state_ ? &*state_ : nullptr;
    const std::uint64_t steps = last_step_ + 1;
    // TestState carries the step of its last change of phase; the steps
    // measured since are in Restoring.
    const std::uint64_t k = std::max<std::uint64_t>(st ? st->step : 0, last_restoring_step_);
    j["test"] = {{"name", t_.name},
                 {"hash", fmt::format("{:016x}", t_.hash)},
                 {"domain", t_.domain_id},
                 {"phase", st ? kPhase[st->phase] : "none seen"},
                 {"reason", st ? std::string(st->reason) : std::string()},
                 {"step", k},
                 {"steps", last_step_ > 0 ? Json(steps) : Json(nullptr)},
                 {"elapsed_s", running_since_ ? static_cast<double>(now - *running_since_) / 1e9 : 0.0},
                 {"simulated_s", static_cast<double>(k) / t_.sim_rate_hz},
                 {"remaining_s", last_step_ > 0 ? static_cast<double>(steps - std::min(steps, k)) * t_.time_scale /
                                                      t_.sim_rate_hz
                                                : 0.0},
                 {"commands", no_commands_.empty() ? Json(true) : Json(no_commands_)}};
    j["monitor"] = Json::parse(to_json(view_, 0.0, t_.name, t_.domain_id, st, {}));
    Json ev = Json::array();
    const std::size_t from = events_.size() > 12 ? events_.size() - 12 : 0;
    for (std::size_t i = from; i < events_.size(); ++i) {
      const marths_Event& e = events_[i];
      ev.push_back({{"source", std::string(e.source)}, {"severity", kSeverity[e.severity & 3]},
                    {"code", std::string(e.code)}, {"step", e.step}, {"message", std::string(e.message)}});
    }
    j["events"] = ev;
    Json params = Json::array();
    for (const auto& [name, p] : parameters_) {
      params.push_back({{"name", name}, {"value", p.value}, {"unit", std::string(p.unit)}, {"min", p.min},
                        {"max", p.max}, {"min_exclusive", static_cast<bool>(p.min_exclusive)},
                        {"when", when_text(p.when)}, {"ramp_s", p.ramp_s}, {"service", std::string(p.service)},
                        {"change_seq", p.change_seq}, {"previous", p.previous}, {"changed_step", p.step}});
    }
    j["parameters"] = params;
    j["window_s"] = window_s;
    // The plots, the bulk of it, straight into `out`; then the rest.
    out += "{\"plots\":";
    append_plots_json(out, history_, wake_, window_s);
    for (const auto& [key, value] : j.items()) {
      fmt::format_to(std::back_inserter(out), ",\"{}\":", key);
      out += value.dump();
    }
    out += '}';
  }

  std::string snapshot(double window_s) {
    std::string out;
    snapshot(window_s, out);
    return out;
  }

  // hold | resume | abort, as `marths ctl`: the answer is the controller's
  // TestState carrying this command's seq, or its refusal.
  Json control(const std::string& command) {
    if (!control_writer_) return {{"ok", false}, {"message", no_commands_}};
    marths_TestControl c{};
    copy_bounded(c.test, t_.name);
    c.seq = static_cast<std::uint32_t>(wall_ns() / 1000000);
    c.test_hash = t_.hash;
    if (command == "hold") c.command = marths_CMD_HOLD;
    else if (command == "resume") c.command = marths_CMD_RESUME;
    else if (command == "abort") c.command = marths_CMD_ABORT;
    else return {{"ok", false}, {"message", fmt::format("unknown command '{}' (hold, resume, abort)", command)}};
    const std::int64_t sent = wall_ns();
    c.send_time_ns = sent;
    if (!control_writer_->write(c)) return {{"ok", false}, {"message", "writing TestControl failed"}};
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    while (std::chrono::steady_clock::now() < until) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      std::lock_guard lock(mutex_);
      if (state_ && state_->command_seq == c.seq) {
        return {{"ok", true},
                {"message", fmt::format("{}: test {} at step {}", command, kPhase[state_->phase], state_->step)}};
      }
      for (std::size_t i = 0; i < events_.size(); ++i) {
        const marths_Event& e = events_[i];
        const std::string code = e.code;
        if (e.send_time_ns >= sent && (code == "refused" || code == "config_mismatch"))
          return {{"ok", false}, {"message", fmt::format("{}: {}", e.source, e.message)}};
      }
    }
    return {{"ok", false}, {"message", "no confirmation from the controller within 5 s"}};
  }

  // A parameter change, as `marths ctl set`.
  Json set_param(const std::string& name, const std::string& text) {
    if (!params_) return {{"ok", false}, {"message", no_commands_}};
    double value = 0.0;
    try {
      value = parse_parameter_value(text);
    } catch (const std::exception& e) {
      return {{"ok", false}, {"message", fmt::format("{}: {}", name, e.what())}};
    }
    std::uint32_t seq = 0;
    {
      std::lock_guard plock(param_mutex_);
      if (!params_->connected()) return {{"ok", false}, {"message", "no service answers ParameterRequest"}};
      seq = params_->send(name, value);
    }
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    while (std::chrono::steady_clock::now() < until) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      std::lock_guard plock(param_mutex_);
      if (const auto r = params_->reply(seq))
        return {{"ok", static_cast<bool>(r->accepted)}, {"message", std::string(r->reason)}};
    }
    return {{"ok", false}, {"message", fmt::format("no answer to the change of {} within 5 s", name)}};
  }

  bool over() {
    std::lock_guard lock(mutex_);
    return state_ && (state_->phase == marths_PHASE_DONE || state_->phase == marths_PHASE_ABORTED);
  }

 private:
  double elapsed(std::int64_t now) const { return static_cast<double>(now - t0_) / 1e9; }

  const DashboardOptions& o_;
  const TestDefinition& t_;
  dds::Participant pp_;
  dds::Topic<marths_ServiceStatus> status_topic_;
  dds::Topic<marths_Event> event_topic_;
  dds::Topic<marths_TestState> state_topic_;
  dds::Topic<marths_TestControl> control_topic_;
  dds::Topic<marths_Target> target_topic_;
  dds::Topic<marths_Restoring> restoring_topic_;
  dds::Topic<marths_Parameter> param_topic_;
  dds::Reader<marths_ServiceStatus> status_reader_;
  dds::Reader<marths_Event> event_reader_;
  dds::Reader<marths_TestState> state_reader_;
  dds::Reader<marths_Target> target_reader_;
  dds::Reader<marths_Restoring> restoring_reader_;
  dds::Reader<marths_Parameter> param_reader_;
  std::optional<dds::Writer<marths_TestControl>> control_writer_;
  std::optional<ParamClient> params_;
  std::mutex param_mutex_;
  std::string no_commands_;

  std::mutex mutex_;  // everything below: the data thread writes, the server's threads read
  const std::int64_t t0_ = monotonic_ns();
  std::map<std::string, ServiceView> services_;
  std::map<std::string, std::int64_t> last_seen_;
  MonitorModel model_;
  MonitorView view_;
  std::int64_t last_view_ns_ = 0;
  // Fixed storage, allocated here once (see dashboard_history.hpp).
  Ring<marths_Event> events_{200};
  std::optional<marths_TestState> state_;
  std::optional<std::int64_t> running_since_;
  PlotHistory history_;
  Ring<std::array<double, 3>> wake_{1000};  // elapsed s, p99 us, max us
  std::uint64_t last_step_ = 0, last_restoring_step_ = 0;
  std::map<std::string, marths_Parameter> parameters_;
};

}  // namespace

int dashboard(const DashboardOptions& o, const std::atomic<bool>* stop) {
  // Every block of 128 kB or more in a mapping of its own, returned to the
  // system when freed: the snapshots' strings (100-200 kB, five a second per
  // page). glibc otherwise raises this threshold to the largest block freed
  // so far (here the ground motion file, read whole to hash the definition,
  // some MB), after which the snapshots are cut out of the server threads'
  // heaps, and their resident memory crept up by some 100 kB a minute while
  // a page was open (BENCHMARKS.md). Set before anything large is allocated.
  mallopt(M_MMAP_THRESHOLD, 128 * 1024);
  const TestDefinition t = load_test(o.test, o.sets);
  if (o.port < 0 || o.port > 65535) throw ConfigError(fmt::format("marths dashboard: --port {} is not a port", o.port));
  // Before any thread starts (DDS's, the server's): they all inherit it. In
  // either mode (the page does not know the run's): in lockstep the loops'
  // CPUs are merely left to the loops.
  const std::string placement = t.realtime.keep_off_loop_cpus
                                    ? rt::keep_off_cpus({t.realtime.controller_cpu, t.realtime.plant_cpu})
                                    : std::string("not moved (realtime.keep_off_loop_cpus false)");
  dds::Domain domain(static_cast<dds_domainid_t>(t.domain_id), with_small_receive_buffers(resolve_dds_config(o.dds_config)));
  Station station(o, t);
  const std::string token = is_loopback(o.bind) ? std::string() : random_token();

  httplib::Server server;
  // On another address every request carries the token: in the address the
  // operator opened (?token=), in a header, or in the cookie set when the
  // page was opened with it (so that the page's own script, style sheet,
  // events and buttons need nothing more). Without it nothing is served and
  // nothing is sent to the test.
  auto allowed = [&](const httplib::Request& req, httplib::Response& res) {
    if (token.empty()) return true;
    const bool in_query = req.has_param("token");
    const std::string given = in_query                              ? req.get_param_value("token")
                              : req.has_header("X-Marths-Token") ? req.get_header_value("X-Marths-Token")
                                                                   : cookie_value(req.get_header_value("Cookie"),
                                                                                  kTokenCookie);
    if (same_token(given, token)) {
      if (in_query)
        res.set_header("Set-Cookie", fmt::format("{}={}; Path=/; HttpOnly; SameSite=Strict", kTokenCookie, token));
      return true;
    }
    const std::string why =
        given.empty() ? fmt::format("marths dashboard: {} needs the access token printed at the start "
                                    "(open the address it printed, with ?token=...)",
                                    o.bind)
                      : "marths dashboard: the token given is not this dashboard's (it is printed at its start)";
    res.status = 403;
    if (req.path.rfind("/api/", 0) == 0) res.set_content(Json{{"ok", false}, {"message", why}}.dump(), "application/json");
    else res.set_content(why + "\n", "text/plain");
    return false;
  };
  server.Get("/", [&](const httplib::Request& req, httplib::Response& res) {
    if (allowed(req, res)) res.set_content(assets::kIndexHtml, "text/html; charset=utf-8");
  });
  server.Get("/uPlot.iife.min.js", [&](const httplib::Request& req, httplib::Response& res) {
    if (allowed(req, res)) res.set_content(assets::kUplotJs, "application/javascript");
  });
  server.Get("/uPlot.min.css", [&](const httplib::Request& req, httplib::Response& res) {
    if (allowed(req, res)) res.set_content(assets::kUplotCss, "text/css");
  });
  server.Get("/uPlot.LICENSE", [&](const httplib::Request& req, httplib::Response& res) {
    if (allowed(req, res)) res.set_content(assets::kUplotLicense, "text/plain");
  });
  server.Get("/api/snapshot", [&](const httplib::Request& req, httplib::Response& res) {
    if (!allowed(req, res)) return;
    res.set_content(station.snapshot(10.0), "application/json");
  });
  // Five snapshots a second, as server-sent events, until the page goes.
  server.Get("/events", [&](const httplib::Request& req, httplib::Response& res) {
    if (!allowed(req, res)) return;
    double window = 10.0;
    if (req.has_param("window")) {
      try {
        window = std::clamp(std::stod(req.get_param_value("window")), 1.0, kMaxWindowS);
      } catch (const std::exception&) {
        window = 10.0;
      }
    }
    res.set_header("Cache-Control", "no-cache");
    // One buffer for the stream's events, kept from one to the next.
    auto msg = std::make_shared<std::string>();
    res.set_chunked_content_provider("text/event-stream", [&station, &stop, window, msg](std::size_t,
                                                                                      httplib::DataSink& sink) {
      if (g_stop || (stop && stop->load())) {
        sink.done();
        return false;
      }
      msg->assign("data: ");
      station.snapshot(window, *msg);
      *msg += "\n\n";
      if (!sink.write(msg->data(), msg->size())) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
      return true;
    });
  });
  server.Post(R"(/api/control/(\w+))", [&](const httplib::Request& req, httplib::Response& res) {
    if (!allowed(req, res)) return;
    const Json r = station.control(req.matches[1]);
    if (!r["ok"].get<bool>()) res.status = 409;
    res.set_content(r.dump(), "application/json");
  });
  server.Post("/api/param", [&](const httplib::Request& req, httplib::Response& res) {
    if (!allowed(req, res)) return;
    if (!req.has_param("name") || !req.has_param("value")) {
      res.status = 400;
      res.set_content(Json{{"ok", false}, {"message", "give name and value"}}.dump(), "application/json");
      return;
    }
    const Json r = station.set_param(req.get_param_value("name"), req.get_param_value("value"));
    if (!r["ok"].get<bool>()) res.status = 409;
    res.set_content(r.dump(), "application/json");
  });

  // --port 0: any free port (the line below says which).
  const int port = o.port == 0 ? server.bind_to_any_port(o.bind.c_str()) : o.port;
  if (port <= 0 || (o.port != 0 && !server.bind_to_port(o.bind.c_str(), o.port))) {
    fmt::print(stderr, "marths dashboard: cannot listen on {}:{} (in use, or not an address of this host)\n", o.bind,
               o.port);
    return 1;
  }
  if (!stop) {  // a process of its own (else the caller's signals are the caller's)
    signal(SIGINT, on_signal);
    signal(SIGTERM, on_signal);
  }
  std::thread http([&] { server.listen_after_bind(); });
  fmt::print("marths dashboard: test {} ({:016x}, domain {}) at http://{}:{}/{}\n", t.name, t.hash, t.domain_id,
             o.bind, port, token.empty() ? "" : "?token=" + token);
  fmt::print("marths dashboard: {} (the loops: controller {}, plant {})\n", placement, t.realtime.controller_cpu,
             t.realtime.plant_cpu);
  if (!station.no_commands().empty()) fmt::print("marths dashboard: read only: {}\n", station.no_commands());
  std::fflush(stdout);
  const std::int64_t t0 = monotonic_ns();
  while (!g_stop && !(stop && stop->load())) {
    station.poll();
    if (o.duration_s > 0 && static_cast<double>(monotonic_ns() - t0) / 1e9 >= o.duration_s) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  g_stop = 1;
  server.stop();
  http.join();
  return 0;
}

}  // namespace marths::launcher
