#pragma once

#include <string>
#include <vector>

namespace marths::launcher {

struct CtlOptions {
  std::string command;             // start | hold | resume | abort | get | set
  std::vector<std::string> args;   // set: NAME VALUE
  std::string test;
  std::vector<std::string> sets;
  std::string dds_config = "auto";
  std::string security;            // scripts/make_security.sh DIR (identity "launcher"); empty: off
  double wait_s = 20.0;            // start: how long to wait for READY services
};

// Sends a TestControl command for the test. `start` first waits until
// numsub, controller and plant report READY with the same definition hash.
// `get` lists the test's tunable parameters, one a line; `set NAME VALUE`
// asks for a change and waits for its answer: non-zero with the reason when
// refused.
int ctl(const CtlOptions& options);

}  // namespace marths::launcher
