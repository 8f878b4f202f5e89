// A reference instrument's log (a laser tracker's or an optical CMM's export,
// e.g. the Krypton K600's): csv, one pose per row, read into SI. Pure: no DDS.
//
//   # comment lines start with '#'
//   time [s], x [mm], y [mm], z [mm], rx [deg], ry [deg], rz [deg]
//   0.000, 0.0012, -0.0004, 0.0001, 0.0003, -0.0001, 0.0000
//
// The header names the seven columns in this order; each may state its unit
// in brackets (time: s, ms; x y z: m, mm, cm, in; rx ry rz: rad, deg, mrad);
// a column without a unit is SI (s, m, rad). Rotations are the XYZ Euler
// angles of the platform, as the controller's kinematics uses them. Times
// increase strictly. Every problem is a LogError naming the file, the line
// and the column (up to 20 of them in one message), never a crash.
#pragma once

#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "common/vec6.hpp"

namespace marths::instrument {

struct LogError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct InstrumentLog {
  std::vector<double> time;  // s, the instrument's clock
  std::vector<Vec6> pose;    // m, rad
  std::string units;         // the header's units, for the log line
};

// `name` is what errors call the source (the file's path).
InstrumentLog parse_log(const std::string& text, const std::string& name);
InstrumentLog read_log(const std::filesystem::path& file);

// A log as this reader reads it, for a writer of one (marths-rig's emulated
// instrument): the header line and one row, in s, mm and deg, each ending in
// a newline; the digits are finer than any instrument's accuracy.
std::string log_header();
std::string log_row(double time, const Vec6& pose);

}  // namespace marths::instrument
