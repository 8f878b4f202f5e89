// `marths dashboard`: the operator station. A DDS reader of one test (as
// `marths monitor`), and a web page served from this process (cpp-httplib):
// the test's state, every service and topic, plots of the last seconds, and
// the controls (hold, resume, abort; the controller's parameters), which go
// the same way as `marths ctl`'s.
//
// The page (services/marths/dashboard/www, built into the binary with the
// uPlot library and its licence) loads nothing from elsewhere. It gets a
// snapshot as a server-sent event five times a second; the plots are
// decimated here (at most kPlotRateHz points a second, kMaxWindowS kept),
// so the memory and the traffic are bounded for any test length.
//
// Access: it binds 127.0.0.1 unless told otherwise; on another address
// every request must carry the token printed at the start. With DDS
// Security, commands and parameter changes go out only if the identity's
// permissions let it write TestControl and ParameterRequest (the launcher's);
// with another identity (monitor) the page shows everything and every
// command is refused with the reason.
#pragma once

#include <atomic>
#include <string>
#include <vector>

namespace marths::launcher {

struct DashboardOptions {
  std::string test;
  std::vector<std::string> sets;
  std::string dds_config = "auto";
  std::string security;             // scripts/make_security.sh DIR; empty: off
  std::string identity = "launcher";  // with security: whose permissions
  int port = 8080;
  std::string bind = "127.0.0.1";
  double duration_s = 0.0;          // 0: until interrupted (or `stop` is set)
};

inline constexpr double kPlotRateHz = 200.0;  // points per second and series, at most
inline constexpr double kMaxWindowS = 60.0;   // the longest window the page may ask for

// Serves until SIGINT/SIGTERM, `duration_s` or *stop. Returns the exit code.
int dashboard(const DashboardOptions& options, const std::atomic<bool>* stop = nullptr);

}  // namespace marths::launcher
