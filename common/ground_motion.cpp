#include "common/ground_motion.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <fstream>
#include <iterator>
#include <optional>
#include <sstream>
#include <string_view>
#include <system_error>
#include <utility>

namespace marths {

double GroundMotion::at(double t) const noexcept {
  const std::size_t n = accel.size();
  // `!(t >= 0)` also sends NaN to the quiet branch instead of into the index math.
  if (n == 0 || !(dt > 0.0) || !(t >= 0.0) || t > duration()) return 0.0;
  const double pos = t / dt;
  const auto i = static_cast<std::size_t>(pos);
  // t == duration() can land a rounding error past the last interval.
  if (i >= n - 1) return accel.back();
  const double frac = pos - static_cast<double>(i);
  return accel[i] + frac * (accel[i + 1] - accel[i]);
}

namespace {

constexpr std::string_view kWhitespace = " \t\r\n\f\v";

[[noreturn]] void fail(const std::string& name, std::size_t line, const std::string& what) {
  std::ostringstream msg;
  msg << name;
  if (line > 0) msg << ':' << line;
  msg << ": " << what;
  throw GroundMotionError(msg.str());
}

std::string_view trim(std::string_view s) {
  const auto b = s.find_first_not_of(kWhitespace);
  if (b == std::string_view::npos) return {};
  const auto e = s.find_last_not_of(kWhitespace);
  return s.substr(b, e - b + 1);
}

// Messages quote whole lines; a binary file mistaken for a record must not
// produce a megabyte-long exception text.
std::string quote(std::string_view s) {
  constexpr std::size_t kMax = 80;
  s = trim(s);
  std::string q = "'";
  if (s.size() > kMax) {
    q.append(s.substr(0, kMax));
    q.append("...");
  } else {
    q.append(s);
  }
  q.push_back('\'');
  return q;
}

std::string upper(std::string_view s) {
  std::string u(s);
  for (char& c : u) {
    if (c >= 'a' && c <= 'z') c = static_cast<char>(c - 'a' + 'A');
  }
  return u;
}

bool is_alnum(char c) {
  return (c >= '0' && c <= '9') || (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z');
}

// Spreadsheet exports often prepend a UTF-8 byte-order mark to the first line.
void strip_bom(std::string& line) {
  if (line.size() >= 3 && line.compare(0, 3, "\xEF\xBB\xBF") == 0) line.erase(0, 3);
}

enum class NumberStatus { ok, not_a_number, out_of_range };

// from_chars rather than strtod: locale independent and it reports how much
// it consumed, so "1.5x" is rejected instead of silently read as 1.5. It does
// accept "nan"/"inf", which callers reject separately to give a clearer message.
NumberStatus to_double(std::string_view tok, double& out) {
  // from_chars rejects a leading '+', which Fortran-written files may carry.
  if (tok.size() > 1 && tok.front() == '+' && tok[1] != '-' && tok[1] != '+') tok.remove_prefix(1);
  if (tok.empty()) return NumberStatus::not_a_number;
  const char* end = tok.data() + tok.size();
  const auto [ptr, ec] = std::from_chars(tok.data(), end, out);
  if (ec == std::errc::result_out_of_range) return NumberStatus::out_of_range;
  if (ec != std::errc{} || ptr != end) return NumberStatus::not_a_number;
  return NumberStatus::ok;
}

// Parses one data value and converts it to m/s^2; every rejection names the
// token, so a user can find it in the file.
double read_value(std::string_view tok, double factor, const std::string& name, std::size_t line,
                  const char* what) {
  double v = 0.0;
  switch (to_double(tok, v)) {
    case NumberStatus::not_a_number:
      fail(name, line, std::string("non-numeric ") + what + " " + quote(tok));
    case NumberStatus::out_of_range:
      fail(name, line, std::string(what) + " out of range " + quote(tok));
    case NumberStatus::ok:
      break;
  }
  if (!std::isfinite(v)) fail(name, line, std::string("non-finite ") + what + " " + quote(tok));
  const double si = v * factor;
  if (!std::isfinite(si)) {
    fail(name, line, std::string(what) + " " + quote(tok) + " overflows after unit conversion and scaling");
  }
  return si;
}

// Maps a unit spelling to its factor to m/s^2; nullopt for anything that is
// not an acceleration (a velocity file's "CM/S" must not be read as one).
std::optional<double> unit_factor(std::string_view unit) {
  const std::string u = upper(trim(unit));
  if (u == "G") return kStandardGravity;
  for (const char* s : {"CM/S/S", "CM/S^2", "CM/S2", "CM/S**2", "CM/SEC/SEC", "CM/SEC^2", "CM/SEC2", "CM/SEC**2",
                        "GAL"}) {
    if (u == s) return 0.01;
  }
  for (const char* s : {"M/S/S", "M/S^2", "M/S2", "M/S**2", "M/SEC/SEC", "M/SEC^2", "M/SEC2", "M/SEC**2"}) {
    if (u == s) return 1.0;
  }
  return std::nullopt;
}

double checked_scale(double scale, const std::string& name) {
  if (!std::isfinite(scale)) {
    std::ostringstream msg;
    msg << "scale must be finite, got " << scale;
    fail(name, 0, msg.str());
  }
  return scale;
}

bool first_token_is_number(std::string_view line) {
  line = trim(line);
  const auto end = line.find_first_of(std::string_view(" \t,"));
  double v = 0.0;
  return to_double(line.substr(0, end), v) != NumberStatus::not_a_number;
}

// Finds KEY followed by optional blanks and '=' as a whole word; returns the
// position just after '=' or npos.
std::size_t find_key(std::string_view u, std::string_view key) {
  for (std::size_t p = u.find(key); p != std::string_view::npos; p = u.find(key, p + 1)) {
    if (p > 0 && is_alnum(u[p - 1])) continue;
    std::size_t q = p + key.size();
    while (q < u.size() && (u[q] == ' ' || u[q] == '\t')) ++q;
    if (q < u.size() && u[q] == '=') return q + 1;
  }
  return std::string_view::npos;
}

// The value after "KEY=", up to the next blank or comma ("5372," / ".0100 SEC").
std::string_view value_after(std::string_view u, std::size_t pos) {
  std::string_view rest = u.substr(pos);
  const auto b = rest.find_first_not_of(" \t");
  if (b == std::string_view::npos) return {};
  rest.remove_prefix(b);
  return rest.substr(0, rest.find_first_of(std::string_view(" \t,\r")));
}

struct NptsDt {
  std::string_view npts;
  std::string_view dt;
};

// NGA-West2 writes "NPTS=   5372, DT=   .0100 SEC,"; the older database wrote
// "4000    0.0100    NPTS, DT". Both must name NPTS so a data line that
// happens to sit on line 4 is never mistaken for a header.
std::optional<NptsDt> split_npts_dt(std::string_view u) {
  if (u.find("NPTS") == std::string_view::npos) return std::nullopt;
  const auto np = find_key(u, "NPTS");
  const auto dp = find_key(u, "DT");
  if (np != std::string_view::npos || dp != std::string_view::npos) {
    if (np == std::string_view::npos || dp == std::string_view::npos) return std::nullopt;
    return NptsDt{value_after(u, np), value_after(u, dp)};
  }
  std::vector<std::string_view> toks;
  for (std::size_t p = 0; p < u.size();) {
    const auto b = u.find_first_not_of(std::string_view(" \t\r,"), p);
    if (b == std::string_view::npos) break;
    const auto e = u.find_first_of(std::string_view(" \t\r,"), b);
    toks.push_back(u.substr(b, e == std::string_view::npos ? std::string_view::npos : e - b));
    p = e == std::string_view::npos ? u.size() : e;
  }
  if (toks.size() < 3 || toks[2] != "NPTS") return std::nullopt;
  return NptsDt{toks[0], toks[1]};
}

// upper() keeps positions, so a view into the upper-cased copy maps onto the
// same characters of the original line.
std::string_view same_span(std::string_view in_upper, std::string_view upper_line, std::string_view original) {
  if (in_upper.empty()) return {};
  return original.substr(static_cast<std::size_t>(in_upper.data() - upper_line.data()), in_upper.size());
}

// Large enough for any real record, small enough that a corrupt NPTS cannot
// make reserve() throw bad_alloc before the data prove it wrong.
constexpr long long kMaxReserve = 1 << 22;

}  // namespace

GroundMotion parse_at2(std::istream& in, const std::string& name, double scale) {
  const double factor_scale = checked_scale(scale, name);

  std::vector<std::string> header;
  for (std::string line; header.size() < 4 && std::getline(in, line);) {
    if (header.empty()) strip_bom(line);
    header.push_back(std::move(line));
  }
  if (header.empty()) fail(name, 1, "missing header: the input is empty");
  if (first_token_is_number(header[0])) {
    fail(name, 1, "missing header: expected 4 header lines (title, event, units, NPTS/DT) but line 1 is data " +
                      quote(header[0]));
  }
  if (header.size() < 4) {
    fail(name, header.size() + 1,
         "header too short: expected 4 header lines, found " + std::to_string(header.size()));
  }

  // Line 3, e.g. "ACCELERATION TIME SERIES IN UNITS OF G".
  const std::string units_line = upper(header[2]);
  const auto of = units_line.find("UNITS OF");
  if (of == std::string::npos) fail(name, 3, "unknown units: no 'UNITS OF ...' in " + quote(header[2]));
  std::string_view unit = trim(std::string_view(units_line).substr(of + 8));
  unit = unit.substr(0, unit.find_first_of(kWhitespace));
  while (!unit.empty() && (unit.back() == ',' || unit.back() == '.' || unit.back() == ';')) unit.remove_suffix(1);
  unit = same_span(unit, units_line, header[2]);
  const auto unit_f = unit_factor(unit);
  if (!unit_f) fail(name, 3, "unknown units " + quote(unit) + " in " + quote(header[2]));

  const std::string nd_line = upper(header[3]);
  auto nd = split_npts_dt(nd_line);
  if (!nd) fail(name, 4, "cannot read NPTS/DT from " + quote(header[3]));
  // Keywords are matched case-blind, but messages must quote what the file says.
  nd->npts = same_span(nd->npts, nd_line, header[3]);
  nd->dt = same_span(nd->dt, nd_line, header[3]);
  long long npts = 0;
  {
    const char* end = nd->npts.data() + nd->npts.size();
    const auto [ptr, ec] = std::from_chars(nd->npts.data(), end, npts);
    if (ec != std::errc{} || ptr != end || nd->npts.empty()) {
      fail(name, 4, "cannot read NPTS " + quote(nd->npts) + " from " + quote(header[3]));
    }
  }
  double dt = 0.0;
  if (to_double(nd->dt, dt) != NumberStatus::ok) {
    fail(name, 4, "cannot read DT " + quote(nd->dt) + " from " + quote(header[3]));
  }
  if (npts <= 0) fail(name, 4, "NPTS must be positive, got " + std::to_string(npts) + " in " + quote(header[3]));
  if (!std::isfinite(dt) || dt <= 0.0) {
    fail(name, 4, "DT must be positive and finite, got " + quote(nd->dt) + " in " + quote(header[3]));
  }

  GroundMotion gm;
  gm.dt = dt;
  gm.source = name;
  gm.accel.reserve(static_cast<std::size_t>(std::min(npts, kMaxReserve)));
  const double factor = *unit_f * factor_scale;
  const auto expected = static_cast<std::size_t>(npts);

  std::size_t lineno = 4;
  for (std::string line; std::getline(in, line);) {
    ++lineno;
    const std::string_view sv(line);
    for (std::size_t p = 0; p < sv.size();) {
      const auto b = sv.find_first_not_of(kWhitespace, p);
      if (b == std::string_view::npos) break;
      const auto e = sv.find_first_of(kWhitespace, b);
      const std::string_view tok = sv.substr(b, e == std::string_view::npos ? std::string_view::npos : e - b);
      p = e == std::string_view::npos ? sv.size() : e;
      if (gm.accel.size() == expected) {
        fail(name, lineno, "extra value " + quote(tok) + " beyond NPTS=" + std::to_string(npts));
      }
      gm.accel.push_back(read_value(tok, factor, name, lineno, "value"));
    }
  }
  if (in.bad()) fail(name, lineno, "read error");
  if (gm.accel.size() < expected) {
    fail(name, lineno,
         "truncated: expected " + std::to_string(npts) + " values, found " + std::to_string(gm.accel.size()));
  }
  return gm;
}

GroundMotion parse_csv(std::istream& in, const std::string& name, double scale) {
  const double factor_scale = checked_scale(scale, name);

  std::string header;
  if (!std::getline(in, header)) fail(name, 1, "missing header row: the input is empty");
  strip_bom(header);

  const auto split = [](std::string_view row) {
    std::vector<std::string_view> cols;
    for (std::size_t p = 0;;) {
      const auto c = row.find(',', p);
      cols.push_back(trim(row.substr(p, c == std::string_view::npos ? std::string_view::npos : c - p)));
      if (c == std::string_view::npos) break;
      p = c + 1;
    }
    return cols;
  };

  const auto hcols = split(header);
  if (hcols.size() != 2) {
    fail(name, 1, "expected 2 columns (time, acceleration), found " + std::to_string(hcols.size()) + " in header " +
                      quote(header));
  }
  if (first_token_is_number(header)) {
    fail(name, 1, "missing header row: expected e.g. 'time,acc (g)' but line 1 is data " + quote(header));
  }
  // The unit lives in the acceleration column name, e.g. "acc (g)".
  const std::string_view acc_col = hcols[1];
  const auto open = acc_col.find('(');
  const auto close = acc_col.find(')', open == std::string_view::npos ? 0 : open);
  if (open == std::string_view::npos || close == std::string_view::npos) {
    fail(name, 1, "unknown units: no '(unit)' in header column " + quote(acc_col));
  }
  const std::string_view unit = acc_col.substr(open + 1, close - open - 1);
  const auto unit_f = unit_factor(unit);
  if (!unit_f) fail(name, 1, "unknown units " + quote(unit) + " in header " + quote(header));
  const double factor = *unit_f * factor_scale;

  GroundMotion gm;
  gm.source = name;
  double t0 = 0.0;
  double t_prev = 0.0;
  double step = 0.0;
  std::size_t lineno = 1;
  for (std::string line; std::getline(in, line);) {
    ++lineno;
    if (trim(line).empty()) continue;
    const auto cols = split(line);
    if (cols.size() != 2) {
      fail(name, lineno, "expected 2 columns (time, acceleration), found " + std::to_string(cols.size()) + " in " +
                             quote(line));
    }
    const double t = read_value(cols[0], 1.0, name, lineno, "time");
    const double a = read_value(cols[1], factor, name, lineno, "value");
    const std::size_t k = gm.accel.size();
    if (k == 0) {
      t0 = t;
    } else if (k == 1) {
      step = t - t_prev;
      if (!(step > 0.0)) fail(name, lineno, "time does not increase in row " + quote(line));
      // Two finite times can still be further apart than a double holds.
      if (!std::isfinite(step)) fail(name, lineno, "time step overflows in row " + quote(line));
    } else {
      // 1% of a step: far above the rounding of printed times, far below a
      // dropped or duplicated row, which is what this check is for.
      if (std::abs((t - t_prev) - step) > 0.01 * step) {
        std::ostringstream msg;
        msg << "non-uniform time step in row " << quote(line) << ": step " << (t - t_prev) << " s, expected "
            << step << " s";
        fail(name, lineno, msg.str());
      }
    }
    t_prev = t;
    gm.accel.push_back(a);
  }
  if (in.bad()) fail(name, lineno, "read error");
  if (gm.accel.size() < 2) {
    fail(name, lineno, "need at least 2 data rows to know the time step, found " + std::to_string(gm.accel.size()));
  }
  // The record is taken to start at its first row. The step comes from the
  // whole span so that rounding of the first two printed times is averaged out.
  gm.dt = (t_prev - t0) / static_cast<double>(gm.accel.size() - 1);
  if (!std::isfinite(gm.dt) || !(gm.dt > 0.0)) {
    std::ostringstream msg;
    msg << "the time span " << t0 << " .. " << t_prev << " s gives no finite, positive time step";
    fail(name, lineno, msg.str());
  }
  return gm;
}

GroundMotion load_ground_motion(const std::filesystem::path& file, double scale) {
  const std::string name = file.string();
  std::error_code ec;
  if (std::filesystem::is_directory(file, ec)) fail(name, 0, "cannot open: is a directory");
  std::ifstream f(file, std::ios::binary);
  if (!f) {
    const bool exists = std::filesystem::exists(file, ec);
    fail(name, 0, exists ? "cannot open: permission denied or unreadable" : "cannot open: no such file");
  }
  // Records are at most a few MB; reading once lets the format be sniffed
  // from the content without relying on seekg on every kind of stream.
  const std::string content((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  if (f.bad()) fail(name, 0, "read error");
  if (trim(content).empty()) fail(name, 1, "empty file");

  std::istringstream peek(content);
  std::vector<std::string> first;
  for (std::string line; first.size() < 4 && std::getline(peek, line);) first.push_back(std::move(line));
  strip_bom(first[0]);

  const std::string_view l1 = trim(first[0]);
  const bool peer = upper(l1.substr(0, 4)) == "PEER";
  const bool npts_on_4 = first.size() >= 4 && upper(first[3]).find("NPTS") != std::string::npos;

  std::istringstream in(content);
  if (peer || npts_on_4) return parse_at2(in, name, scale);
  if (first[0].find(',') != std::string::npos) return parse_csv(in, name, scale);
  fail(name, 1, "unrecognized format: expected a PEER AT2 record (line 1 'PEER ...' or NPTS on line 4) or a csv "
                "with a header row, found " + quote(first[0]));
}

}  // namespace marths
