#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace marths::launcher {

struct DeployOptions {
  std::string action;              // up | down | status | start | abort
  std::filesystem::path hosts;     // the hosts file
  std::string test;                // up, status, start, abort: the test definition
  std::string mode = "lockstep";
  std::vector<std::string> sets;
  double wait_s = 20.0;            // status: how long to listen for ServiceStatus; start: for READY
};

// `marths deploy up|down|status|start|abort HOSTS.yaml`: the services of each
// host started and stopped there through the host's exec prefix (ssh in real
// use), as background processes with a pid file (manager: shell) or as the
// systemd units of deploy/systemd (manager: systemd). `status` asks each host
// whether its services run and lists the ServiceStatus seen on DDS; `start`
// sends TestControl START (with the supervisor host's DDS profile) once every
// placed service is READY with the same definition, `abort` sends ABORT.
int deploy(const DeployOptions& options);

}  // namespace marths::launcher
