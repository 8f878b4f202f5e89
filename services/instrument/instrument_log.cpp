#include "services/instrument/instrument_log.hpp"

#include <charconv>
#include <cmath>
#include <fstream>
#include <sstream>

#include <fmt/format.h>

namespace marths::instrument {
namespace {

constexpr const char* kColumns[7] = {"time", "x", "y", "z", "rx", "ry", "rz"};
constexpr std::size_t kMaxErrors = 20;

std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t\r");
  if (a == std::string::npos) return {};
  const auto b = s.find_last_not_of(" \t\r");
  return s.substr(a, b - a + 1);
}

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  std::string cell;
  std::stringstream ss(line);
  while (std::getline(ss, cell, ',')) out.push_back(trim(cell));
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

// The factor to SI of a column's unit, or 0 if the unit is not one of its kind's.
double unit_factor(int column, const std::string& unit) {
  if (unit.empty()) return 1.0;
  if (column == 0) {
    if (unit == "s") return 1.0;
    if (unit == "ms") return 1e-3;
  } else if (column <= 3) {
    if (unit == "m") return 1.0;
    if (unit == "mm") return 1e-3;
    if (unit == "cm") return 1e-2;
    if (unit == "in") return 0.0254;
  } else {
    if (unit == "rad") return 1.0;
    if (unit == "mrad") return 1e-3;
    if (unit == "deg") return M_PI / 180.0;
  }
  return 0.0;
}

}  // namespace

InstrumentLog parse_log(const std::string& text, const std::string& name) {
  InstrumentLog log;
  std::vector<std::string> errors;
  std::size_t problems = 0;
  auto error = [&](int line, int column, const std::string& what) {
    ++problems;
    if (errors.size() < kMaxErrors) {
      errors.push_back(column > 0 ? fmt::format("{}:{}: column {} ({}): {}", name, line, column, kColumns[column - 1], what)
                                  : fmt::format("{}:{}: {}", name, line, what));
    } else if (errors.size() == kMaxErrors) {
      errors.emplace_back("... (more)");
    }
  };
  std::istringstream in(text);
  std::string line;
  int n = 0;
  double factor[7] = {1, 1, 1, 1, 1, 1, 1};
  bool header = false;
  std::vector<std::string> units;
  while (std::getline(in, line)) {
    ++n;
    const std::string t = trim(line);
    if (t.empty() || t[0] == '#') continue;
    const std::vector<std::string> cells = split(t);
    if (!header) {
      header = true;
      if (cells.size() != 7) {
        error(n, 0, fmt::format("the header has {} columns; expected 7: time, x, y, z, rx, ry, rz", cells.size()));
        break;
      }
      for (int c = 0; c < 7; ++c) {
        std::string col = cells[c], unit;
        const auto open = col.find_first_of("[(");
        if (open != std::string::npos) {
          const char close = col[open] == '[' ? ']' : ')';
          const auto end = col.find(close, open);
          if (end == std::string::npos || trim(col.substr(end + 1)) != "") {
            error(n, c + 1, fmt::format("'{}': a unit is written in brackets after the name, e.g. 'x [mm]'", col));
            continue;
          }
          unit = trim(col.substr(open + 1, end - open - 1));
          col = trim(col.substr(0, open));
        }
        if (col != kColumns[c]) error(n, c + 1, fmt::format("is named '{}', expected '{}'", col, kColumns[c]));
        factor[c] = unit_factor(c, unit);
        if (factor[c] == 0.0) {
          error(n, c + 1,
                fmt::format("unit '{}' is not one of {}", unit,
                            c == 0 ? "s, ms" : (c <= 3 ? "m, mm, cm, in" : "rad, mrad, deg")));
        }
        units.push_back(fmt::format("{} [{}]", kColumns[c], unit.empty() ? (c == 0 ? "s" : (c <= 3 ? "m" : "rad")) : unit));
      }
      if (!errors.empty()) break;
      continue;
    }
    if (cells.size() != 7) {
      error(n, 0, fmt::format("{} columns, expected 7 (time, x, y, z, rx, ry, rz)", cells.size()));
      continue;
    }
    double v[7];
    bool ok = true;
    for (int c = 0; c < 7; ++c) {
      const std::string& s = cells[c];
      const char* b = s.data();
      const char* e = s.data() + s.size();
      if (b != e && *b == '+') ++b;
      const auto r = std::from_chars(b, e, v[c]);
      if (s.empty() || r.ec != std::errc() || r.ptr != e) {
        error(n, c + 1, fmt::format("'{}' is not a number", s));
        ok = false;
      } else if (!std::isfinite(v[c])) {
        error(n, c + 1, fmt::format("'{}' is not finite", s));
        ok = false;
      } else {
        v[c] *= factor[c];
      }
    }
    if (!ok) continue;
    if (!log.time.empty() && !(v[0] > log.time.back())) {
      error(n, 1, fmt::format("time {:.9g} s does not increase (the previous row's is {:.9g} s)", v[0], log.time.back()));
      continue;
    }
    log.time.push_back(v[0]);
    log.pose.push_back(Vec6{v[1], v[2], v[3], v[4], v[5], v[6]});
  }
  if (!header && errors.empty()) error(n, 0, "no header (time, x, y, z, rx, ry, rz) and no rows");
  if (errors.empty() && log.time.empty()) error(n, 0, "no rows after the header");
  if (!errors.empty()) {
    std::string msg = fmt::format("instrument log {}: {} problem(s):", name, problems);
    for (const std::string& e : errors) msg += "\n  " + e;
    throw LogError(msg);
  }
  for (std::size_t c = 0; c < units.size(); ++c) log.units += (c ? ", " : "") + units[c];
  return log;
}

InstrumentLog read_log(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw LogError(fmt::format("instrument log {}: cannot read it", file.string()));
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_log(ss.str(), file.string());
}

std::string log_header() { return "time [s], x [mm], y [mm], z [mm], rx [deg], ry [deg], rz [deg]\n"; }

std::string log_row(double time, const Vec6& pose) {
  constexpr double deg = 180.0 / M_PI;
  return fmt::format("{:.9f}, {:.6f}, {:.6f}, {:.6f}, {:.7f}, {:.7f}, {:.7f}\n", time, pose[0] * 1e3, pose[1] * 1e3,
                     pose[2] * 1e3, pose[3] * deg, pose[4] * deg, pose[5] * deg);
}

}  // namespace marths::instrument
