#include "common/lbcb_geometry.hpp"

#include <charconv>
#include <cmath>
#include <fstream>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>
#include <system_error>
#include <vector>

namespace marths::lbcb {
namespace {

// Pins closer than this cannot define an actuator axis (the stroke
// derivative is undefined); 1 mm is far below any real rig's actuator length.
constexpr double kMinPinDistance = 1e-3;

std::string number(double v) {
  char buf[64];
  const auto res = std::to_chars(buf, buf + sizeof buf, v);
  if (res.ec != std::errc{}) return "?";
  return std::string(buf, res.ptr);
}

std::string where(const std::string& path, int line) {
  return path + ":" + std::to_string(line);
}

std::vector<std::string_view> split(std::string_view s) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && (s[i] == ' ' || s[i] == '\t' || s[i] == ',')) ++i;
    const std::size_t start = i;
    while (i < s.size() && s[i] != ' ' && s[i] != '\t' && s[i] != ',') ++i;
    if (i > start) out.push_back(s.substr(start, i - start));
  }
  return out;
}

bool blank_or_comment(std::string_view s) {
  for (char c : s) {
    if (c == '#') return true;
    if (c != ' ' && c != '\t') return false;
  }
  return true;
}

}  // namespace

void Geometry::validate(std::string_view what) const {
  for (int i = 0; i < kLegs; ++i) {
    for (int k = 0; k < 3; ++k) {
      for (const auto* pins : {&fixed, &platform}) {
        const double v = (*pins)[i](k);
        if (!std::isfinite(v)) {
          throw std::invalid_argument(std::string(what) + "." +
                                      (pins == &fixed ? "fixed" : "platform") + "[" +
                                      std::string(kLegNames[i]) + "][" + std::to_string(k) +
                                      "] = " + number(v) + ": must be finite");
        }
      }
    }
    const double d = rest_length(i);
    if (!(d >= kMinPinDistance)) {
      throw std::invalid_argument(std::string(what) + "[" + std::string(kLegNames[i]) +
                                  "]: pin-to-pin distance = " + number(d) +
                                  " m: the pins coincide (must be >= " + number(kMinPinDistance) +
                                  " m)");
    }
  }
}

Geometry Geometry::with_pin_errors(double sigma_m, std::uint64_t seed) const {
  if (!std::isfinite(sigma_m) || sigma_m < 0.0) {
    throw std::invalid_argument("pin error sigma_m = " + number(sigma_m) +
                                ": must be finite and >= 0");
  }
  Geometry out = *this;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  for (int i = 0; i < kLegs; ++i) {
    for (int k = 0; k < 3; ++k) out.fixed[i](k) += sigma_m * normal(rng);
    for (int k = 0; k < 3; ++k) out.platform[i](k) += sigma_m * normal(rng);
  }
  out.validate("perturbed geometry");
  return out;
}

Geometry load_pin_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open LBCB pin file");
  Geometry g;
  std::array<int, kLegs> row_line{};
  int rows = 0;
  int line_no = 0;
  std::string line;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (blank_or_comment(line)) continue;
    if (rows == kLegs) {
      throw std::runtime_error(where(path, line_no) + ": extra row '" + line + "': expected " +
                               std::to_string(kLegs) + " rows (X1 X2 Y1 Z1 Z2 Z3)");
    }
    const auto tokens = split(line);
    if (tokens.size() != 6) {
      throw std::runtime_error(where(path, line_no) + ": row " + std::string(kLegNames[rows]) +
                               " has " + std::to_string(tokens.size()) +
                               " columns, expected 6 (fixed x y z, platform x y z) in '" + line +
                               "'");
    }
    for (int k = 0; k < 6; ++k) {
      const std::string_view tok = tokens[k];
      double v = 0.0;
      const auto res = std::from_chars(tok.data(), tok.data() + tok.size(), v);
      if (res.ec != std::errc{} || res.ptr != tok.data() + tok.size() || !std::isfinite(v)) {
        throw std::runtime_error(where(path, line_no) + ": row " + std::string(kLegNames[rows]) +
                                 " column " + std::to_string(k + 1) + ": '" + std::string(tok) +
                                 "' is not a finite number");
      }
      (k < 3 ? g.fixed : g.platform)[rows](k % 3) = v * kInch;
    }
    row_line[rows] = line_no;
    ++rows;
  }
  if (rows != kLegs) {
    throw std::runtime_error(path + ":" + std::to_string(line_no) + ": " + std::to_string(rows) +
                             " rows, expected " + std::to_string(kLegs) +
                             " (X1 X2 Y1 Z1 Z2 Z3)");
  }
  for (int i = 0; i < kLegs; ++i) {
    const double d = g.rest_length(i);
    if (!(d >= kMinPinDistance)) {
      throw std::runtime_error(where(path, row_line[i]) + ": row " + std::string(kLegNames[i]) +
                               ": fixed and platform pins coincide (distance " +
                               number(d / kInch) + " in)");
    }
  }
  return g;
}

Geometry string_pots_along_axes(const Geometry& actuators, double offset_m) {
  if (!std::isfinite(offset_m) || !(offset_m > 0.0)) {
    throw std::invalid_argument("string pot offset_m = " + number(offset_m) + ": must be > 0");
  }
  constexpr std::array<int, kLegs> kAxis = {0, 0, 1, 2, 2, 2};
  Geometry pots;
  for (int i = 0; i < kLegs; ++i) {
    const int a = kAxis[i];
    // Anchor on the fixed-pin side so that a pot extends when its actuator
    // does: stroke and pot reading then have the same sign.
    const double side = actuators.fixed[i](a) < actuators.platform[i](a) ? -1.0 : 1.0;
    pots.platform[i] = actuators.platform[i];
    pots.fixed[i] = actuators.platform[i];
    pots.fixed[i](a) += side * offset_m;
  }
  pots.validate("string pot geometry");
  return pots;
}

Capacity small_lbcb_capacity() noexcept {
  constexpr double mm = 1e-3;
  constexpr double deg = std::numbers::pi / 180.0;
  Capacity c;
  c.pose = {50.8 * mm, 25.4 * mm, 25.4 * mm, 16.0 * deg, 12.0 * deg, 12.0 * deg};
  c.wrench = {8.9e3, 4.5e3, 12.3e3, 1.13e3, 2.03e3, 1.13e3};
  c.stroke = {50.8 * mm, 50.8 * mm, 25.4 * mm, 25.4 * mm, 25.4 * mm, 25.4 * mm};
  return c;
}

}  // namespace marths::lbcb
