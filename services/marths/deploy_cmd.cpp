#include "services/marths/deploy_cmd.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <map>
#include <thread>

#include <fmt/format.h>

#include "common/config.hpp"
#include "common/dds/dds.hpp"
#include "common/dds/node.hpp"
#include "common/dds/qos.hpp"
#include "common/dds/security.hpp"
#include "common/dds/topics.hpp"
#include "common/clock.hpp"
#include "services/marths/hosts.hpp"
#include "services/marths/process.hpp"

namespace marths::launcher {
namespace {

// Runs a shell script on a host through its prefix; returns its exit code.
// Output goes to this terminal.
int on_host(const Host& h, const std::string& script) {
  std::vector<std::string> argv = h.exec;
  argv.push_back("sh");
  argv.push_back("-c");
  // ssh hands its arguments to the remote shell as one line: quote the script.
  argv.push_back(h.remote_shell ? shell_quote(script) : script);
  std::vector<char*> cargv;
  for (auto& a : argv) cargv.push_back(a.data());
  cargv.push_back(nullptr);
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error("fork failed");
  if (pid == 0) {
    execvp(cargv[0], cargv.data());
    std::perror(cargv[0]);
    _exit(127);
  }
  int st = 0;
  while (waitpid(pid, &st, 0) < 0) {
  }
  return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
}

std::filesystem::path run_dir(const Deployment& d, const Host& h) {
  return h.run_dir.empty() ? std::filesystem::path("/tmp/marths-deploy") / d.name : h.run_dir;
}

std::filesystem::path bin_of(const Host& h, const std::string& service) {
  return (h.bin_dir.empty() ? self_dir() : h.bin_dir) / ("marths-" + service);
}

// Services that `deploy` keeps running (the monitor is the operator's view).
bool long_running(const std::string& s) { return s != "monitor"; }

// START only once every service the hosts file places (the recorder too)
// reports READY with this definition's hash; a service that differs or is not
// discovered is named with its host and nothing starts. ABORT at once.
int start_or_abort(const Deployment& d, const DeployOptions& o) {
  const TestDefinition t = load_test(o.test, o.sets);
  dds::Domain domain(static_cast<dds_domainid_t>(t.domain_id), dds_config_xml(d, d.supervisor_host()));
  dds::Participant pp = security::make_participant(static_cast<dds_domainid_t>(t.domain_id), d.security_dir.string(), "launcher");
  dds::Topic<marths_ServiceStatus> status_topic(pp, topic::kServiceStatus);
  dds::Topic<marths_TestControl> control_topic(pp, topic::kTestControl);
  dds::Reader<marths_ServiceStatus> reader(pp, status_topic, qos::status(t.name, 2.0 * t.qos.lease_s));
  dds::Writer<marths_TestControl> writer(pp, control_topic, qos::state(t.name));
  marths_TestControl c{};
  copy_bounded(c.test, t.name);
  c.seq = 1;
  c.test_hash = t.hash;
  c.command = o.action == "start" ? marths_CMD_START : marths_CMD_ABORT;
  if (o.action == "start") {
    std::map<std::string, marths_ServiceStatus> seen;
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(o.wait_s);
    for (;;) {
      marths_ServiceStatus st;
      while (reader.take(st)) seen[st.service] = st;
      std::string missing;
      for (const Host& h : d.hosts) {
        for (const std::string& s : h.services) {
          if (!long_running(s)) continue;
          auto it = seen.find(s);
          if (it == seen.end()) {
            missing += fmt::format(" {} on host {} (not discovered)", s, h.name);
          } else if (it->second.test_hash != t.hash) {
            fmt::print(stderr, "marths deploy: {} on host {} ({}, pid {}) loaded definition {:016x}, this one is "
                               "{:016x}: not starting\n", s, h.name, it->second.host, it->second.pid,
                       it->second.test_hash, t.hash);
            return 1;
          } else if (it->second.state != marths_SERVICE_READY) {
            missing += fmt::format(" {} on host {} ({})", s, h.name, state_name(it->second.state));
          }
        }
      }
      if (missing.empty()) break;
      if (std::chrono::steady_clock::now() > until) {
        fmt::print(stderr, "marths deploy: not every service is ready within {:g} s, not starting:{}\n", o.wait_s,
                   missing);
        return 1;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }
  c.send_time_ns = wall_ns();
  if (!writer.write(c)) {
    fmt::print(stderr, "marths deploy: writing TestControl failed\n");
    return 1;
  }
  // Transient-local: stay until the readers have it.
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  (void)dds_wait_for_acks(writer.handle(), DDS_SECS(2));
  fmt::print("marths deploy: {} sent to test {} ({:016x})\n", o.action, t.name, t.hash);
  return 0;
}

}  // namespace

int deploy(const DeployOptions& o) {
  const Deployment d = load_deployment(o.hosts);
  if ((o.action == "up" || o.action == "start" || o.action == "abort") && o.test.empty())
    throw ConfigError(fmt::format("marths deploy {}: --test TEST.yaml is required", o.action));
  std::string test_abs;
  if (!o.test.empty()) {
    (void)load_test(o.test, o.sets);  // a bad definition fails here, once, not on every host
    test_abs = std::filesystem::absolute(o.test).string();
  }
  if (o.action == "start" || o.action == "abort") return start_or_abort(d, o);
  int failures = 0;
  for (const Host& h : d.hosts) {
    const std::string dir = run_dir(d, h).string();
    for (const std::string& s : h.services) {
      if (!long_running(s)) continue;
      const std::string unit = fmt::format("marths@{}.service", s);
      const std::string pidf = shell_quote(dir + "/" + s + ".pid");
      std::string script;
      if (o.action == "up") {
        if (h.manager == "systemd") {
          script = "systemctl start " + unit;
        } else {
          std::string cmd = fmt::format("env CYCLONEDDS_URI={} {} --test {} --mode {} --dds-config env",
                                        shell_quote(dds_config_xml(d, h)), shell_quote(bin_of(h, s).string()),
                                        shell_quote(test_abs), shell_quote(o.mode));
          for (const std::string& x : o.sets) cmd += " --set " + shell_quote(x);
          if (!d.security_dir.empty()) cmd += " --security " + shell_quote(d.security_dir.string());
          if (s == "recorder") cmd += " --out " + shell_quote(dir);
          // A service already running is left alone: one per host and name.
          script = fmt::format(
              "mkdir -p {dir} && if [ -f {pid} ] && kill -0 $(cat {pid}) 2>/dev/null; then echo already running; "
              "else nohup {cmd} > {log} 2>&1 < /dev/null & echo $! > {pid}; fi",
              fmt::arg("dir", shell_quote(dir)), fmt::arg("pid", pidf), fmt::arg("cmd", cmd),
              fmt::arg("log", shell_quote(dir + "/" + s + ".log")));
        }
      } else if (o.action == "down") {
        script = h.manager == "systemd"
                     ? "systemctl stop " + unit
                     : fmt::format("if [ -f {p} ]; then kill $(cat {p}) 2>/dev/null; rm -f {p}; fi; true", fmt::arg("p", pidf));
      } else {
        script = h.manager == "systemd" ? "systemctl is-active --quiet " + unit
                                        : fmt::format("[ -f {p} ] && kill -0 $(cat {p}) 2>/dev/null", fmt::arg("p", pidf));
      }
      const int rc = on_host(h, script);
      if (o.action == "status") {
        fmt::print("{:<10} {:<10} {}\n", h.name, s, rc == 0 ? "running" : "not running");
      } else {
        fmt::print("{:<10} {:<10} {} {}\n", h.name, s, o.action, rc == 0 ? "ok" : fmt::format("FAILED (exit {})", rc));
        if (rc != 0) ++failures;
      }
    }
  }
  if (o.action == "status" && !o.test.empty() && o.wait_s > 0) {
    // What the services say on DDS: state, host, and whether they loaded this definition.
    const TestDefinition t = load_test(o.test, o.sets);
    dds::Domain domain(static_cast<dds_domainid_t>(t.domain_id), dds_config_xml(d, d.supervisor_host()));
    dds::Participant pp = security::make_participant(static_cast<dds_domainid_t>(t.domain_id), d.security_dir.string(), "launcher");
    dds::Topic<marths_ServiceStatus> topic(pp, topic::kServiceStatus);
    dds::Reader<marths_ServiceStatus> reader(pp, topic, qos::status(t.name, 2.0 * t.qos.lease_s));
    std::map<std::string, marths_ServiceStatus> seen;
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(o.wait_s);
    std::size_t expected = 0;
    for (const Host& h : d.hosts)
      for (const std::string& s : h.services) expected += long_running(s) ? 1 : 0;
    while (std::chrono::steady_clock::now() < until && seen.size() < expected) {
      marths_ServiceStatus st;
      while (reader.take(st)) seen[st.service] = st;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    fmt::print("on DDS (domain {}, partition {}), within {:g} s:\n", t.domain_id, t.name, o.wait_s);
    for (const Host& h : d.hosts) {
      for (const std::string& s : h.services) {
        if (!long_running(s)) continue;
        auto it = seen.find(s);
        if (it == seen.end()) {
          fmt::print("  {:<10} (host {}) not discovered\n", s, h.name);
          ++failures;
          continue;
        }
        const bool same = it->second.test_hash == t.hash;
        fmt::print("  {:<10} (host {}) {} pid {} on {}, definition {:016x}{}\n", s, h.name,
                   state_name(it->second.state), it->second.pid, it->second.host, it->second.test_hash,
                   same ? "" : fmt::format(" DIFFERS from {:016x}", t.hash));
        if (!same) ++failures;
      }
    }
  }
  return failures == 0 ? 0 : 1;
}

}  // namespace marths::launcher
