#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace marths::launcher {

struct CalibrateOptions {
  std::string test;
  std::filesystem::path out;
  std::vector<std::string> sets;
  // 0 (-1 for the seed): the test's calibration section (60, 30, 11 by default).
  int fit_poses = 0, validation_poses = 0;
  std::int64_t seed = -1;
  // A rig's instrument: its logs of the two passes (marths-instrument
  // publishes them); empty: the emulator's own instrument (plant.reference).
  std::filesystem::path instrument_log, validation_log;
  std::string dds_config = "auto";
  bool progress = true;
  // Offline: the fit (and validation) from the records in DIR/fit and
  // DIR/validation; with the logs, their rows matched to the DAQ by time.
  bool refit = false;
  // "fit" or "validation": that pass only, through the loop, with no
  // instrument on DDS (a rig's instrument logs it meanwhile); its record is
  // kept in DIR/PASS for the offline step (--refit with the logs).
  std::string pass;
};

// `marths calibrate TEST.yaml --out DIR` (paper 3.3 ii), over the loop as
// `marths sysid` is: a first run in lockstep (DIR/fit) with marths-excite
// publishing the quasi-static pattern as Target (the validation poses, then
// the fitting poses) through the test's geometry, the recorder keeping
// DaqSample and ReferencePose; the fit on that record; a second run
// (DIR/validation) of the validation poses through the fitted geometry.
// Writes DIR/calibration.yaml (for controller.calibration) and
// DIR/summary.json with the errors before and after. Exit 0 when the
// paper's bounds are met.
// A rig whose instrument only logs (it cannot publish as the rig moves):
//   --pass fit                  the fit pass only, its record kept;
//   --refit --instrument-log F  the fit offline from that record and the
//                               instrument's log (placed on the record's
//                               clock by time_match.hpp): calibration.yaml,
//                               summary.json, not validated yet (exit 0);
//   --pass validation           the validation poses through that file;
//   --refit --instrument-log F --validation-log V   fit and validation
//                               offline, the paper's bounds as above.
int calibrate(const CalibrateOptions& o);

}  // namespace marths::launcher
