// marths simulate: a test in one process, without DDS, for studies of many
// runs. numsub's model (SubstructureModel), the controller's chain
// (ControllerLoop, from controller_setup.hpp) and the plant's emulator
// (behind its HardwareInterface) are stepped in the order that
// `marths run --mode lockstep` runs them across three processes:
//
//   plant:      the start scan (command 0)
//   numsub:     Target(0)
//   controller: per tick: the scan answering the last command -> read ->
//               [Restoring(k) -> numsub integrates to k+1 -> Target(k+1)]
//               -> update -> ActuatorCommand
//   plant:      per command: write, then the scan after it
//
// Lockstep's record depends only on that order, not on timing, so the
// record (timeseries.csv) and the summary's figures are lockstep's, byte for
// byte (tests/integration/test_simulate.cpp). Its speed is the blocks' own:
// no DDS hops, no context switches. Only what lockstep can run: the
// emulator behind the plant (no UDP target, no OpenFresco client), one
// interface at the test's site, no operator commands.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace marths::launcher {

struct SimulateOptions {
  std::string test;
  std::filesystem::path out;
  std::vector<std::string> sets;
};

// Writes OUT/test.yaml, timeseries.csv and summary.json (mode "simulate")
// and prints the summary. Returns 0 when every step completed, 1 when the
// test stopped early (an interlock: the summary says why); throws
// ConfigError for a definition it cannot run, naming the field.
int simulate(const SimulateOptions& options);

}  // namespace marths::launcher
