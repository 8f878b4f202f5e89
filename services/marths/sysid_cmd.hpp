#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace marths::launcher {

struct SysidOptions {
  std::string test;
  std::filesystem::path out;
  std::vector<std::string> sets;
  std::string dds_config = "auto";
  bool progress = true;
  bool recorder = true;
  bool plots = true;
  bool refit = false;   // estimate and fit again from DIR/run, without running the loop
  std::string python = "/usr/bin/python3";
};

// `marths sysid TEST.yaml --out DIR` (paper 3.3 iii): drives the loop in
// lockstep with marths-excite as the Target source (DIR/run: the run's own
// record and logs), estimates the 6x6 H(f) by H1 with Welch averaging, fits
// the MIMO model, writes DIR/model.json, DIR/frf.json, DIR/summary.json and
// the Bode plots (scripts/sysid_plots.py). Returns 0 on success.
int sysid(const SysidOptions& options);

}  // namespace marths::launcher
