#pragma once
// A deployment (hosts file): which host runs which service, how to reach the
// host, and the DDS profile of each. Used by `marths run --hosts` and
// `marths deploy`.
//
//   deployment:
//     name: three-sites
//     supervisor: ops             # the host `marths run` itself runs on
//     link_latency: 20 ms         # expected one-way latency between hosts
//     security_dir: /etc/marths/security   # --security DIR to every service (scripts/make_security.sh)
//     # security: off             # required instead of security_dir when hosts use lan or wan
//   hosts:
//     lab:
//       address: 10.211.0.2       # the address DDS binds to on that host
//       exec: ip netns exec mh-lab   # or: ssh lab1 (arguments are then quoted for its shell)
//       dds: wan                  # loopback | lan | wan | PATH.xml
//       services: [controller, plant]
//
// Every value is checked on loading; an error names the file, line, field and
// value. Unknown keys are errors.
#include <filesystem>
#include <string>
#include <vector>

#include "common/config.hpp"

namespace marths::launcher {

struct Host {
  std::string name;
  std::string address;                 // IPv4 address DDS binds to (lan, wan)
  std::vector<std::string> exec;       // command prefix that runs a program there; empty: this machine
  bool remote_shell = false;           // the prefix hands a command line to a shell (ssh): quote it
  std::string dds = "wan";             // loopback | lan | wan | file
  std::filesystem::path dds_file;      // dds: a path to a Cyclone XML file (absolute)
  std::filesystem::path bin_dir;       // where marths-* are on that host; empty: beside this marths
  std::filesystem::path run_dir;       // `marths deploy`: logs and pid files there; empty: /tmp/marths-deploy
  std::string manager = "shell";       // `marths deploy`: shell (nohup, pid file) | systemd (marths@SERVICE)
  std::vector<std::string> services;   // numsub, controller, plant, recorder, monitor, ...
};

struct Deployment {
  std::filesystem::path file;
  std::string name;
  std::string supervisor;              // host name of the launcher
  double link_latency_s = 0.0;
  std::filesystem::path security_dir;  // empty: no DDS Security
  std::vector<Host> hosts;

  // The host a service is placed on; throws ConfigError naming the file
  // when the service is placed nowhere.
  const Host& host_of(const std::string& service) const;
  const Host& supervisor_host() const;
};

// Services a host may list.
const std::vector<std::string>& known_services();

// Loads and validates a hosts file. Throws ConfigError.
Deployment load_deployment(const std::filesystem::path& file);

// The Cyclone DDS XML of one host: loopback only; LAN (multicast discovery on
// the host's interface); WAN (no multicast, every host of the deployment as
// a unicast peer); or the host's own file.
std::string dds_config_xml(const Deployment& d, const Host& h);

// Quotes one argument for a POSIX shell ('...').
std::string shell_quote(const std::string& arg);

}  // namespace marths::launcher
