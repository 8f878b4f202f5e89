#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace marths::launcher {

struct RunOptions {
  std::string test;
  std::filesystem::path out;
  std::string mode = "lockstep";
  std::vector<std::string> sets;
  std::string dds_config = "auto";
  bool progress = true;
  bool recorder = true;            // start marths-recorder (DIR/record.mat)
  std::string source = "numsub";   // the service that publishes Target and reads Restoring
  // A hosts file (deploy/hosts/*.yaml): each service on its host, through the
  // host's exec prefix and with its DDS profile. Empty: all here, loopback.
  std::filesystem::path hosts;
  std::string security;            // DIR of scripts/make_security.sh, passed to every service; empty: off
  // --dashboard: `marths dashboard` beside the run, on this port (-1: none).
  int dashboard_port = -1;
};

// Returns the process exit code: 0 when every step completed.
int run(const RunOptions& options);

}  // namespace marths::launcher
