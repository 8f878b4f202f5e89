// `marths run`: starts the services of a test as separate processes, on this
// host or each on its host of a hosts file, supervises them over DDS
// (readiness, START, progress, events), and writes the test's record and
// summary.
#include "services/marths/run.hpp"

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iostream>
#include <map>
#include <optional>
#include <thread>

#include <fmt/format.h>

#include "common/clock.hpp"
#include "common/dds/dds.hpp"
#include "common/ground_motion.hpp"
#include "common/metrics.hpp"
#include "common/dds/node.hpp"
#include "common/dds/qos.hpp"
#include "common/dds/security.hpp"
#include "common/dds/topics.hpp"
#include "common/formats/resolved_test.hpp"
#include "services/marths/hosts.hpp"
#include "services/marths/process.hpp"
#include "services/marths/summary.hpp"

namespace marths::launcher {
namespace {

volatile sig_atomic_t g_interrupted = 0;
void on_signal(int) { g_interrupted = 1; }

// Prints where marths-openfresco listens and waits until its client has
// connected and set up (its status says so), it has exited, or the
// connect timeout has passed; marths-openfresco reports each case itself.
void wait_for_openfresco_client(const TestDefinition& t, Child& site, dds::Reader<marths_ServiceStatus>& status_reader,
                                volatile sig_atomic_t& interrupted) {
  const auto& n = t.numerical;
  fmt::print("  OpenFresco {} site on {}:{} (units {}, {}): start the client now (waiting up to {:g} s)\n", n.protocol,
             n.bind, n.port, n.length_unit, n.force_unit, n.connect_timeout_s);
  std::fflush(stdout);
  const auto deadline = std::chrono::steady_clock::now() +
                        std::chrono::duration<double>(n.connect_timeout_s + t.qos.start_timeout_s + 5.0);
  while (site.running && !interrupted && std::chrono::steady_clock::now() < deadline) {
    marths_ServiceStatus st;
    while (status_reader.take(st)) {
      if (std::strcmp(st.service, "openfresco") != 0) continue;
      if (std::strncmp(st.detail, "OpenFresco client ", 18) == 0 || st.state != marths_SERVICE_STARTING) {
        fmt::print("  {}\n", st.detail);
        return;
      }
    }
    int wstatus = 0;
    if (waitpid(site.pid, &wstatus, WNOHANG) == site.pid) {
      site.running = false;
      site.exit_code = WIFEXITED(wstatus) ? WEXITSTATUS(wstatus) : 128 + WTERMSIG(wstatus);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

}  // namespace

int run(const RunOptions& options) {
  // numerical.source openfresco: an OpenFresco client (OpenSees) steps the
  // test through marths-openfresco, in numsub's place.
  RunOptions o = options;
  if (o.source == "numsub" && load_test(o.test, o.sets).numerical.source == "openfresco") o.source = "openfresco";
  std::optional<Deployment> dep;
  std::vector<std::string> sets = o.sets;
  if (!o.hosts.empty()) {
    dep = load_deployment(o.hosts);
    std::vector<std::string> needed{"plant", "controller", o.source};
    if (o.recorder) needed.push_back("recorder");
    for (const std::string& s : needed) (void)dep->host_of(s);
    // The cross-site topics' deadline follows the link; the value goes into
    // the definition (and its hash) so that writers and readers agree on it.
    // A --set of the operator's comes later and wins.
    if (dep->host_of(o.source).name != dep->host_of("controller").name && dep->link_latency_s > 0.0)
      sets.insert(sets.begin(), fmt::format("qos.link_latency={:.9g}", dep->link_latency_s));
  }
  const TestDefinition t = load_test(o.test, sets);
  const Mode mode = parse_mode(o.mode);
  // The launcher's own threads and what it starts (the services apply it
  // again themselves, the loops pin back onto their CPUs): see keep_off_loop_cpus.
  (void)keep_off_loop_cpus(mode, t);
  check_mode_allowed(t, mode);
  // Check the record here, before any service starts, so a bad file is
  // reported once and clearly.
  const GroundMotion gm = load_ground_motion(t.ground_motion.file, t.ground_motion.scale);
  if (mode == Mode::realtime && t.ticks_per_step() < 2) {
    throw ConfigError(fmt::format("{}: realtime mode needs rates.control >= 2 x rates.simulation (got {:g} and {:g} Hz)",
                                  t.file.string(), t.control_rate_hz, t.sim_rate_hz));
  }
  std::filesystem::create_directories(o.out);
  const std::filesystem::path resolved = std::filesystem::absolute(o.out) / "test.yaml";
  formats::write_resolved_test(resolved, t);
  // The services load the resolved copy, so they agree on every value.
  const TestDefinition resolved_def = load_test(resolved);

  signal(SIGINT, on_signal);
  signal(SIGTERM, on_signal);
  // --dashboard: the operator station as a process of its own beside the
  // run (its own DDS participant), stopped when the run ends.
  std::optional<pid_t> dashboard_pid;
  if (o.dashboard_port >= 0) {
    const std::string port = std::to_string(o.dashboard_port), file = resolved.string();
    std::vector<std::string> args = {"/proc/self/exe", "dashboard", "--test", file, "--port", port,
                                     "--dds-config", o.dds_config};
    if (!o.security.empty()) args.insert(args.end(), {"--security", std::filesystem::absolute(o.security).string()});
    const pid_t pid = fork();
    if (pid == 0) {
      std::vector<char*> argv;
      for (std::string& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      execv(argv[0], argv.data());
      _exit(127);
    }
    if (pid > 0) dashboard_pid = pid;
  }
  struct StopDashboard {
    std::optional<pid_t>& pid;
    ~StopDashboard() {
      if (!pid) return;
      kill(*pid, SIGTERM);
      waitpid(*pid, nullptr, 0);
    }
  } stop_dashboard{dashboard_pid};

  // With DDS Security, the hosts file's folder wins over --security.
  const std::filesystem::path security_dir =
      dep && !dep->security_dir.empty() ? dep->security_dir
                                        : (o.security.empty() ? std::filesystem::path{} : std::filesystem::absolute(o.security));
  dds::Domain domain(static_cast<dds_domainid_t>(t.domain_id),
                     dep ? dds_config_xml(*dep, dep->supervisor_host()) : resolve_dds_config(o.dds_config, mode == Mode::realtime, dds_recv_priority(mode, t, "launcher")));
  // Every service's certificates, before any service starts (throws naming the missing file).
  if (!security_dir.empty())
    for (const std::string& s : {std::string("plant"), std::string("controller"), o.source, std::string("recorder")})
      (void)security::files_for(security_dir, s);
  dds::Participant pp =
      security::make_participant(static_cast<dds_domainid_t>(t.domain_id), security_dir.string(), "launcher");
  dds::Topic<marths_Target> target_topic(pp, topic::kTarget);
  dds::Topic<marths_Restoring> restoring_topic(pp, topic::kRestoring);
  dds::Topic<marths_ServiceStatus> status_topic(pp, topic::kServiceStatus);
  dds::Topic<marths_LoopBreakdown> breakdown_topic(pp, topic::kLoopBreakdown);
  dds::Topic<marths_TestControl> control_topic(pp, topic::kTestControl);
  dds::Topic<marths_Event> event_topic(pp, topic::kEvent);
  dds::Reader<marths_Target> target_reader(pp, target_topic, qos::record(t.name));
  dds::Reader<marths_Restoring> restoring_reader(pp, restoring_topic, qos::record(t.name));
  dds::Reader<marths_ServiceStatus> status_reader(pp, status_topic, qos::status(t.name, 2.0 * t.qos.lease_s));
  dds::Reader<marths_LoopBreakdown> breakdown_reader(pp, breakdown_topic, qos::status(t.name, 2.0 * t.qos.lease_s));
  dds::Reader<marths_Event> event_reader(pp, event_topic, qos::event(t.name));
  dds::Writer<marths_TestControl> control_writer(pp, control_topic, qos::state(t.name));

  // Where each service runs: here, or on its host through the host's prefix
  // with the host's DDS profile (inline in CYCLONEDDS_URI, which also goes
  // through ssh). The files the definition names must be at the same paths
  // there (a shared folder or the same checkout); the hash check refuses to
  // start when their content differs.
  auto placement = [&](const std::string& service, std::vector<std::string> args) {
    SpawnOptions so;
    if (!dep) {
      args.insert(args.end(), {"--dds-config", o.dds_config});
      if (!security_dir.empty()) args.insert(args.end(), {"--security", security_dir.string()});
      return std::pair{args, so};
    }
    const Host& h = dep->host_of(service);
    so.prefix = h.exec;
    so.remote_shell = h.remote_shell;
    so.bin_dir = h.bin_dir;
    so.env.emplace_back("CYCLONEDDS_URI", dds_config_xml(*dep, h));
    args.insert(args.end(), {"--dds-config", "env"});
    if (!security_dir.empty()) args.insert(args.end(), {"--security", security_dir.string()});
    return std::pair{args, so};
  };
  auto where = [&](const std::string& service) {
    return dep ? fmt::format("{} on host {}", service, dep->host_of(service).name) : service;
  };
  const std::filesystem::path out_abs = std::filesystem::absolute(o.out);
  const std::vector<std::string> args{"--test", resolved.string(), "--mode", o.mode};
  // The recorder first, and apart from the others: it must be matched before
  // START, and it outlives them so as to take their last samples.
  std::optional<Child> recorder;
  if (o.recorder) {
    // The run's mode: in realtime the recorder's DDS receive thread then runs
    // SCHED_FIFO with a large socket buffer, like the services'; a starved
    // receive thread loses samples once the keep-last writers move on.
    std::vector<std::string> rargs{"--test", resolved.string(), "--mode", o.mode, "--out", out_abs.string()};
    auto [a, so] = placement("recorder", rargs);
    recorder = spawn("recorder", a, out_abs / "recorder.log", so);
  }
  // A monitor placed on a host watches the run from there (its JSON lines
  // in monitor.log); it is stopped when the run ends.
  std::optional<Child> monitor;
  if (dep) {
    for (const Host& h : dep->hosts) {
      if (std::find(h.services.begin(), h.services.end(), "monitor") == h.services.end()) continue;
      auto [a, so] = placement("monitor", {"monitor", "--test", resolved.string(), "--json"});
      so.program = "marths";
      monitor = spawn("monitor", a, out_abs / "monitor.log", so);
    }
  }
  // plant.udp.start_rig: marths-rig stands where the real-time target would
  // (on the plant's host with a hosts file), started before the plant looks
  // for its first scan; like the monitor it is no service of the loop, and is
  // stopped when the run ends.
  std::optional<Child> rig;
  if (t.plant.backend == "udp" && t.plant.udp.start_rig) {
    SpawnOptions so;
    if (dep) {
      const Host& h = dep->host_of("plant");
      so.prefix = h.exec;
      so.remote_shell = h.remote_shell;
      so.bin_dir = h.bin_dir;
    }
    rig = spawn("rig", {"--test", resolved.string(), "--mode", o.mode}, out_abs / "rig.log", so);
  }
  std::vector<Child> children;
  if (o.source == "openfresco") {
    // The site first: the box starts only once the client is there (the
    // client may take minutes to come, the others' start would time out).
    auto [a, so] = placement(o.source, args);
    children.push_back(spawn(o.source, a, out_abs / "openfresco.log", so));
    wait_for_openfresco_client(t, children.back(), status_reader, g_interrupted);
  }
  // instrument.log: marths-instrument publishes a rig's reference instrument
  // beside the loop (calibration), a service like the others.
  std::vector<std::string> services{"plant", "controller", o.source};
  if (!t.instrument.log.empty()) services.emplace_back("instrument");
  for (const std::string& s : services) {
    // The site is gone (no client, or a refused one, until its timeout): the box is not started.
    if (s == "openfresco" || (o.source == "openfresco" && !children.front().running)) continue;
    auto [a, so] = placement(s, args);
    children.push_back(spawn(s, a, out_abs / fmt::format("{}.log", s), so));
  }
  if (dep) {
    for (const std::string& s : {std::string("plant"), std::string("controller"), o.source, std::string("recorder")}) {
      if (s == "recorder" && !o.recorder) continue;
      const Host& h = dep->host_of(s);
      fmt::print("  {:<10} on {} ({}{}{})\n", s, h.name, h.address.empty() ? "" : h.address + ", ",
                 h.exec.empty() ? std::string("local") : fmt::format("{}", fmt::join(h.exec, " ")),
                 ", dds " + h.dds);
    }
  }
  fmt::print("marths run: {} ({} mode), sim {:g} Hz, control {:g} Hz, output in {}\n", t.name,
             to_string(mode), t.sim_rate_hz, t.control_rate_hz, o.out.string());
  if (!security_dir.empty()) {
    fmt::print("  DDS Security on: every participant authenticated and its topics granted by the CA in {}\n",
               security_dir.string());
  }

  Record rec;
  std::map<std::string, marths_ServiceStatus> status;
  std::map<std::string, marths_LoopBreakdown> breakdown;
  std::vector<marths_Event> events;
  auto drain = [&] {
    marths_Target tg;
    // The summary is of this run's site; other sites' services record their own.
    while (target_reader.take(tg))
      if (tg.site == t.site) rec.add_target(tg);
    marths_Restoring rs;
    while (restoring_reader.take(rs))
      if (rs.site == t.site) rec.add_restoring(rs);
    marths_ServiceStatus st;
    while (status_reader.take(st)) status[st.service] = st;
    marths_LoopBreakdown bd;
    while (breakdown_reader.take(bd))
      if (bd.site == t.site) breakdown[bd.service] = bd;
    marths_Event ev;
    while (event_reader.take(ev)) {
      events.push_back(ev);
      static const char* sev[] = {"info", "warning", "error", "FATAL"};
      fmt::print("  event [{}] {} {}: {}\n", ev.source, sev[ev.severity], ev.code, ev.message);
    }
  };
  auto reap_one = [](Child& c) {
    if (!c.running) return;
    int wstatus = 0;
    if (waitpid(c.pid, &wstatus, WNOHANG) == c.pid) {
      c.running = false;
      c.exit_code = WIFEXITED(wstatus) ? WEXITSTATUS(wstatus) : 128 + WTERMSIG(wstatus);
    }
  };
  auto reap = [&] {
    for (Child& c : children) reap_one(c);
    if (recorder) reap_one(*recorder);
  };
  auto any_running = [&] {
    for (const Child& c : children)
      if (c.running) return true;
    return false;
  };
  std::uint32_t seq = 0;
  auto command = [&](marths_TestCommand cmd) {
    marths_TestControl c{};
    copy_bounded(c.test, t.name);
    c.seq = ++seq;
    c.command = cmd;
    c.test_hash = resolved_def.hash;
    c.send_time_ns = wall_ns();
    (void)control_writer.write(c);
  };

  std::string failure;
  // Readiness: every service has matched its peers and loaded the same definition.
  const auto start_deadline = std::chrono::steady_clock::now() +
                              std::chrono::milliseconds(static_cast<int>(t.qos.start_timeout_s * 1000 + 2000));
  // A service that failed or exited first is reported after a grace second,
  // unless a differing definition shows up meanwhile: that is the cause to
  // name (the others fail because of it, and may say so first).
  std::string problem;
  auto problem_since = std::chrono::steady_clock::now();
  for (;;) {
    drain();
    reap();
    int ready = 0;
    std::vector<std::string> expected{o.source, "controller", "plant"};
    if (!t.instrument.log.empty()) expected.emplace_back("instrument");
    if (recorder) expected.push_back("recorder");
    std::string now_problem;
    for (const std::string& s : expected) {
      auto it = status.find(s);
      if (it == status.end()) continue;
      if (it->second.test_hash != resolved_def.hash && failure.empty()) {
        failure = fmt::format("{} (host name {}, pid {}) loaded test definition {:016x}, expected {:016x}: not starting",
                              where(s), it->second.host, it->second.pid, it->second.test_hash, resolved_def.hash);
      }
      if (it->second.state == marths_SERVICE_FAILED && now_problem.empty()) {
        now_problem = fmt::format("{} failed before the start: {}", where(s), it->second.detail);
      }
      if (it->second.state == marths_SERVICE_READY || it->second.state == marths_SERVICE_RUNNING) ++ready;
    }
    if (!failure.empty()) break;
    if (ready == static_cast<int>(expected.size())) break;
    for (const Child& c : children) {
      if (!c.running && now_problem.empty())
        now_problem = fmt::format("{} exited with code {} before the test started", where(c.service), c.exit_code);
    }
    if (recorder && !recorder->running && now_problem.empty())
      now_problem = fmt::format("{} exited with code {} before the test started", where("recorder"), recorder->exit_code);
    if (!now_problem.empty() && problem.empty()) {
      problem = now_problem;
      problem_since = std::chrono::steady_clock::now();
    }
    if (!problem.empty() && std::chrono::steady_clock::now() - problem_since > std::chrono::seconds(1)) {
      failure = problem;
      break;
    }
    if (g_interrupted) failure = "interrupted";
    if (!failure.empty()) break;
    if (std::chrono::steady_clock::now() > start_deadline) {
      std::string missing;
      for (const std::string& s : expected) {
        auto it = status.find(s);
        if (it == status.end()) missing += fmt::format(" {} (not discovered: no status)", where(s));
        else if (it->second.state != marths_SERVICE_READY)
          missing += fmt::format(" {} ({}: {})", where(s), state_name(it->second.state), it->second.detail);
      }
      failure = fmt::format("services not ready within {:g} s, the test does not start:{}", t.qos.start_timeout_s + 2,
                            missing);
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }

  const auto t0 = std::chrono::steady_clock::now();
  if (failure.empty()) {
    command(marths_CMD_START);
    auto last_print = t0;
    std::optional<std::chrono::steady_clock::time_point> recorder_gone_at;
    while (any_running()) {
      drain();
      reap();
      for (const Child& c : children) {
        if (!c.running && c.exit_code != 0 && failure.empty()) {
          failure = fmt::format("{} exited with code {}", c.service, c.exit_code);
        }
      }
      // A test that is not recorded whole did not happen. The recorder ends
      // once every service has said its last word (DONE or FAILED) and the
      // topics are quiet, while a service may still be tearing down its
      // participant: that is the normal end, not a failure. Its final
      // status reaches this reader too, within a grace period.
      if (recorder && !recorder->running && failure.empty()) {
        bool all_final = true;
        for (const Child& c : children) {
          const auto it = status.find(c.service);
          all_final = all_final && it != status.end() &&
                      (it->second.state == marths_SERVICE_DONE || it->second.state == marths_SERVICE_FAILED);
        }
        const auto now = std::chrono::steady_clock::now();
        if (!recorder_gone_at) recorder_gone_at = now;
        if (recorder->exit_code != 0 || (!all_final && now - *recorder_gone_at > std::chrono::seconds(2))) {
          failure = fmt::format("recorder exited with code {} during the test", recorder->exit_code);
        } else if (now - *recorder_gone_at > std::chrono::duration<double>(t.qos.flush_timeout_s + 10.0)) {
          // Its final status said, a service has no reason to stay longer
          // than its flush: it hangs in its teardown.
          for (const Child& c : children)
            if (c.running && failure.empty())
              failure = fmt::format("{} still running {:g} s after its final status", c.service,
                                    t.qos.flush_timeout_s + 10.0);
        }
      }
      if (g_interrupted && failure.empty()) failure = "interrupted";
      if (!failure.empty()) break;
      const auto now = std::chrono::steady_clock::now();
      if (o.progress && now - last_print > std::chrono::seconds(1)) {
        last_print = now;
        const double wall = std::chrono::duration<double>(now - t0).count();
        const std::uint64_t done = rec.restorings();
        const std::uint64_t total = rec.planned();
        const double pct = total ? 100.0 * static_cast<double>(done) / static_cast<double>(total) : 0.0;
        const double factor = wall > 0 ? static_cast<double>(done) / t.sim_rate_hz / wall : 0.0;
        if (o.source == "openfresco") {
          // The client decides when the test ends: there is no total yet.
          fmt::print("  step {} ({:.2f} x real time, paced by the OpenFresco client)\n", done, factor);
        } else if (mode == Mode::lockstep) {
          // Lockstep waits for every sample: it keeps no rate, so a deadline
          // means nothing here and is not shown.
          fmt::print("  step {}/{} ({:.0f} %), {:.2f} x real time (lockstep: as fast as the loop goes)\n", done, total,
                     pct, factor);
        } else {
          // As the summary counts them: the loop's endpoints, not the
          // recorder's (an observer).
          std::uint64_t misses = 0;
          for (auto& [name, st] : status) {
            if (name == "recorder") continue;
            for (std::uint32_t i = 0; i < st.n_endpoints && i < 8; ++i) misses += st.endpoints[i].deadline_missed;
          }
          fmt::print("  step {}/{} ({:.0f} %), real-time factor {:.2f}, deadline misses so far {}\n", done, total, pct,
                     factor, misses);
        }
        std::fflush(stdout);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }
  if (!failure.empty()) {
    // Stop everyone: ABORT first (the controller holds), then signals.
    command(marths_CMD_ABORT);
    // 3 s for everyone to stop, and as long as a service reports HELD (the
    // controller ramping the actuators to rest, bounded by the ramp itself)
    // up to 10 minutes: killing it mid-ramp would leave the rig where it was.
    const auto abort_start = std::chrono::steady_clock::now();
    auto ramping = [&] {
      for (const auto& [name, st] : status)
        if (st.state == marths_SERVICE_HELD) return true;
      return false;
    };
    // A service that has said DONE or FAILED is in its last act, waiting
    // for the recorder to acknowledge its history (qos.flush_timeout):
    // a signal then would cut the record short.
    auto flushing = [&] {
      for (const Child& c : children) {
        const auto it = status.find(c.service);
        if (c.running && it != status.end() &&
            (it->second.state == marths_SERVICE_DONE || it->second.state == marths_SERVICE_FAILED))
          return true;
      }
      return false;
    };
    const auto flush_bound = std::chrono::seconds(3) + std::chrono::duration<double>(t.qos.flush_timeout_s);
    while (any_running()) {
      const auto waited = std::chrono::steady_clock::now() - abort_start;
      if (waited > std::chrono::seconds(3) && !(ramping() && waited < std::chrono::minutes(10)) &&
          !(flushing() && waited < flush_bound))
        break;
      drain();
      reap();
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    for (Child& c : children)
      if (c.running) kill(c.pid, SIGTERM);
    for (int i = 0; i < 100 && any_running(); ++i) {
      reap();
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    for (Child& c : children)
      if (c.running) kill(c.pid, SIGKILL);
    while (any_running()) {
      reap();
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  }
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (recorder && recorder->running) {
    // The others are gone: the recorder stops by itself once it has their
    // final status and the topics are quiet; a crashed service never sends
    // one, so after a grace period SIGTERM (it closes the file cleanly).
    // Either wait lasts as long as the recorder is still writing a backlog
    // (its progress, the Restoring samples recorded, goes on growing): a
    // recorder that fell behind on a loaded host loses nothing by it.
    auto wait_recorder = [&](double quiet_s) {
      std::uint64_t seen = 0;
      auto last_change = std::chrono::steady_clock::now();
      while (recorder->running &&
             std::chrono::steady_clock::now() - last_change < std::chrono::duration<double>(quiet_s)) {
        drain();
        reap_one(*recorder);
        auto it = status.find("recorder");
        if (it != status.end() && it->second.progress != seen) {
          seen = it->second.progress;
          last_change = std::chrono::steady_clock::now();
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      }
    };
    wait_recorder(3.0);
    if (recorder->running) kill(recorder->pid, SIGTERM);
    wait_recorder(10.0);
    if (recorder->running) {
      kill(recorder->pid, SIGKILL);
      while (recorder->running) {
        reap_one(*recorder);
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
      }
    }
  }
  for (int i = 0; i < 10; ++i) {
    drain();
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  if (monitor && monitor->running) {
    kill(monitor->pid, SIGTERM);
    for (int i = 0; i < 150 && monitor->running; ++i) {
      reap_one(*monitor);
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    if (monitor->running) kill(monitor->pid, SIGKILL);
    while (monitor->running) {
      reap_one(*monitor);
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  }
  if (rig) {
    reap_one(*rig);
    if (rig->running) kill(rig->pid, SIGTERM);
    for (int i = 0; i < 150 && rig->running; ++i) {
      reap_one(*rig);
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    if (rig->running) kill(rig->pid, SIGKILL);
    while (rig->running) {
      reap_one(*rig);
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  }

  SummaryInput in;
  in.test = &resolved_def;
  in.mode = mode;
  in.security = !security_dir.empty();
  in.wall_s = wall_s;
  in.failure = failure;
  for (const Child& c : children) in.exit_codes[c.service] = c.exit_code;
  if (recorder) {
    in.exit_codes["recorder"] = recorder->exit_code;
    in.record_file = (o.out / "record.mat").string();
  }
  in.status = status;
  in.breakdown = breakdown;
  in.events = events;
  write_timeseries(rec, o.out / "timeseries.csv");
  const Summary s = summarize(rec, in);
  write_summary_json(s, in, o.out / "summary.json");
  print_summary(s, in, std::cout);
  if (!failure.empty()) {
    fmt::print(stderr, "marths run: FAILED: {}\n", failure);
    if (recorder && recorder->exit_code != 0) children.push_back(*recorder);
    for (const Child& c : children) {
      if (c.exit_code != 0) fmt::print(stderr, "  {} (exit {}), last lines of {}:\n{}", c.service, c.exit_code, c.log, tail_of(c.log, 8));
    }
    return 1;
  }
  if (recorder && recorder->exit_code != 0) {
    fmt::print(stderr, "marths run: FAILED: the recorder exited with code {} (see {}):\n{}", recorder->exit_code,
               recorder->log, tail_of(recorder->log, 8));
    return 1;
  }
  return s.steps_completed == s.steps_planned ? 0 : 1;
}

}  // namespace marths::launcher
