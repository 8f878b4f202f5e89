// Putting a reference instrument's log on a calibration pass's clock. Pure:
// no DDS, no files.
//
// On a rig the instrument (a Krypton K600, a laser tracker) logs the
// platform's pose on its own clock while the rig moves through the pattern;
// the record keeps the DAQ's scans on the test's clock (tick / rates.control).
// The pass starts at rest and its first pose's ramp begins at the first
// command, so both see the same first move: the offset between the clocks is
// first taken from it (the first time the string pots, and the log's poses
// through the string-pot geometry, leave rest by more than kMoveThreshold),
// then refined by least squares over the whole pass (the log's poses as
// string-pot readings against the record's pots interpolated in time, after
// the best linear map of the pots onto the readings, which takes up the
// uncalibrated geometry's error to first order), and its uncertainty told
// from the two halves of the pass estimated alone and from the curvature of
// the fit. The geometry need not be calibrated: its error is a bias of the
// readings that depends on the pose, not on the time.
#pragma once

#include <stdexcept>
#include <string>

#include "services/marths/calibrate/calibration.hpp"

namespace marths::calibrate {

// The string pots' departure from rest that counts as a move, m.
inline constexpr double kMoveThreshold = 0.2e-3;
// A log whose poses, as string-pot readings, stay this far from the record's
// pots at the best offset is not of this pass (RMS, m).
inline constexpr double kMatchRmsLimit = 2e-3;

struct TimeMatch {
  double offset_s = 0.0;          // the test's time = the log's time + offset
  double first_move_s = 0.0;      // the record's first move, the test's time
  double log_first_move_s = 0.0;  // the log's first move, its own clock
  double coarse_offset_s = 0.0;   // from the first move alone
  double halves_s[2] = {0.0, 0.0};  // from each half of the pass alone
  double sigma_s = 0.0;           // the least squares' standard error
  // How well the offset is known: the largest of the halves' departures
  // from it, 3 sigma and half a DAQ scan.
  double known_to_s = 0.0;
  double rms_residual = 0.0;      // m, readings, log against record, at the offset
  std::size_t rows = 0;           // the log's rows over the pass that were used
};

struct MatchError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// The test's time of the record's first move (its first scan's pots as
// rest). Throws MatchError naming `record_name` if the pots never move.
double first_move(const DaqRecord& daq, const std::string& record_name);

// Estimates the offset of `log` (the instrument's poses on its own clock)
// against `daq` (a pass's scans), `kin` giving the string-pot geometry.
// Throws MatchError naming both when the log does not start at rest before
// the first move, never sees it, or does not match the record.
TimeMatch match_log(const DaqRecord& daq, const ReferenceRecord& log, const lbcb::LbcbKinematics& kin,
                    const std::string& record_name, const std::string& log_name);

// The log on the test's clock: its times + offset.
ReferenceRecord shifted(const ReferenceRecord& log, double offset_s);

}  // namespace marths::calibrate
