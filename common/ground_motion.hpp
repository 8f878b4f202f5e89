// Ground-motion records: PEER AT2 (both header variants) and two-column csv.
#pragma once

#include <filesystem>
#include <istream>
#include <stdexcept>
#include <string>
#include <vector>

namespace marths {

// Thrown for any unreadable record; the message names the file, the line and
// the offending text, e.g. "I-ELC180.AT2:4: cannot read NPTS/DT from '...'".
struct GroundMotionError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// A uniformly sampled acceleration record in m/s^2 (already scaled).
struct GroundMotion {
  double dt = 0.0;               // sample interval, s
  std::vector<double> accel;     // m/s^2, accel[i] at t = i*dt
  std::string source;            // file name, for messages and the summary

  double duration() const { return accel.empty() ? 0.0 : dt * static_cast<double>(accel.size() - 1); }
  // Linear interpolation; 0 before the start and after the end of the record.
  double at(double t) const noexcept;
};

inline constexpr double kStandardGravity = 9.80665;  // m/s^2 per g

// Reads a record, choosing the format by content: PEER AT2 (NGA-West2
// "NPTS=   5372, DT=   .0100 SEC" or the older "4000    0.0100    NPTS, DT")
// or csv with a header row "time,acc (g)" and columns t, a. Units come from
// the file (G, CM/S/S or CM/S^2, M/S/S or M/S^2) and the result is multiplied by
// `scale`. Throws GroundMotionError for a missing file, missing or malformed
// header, non-numeric value, truncated data (fewer values than NPTS), extra
// values, non-finite values, non-uniform csv time steps, or non-positive DT.
GroundMotion load_ground_motion(const std::filesystem::path& file, double scale = 1.0);

// The same parsers on a stream; `name` is used in messages.
GroundMotion parse_at2(std::istream& in, const std::string& name, double scale = 1.0);
GroundMotion parse_csv(std::istream& in, const std::string& name, double scale = 1.0);

}  // namespace marths
