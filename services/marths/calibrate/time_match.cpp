#include "services/marths/calibrate/time_match.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <Eigen/Dense>
#include <fmt/format.h>

namespace marths::calibrate {
namespace {

// The log's first row farther than this from rest (as readings) is not at
// rest: the instrument started after the rig moved.
constexpr double kRestTolerance = 1e-3;

double departure(const Vec6& a, const Vec6& rest) {
  double d = 0.0;
  for (int i = 0; i < 6; ++i) d = std::max(d, std::abs(a[i] - rest[i]));
  return d;
}

// The first time a series leaves `rest` by more than the threshold and stays
// out for the next two samples (a single noisy sample is not a move), the
// crossing interpolated between the samples either side; NaN if never.
double first_departure(const std::vector<double>& time, const std::vector<Vec6>& v, const Vec6& rest) {
  for (std::size_t k = 1; k + 2 < v.size(); ++k) {
    if (departure(v[k], rest) <= kMoveThreshold || departure(v[k + 1], rest) <= kMoveThreshold ||
        departure(v[k + 2], rest) <= kMoveThreshold) {
      continue;
    }
    const double d0 = departure(v[k - 1], rest), d1 = departure(v[k], rest);
    const double f = d1 > d0 ? std::clamp((kMoveThreshold - d0) / (d1 - d0), 0.0, 1.0) : 1.0;
    return time[k - 1] + f * (time[k] - time[k - 1]);
  }
  return std::nan("");
}

// The DAQ's string pots in time order, rest-relative, interpolated linearly.
struct Pots {
  std::vector<double> time;
  std::vector<Vec6> ext;

  explicit Pots(const DaqRecord& daq) {
    std::vector<std::size_t> order(daq.time.size());
    std::iota(order.begin(), order.end(), std::size_t{0});
    std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return daq.time[a] < daq.time[b]; });
    for (std::size_t k : order) {
      if (!time.empty() && !(daq.time[k] > time.back())) continue;  // a repeated tick
      time.push_back(daq.time[k]);
      ext.push_back(daq.ext[k]);
    }
  }

  Vec6 at(double t) const {
    const auto hi = static_cast<std::size_t>(std::upper_bound(time.begin(), time.end(), t) - time.begin());
    if (hi == 0) return ext.front();
    if (hi == time.size()) return ext.back();
    const double f = (t - time[hi - 1]) / (time[hi] - time[hi - 1]);
    Vec6 e{};
    for (int i = 0; i < 6; ++i) e[i] = ext[hi - 1][i] + f * (ext[hi][i] - ext[hi - 1][i]);
    return e;
  }
};

// Sum of squares of the log's readings against the pots at their times +
// offset, rows [a, b): as they are (`absorb` false), or after the best
// linear map of the pots onto the readings (R = M E + c, least squares).
// The map takes up the geometry's error to first order (a bias linear in
// the pose, which would otherwise lean the estimate towards the ramps where
// it is largest); a shift in time is not linear in the pots, so it stays.
double cost(const Pots& pots, const std::vector<double>& t, const std::vector<Vec6>& readings, std::size_t a,
            std::size_t b, double offset, bool absorb = true) {
  if (!absorb) {
    double ss = 0.0;
    for (std::size_t r = a; r < b; ++r) {
      const Vec6 e = pots.at(t[r] + offset);
      for (int i = 0; i < 6; ++i) ss += (readings[r][i] - e[i]) * (readings[r][i] - e[i]);
    }
    return ss;
  }
  Eigen::Matrix<double, 7, 7> xx = Eigen::Matrix<double, 7, 7>::Zero();
  Eigen::Matrix<double, 7, 6> xy = Eigen::Matrix<double, 7, 6>::Zero();
  double yy = 0.0;
  for (std::size_t r = a; r < b; ++r) {
    const Vec6 e = pots.at(t[r] + offset);
    Eigen::Matrix<double, 7, 1> x;
    Eigen::Matrix<double, 6, 1> y;
    for (int i = 0; i < 6; ++i) {
      x(i) = e[i];
      y(i) = readings[r][i];
    }
    x(6) = 1.0;
    xx.noalias() += x * x.transpose();
    xy.noalias() += x * y.transpose();
    yy += y.squaredNorm();
  }
  const Eigen::Matrix<double, 7, 6> m = xx.ldlt().solve(xy);
  return std::max(0.0, yy - (xy.transpose() * m).trace());
}

// The offset within `around` +- `half` that minimises the cost: a grid,
// then a golden section between the best point's neighbours.
double refine(const Pots& pots, const std::vector<double>& t, const std::vector<Vec6>& readings, std::size_t a,
              std::size_t b, double around, double half) {
  constexpr int kSteps = 400;
  const double h = 2.0 * half / kSteps;
  double best = around - half, best_cost = -1.0;
  for (int k = 0; k <= kSteps; ++k) {
    const double o = around - half + k * h;
    const double c = cost(pots, t, readings, a, b, o);
    if (best_cost < 0.0 || c < best_cost) {
      best_cost = c;
      best = o;
    }
  }
  const double g = (std::sqrt(5.0) - 1.0) / 2.0;
  double lo = best - h, hi = best + h;
  double x1 = hi - g * (hi - lo), x2 = lo + g * (hi - lo);
  double c1 = cost(pots, t, readings, a, b, x1), c2 = cost(pots, t, readings, a, b, x2);
  while (hi - lo > 1e-7) {
    if (c1 < c2) {
      hi = x2;
      x2 = x1;
      c2 = c1;
      x1 = hi - g * (hi - lo);
      c1 = cost(pots, t, readings, a, b, x1);
    } else {
      lo = x1;
      x1 = x2;
      c1 = c2;
      x2 = lo + g * (hi - lo);
      c2 = cost(pots, t, readings, a, b, x2);
    }
  }
  return 0.5 * (lo + hi);
}

}  // namespace

double first_move(const DaqRecord& daq, const std::string& record_name) {
  const Pots pots(daq);
  if (pots.time.size() < 4) throw MatchError(fmt::format("{}: {} DAQ scans: no pass recorded", record_name, pots.time.size()));
  const double t = first_departure(pots.time, pots.ext, pots.ext.front());
  if (std::isnan(t)) {
    throw MatchError(fmt::format("{}: the string pots never leave rest by {:g} mm: the rig did not move in this record",
                                 record_name, kMoveThreshold * 1e3));
  }
  return t;
}

TimeMatch match_log(const DaqRecord& daq, const ReferenceRecord& log, const lbcb::LbcbKinematics& kin,
                    const std::string& record_name, const std::string& log_name) {
  TimeMatch m;
  const Pots pots(daq);
  m.first_move_s = first_move(daq, record_name);
  if (log.time.size() < 4) throw MatchError(fmt::format("{}: {} rows: too few to place in time", log_name, log.time.size()));
  // The log's poses as the pots would read them; the pots' rest subtracted
  // from both (a reading's constant offset is not a time).
  std::vector<Vec6> readings(log.time.size());
  for (std::size_t r = 0; r < log.time.size(); ++r) kin.sensor_inverse(log.pose[r], readings[r]);
  const Vec6 pots_rest = pots.ext.front();
  if (const double d = departure(readings.front(), pots_rest); d > kRestTolerance) {
    throw MatchError(fmt::format("{}: its first row (time {:.6g} s) is {:.3g} mm from the rest the record {} starts "
                                 "at: the instrument must log from before the rig's first move",
                                 log_name, log.time.front(), d * 1e3, record_name));
  }
  const Vec6 log_rest = readings.front();
  m.log_first_move_s = first_departure(log.time, readings, log_rest);
  if (std::isnan(m.log_first_move_s)) {
    throw MatchError(fmt::format("{}: its poses never leave rest by {:g} mm (as string-pot readings): it did not see the "
                                 "rig move",
                                 log_name, kMoveThreshold * 1e3));
  }
  m.coarse_offset_s = m.first_move_s - m.log_first_move_s;
  for (Vec6& v : readings)
    for (int i = 0; i < 6; ++i) v[i] += pots_rest[i] - log_rest[i];

  // Refinement over the rows that stay within the record for every offset
  // searched: a few row intervals either side of the first move's estimate.
  const double spacing = (log.time.back() - log.time.front()) / static_cast<double>(log.time.size() - 1);
  const double half = std::max(0.05, 3.0 * spacing);
  std::size_t a = 0, b = log.time.size();
  while (a < b && log.time[a] + m.coarse_offset_s - half < pots.time.front()) ++a;
  while (b > a && log.time[b - 1] + m.coarse_offset_s + half > pots.time.back()) --b;
  if (b - a < 50) {
    throw MatchError(fmt::format("{}: only {} of its rows fall within the record {} (the test's {:.6g} to {:.6g} s) at "
                                 "the first move's offset {:.6g} s: it is not this pass's log",
                                 log_name, b - a, record_name, pots.time.front(), pots.time.back(), m.coarse_offset_s));
  }
  m.rows = b - a;
  m.offset_s = refine(pots, log.time, readings, a, b, m.coarse_offset_s, half);
  const std::size_t mid = a + (b - a) / 2;
  m.halves_s[0] = refine(pots, log.time, readings, a, mid, m.offset_s, half);
  m.halves_s[1] = refine(pots, log.time, readings, mid, b, m.offset_s, half);
  const double ss = cost(pots, log.time, readings, a, b, m.offset_s);
  // The mismatch as the readings are: a log of other poses is far from the
  // pots whatever linear map there is.
  m.rms_residual =
      std::sqrt(cost(pots, log.time, readings, a, b, m.offset_s, false) / (6.0 * static_cast<double>(m.rows)));
  // Standard error: residual variance over the readings' speed squared.
  const double dt = (pots.time.back() - pots.time.front()) / static_cast<double>(pots.time.size() - 1);
  double speed2 = 0.0;
  for (std::size_t r = a; r < b; ++r) {
    const Vec6 e1 = pots.at(log.time[r] + m.offset_s + dt), e0 = pots.at(log.time[r] + m.offset_s - dt);
    for (int i = 0; i < 6; ++i) speed2 += std::pow((e1[i] - e0[i]) / (2.0 * dt), 2);
  }
  m.sigma_s = speed2 > 0.0 ? std::sqrt(ss / (6.0 * static_cast<double>(m.rows) - 43.0) / speed2) : INFINITY;
  // The record tells time in scans: half a scan is as well as the offset
  // can be known whatever the fit says (the geometry's error beyond first
  // order also leans the estimate by a fraction of a scan).
  m.known_to_s = std::max({std::abs(m.halves_s[0] - m.offset_s), std::abs(m.halves_s[1] - m.offset_s), 3.0 * m.sigma_s,
                           0.5 * dt});
  if (m.rms_residual > kMatchRmsLimit) {
    throw MatchError(fmt::format("{}: its poses, as string-pot readings, differ from the record {} by {:.3g} mm RMS at "
                                 "the best offset {:.6g} s (over {} rows; more than {:g} mm): it is not this pass's log",
                                 log_name, record_name, m.rms_residual * 1e3, m.offset_s, m.rows, kMatchRmsLimit * 1e3));
  }
  return m;
}

ReferenceRecord shifted(const ReferenceRecord& log, double offset_s) {
  ReferenceRecord r = log;
  for (double& t : r.time) t += offset_s;
  return r;
}

}  // namespace marths::calibrate
