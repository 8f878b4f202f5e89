// The dashboard's history of a test: the Targets waiting for their
// Restoring and the decimated plot points of the last kMaxWindowS, in
// storage of a fixed size allocated once at construction.
//
// A std::map and a std::deque bounded the count of entries too, but
// allocated and freed a node or a block for every step (1024 a second and
// more) in the data thread. With the storage below the data thread
// allocates nothing per sample, and what the history may hold is resident
// from the start rather than reached after the first minute; a unit test
// counts the allocations over an hour of samples.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <iterator>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "services/marths/dashboard.hpp"

namespace marths::launcher {

// A first-in first-out queue of at most `capacity` elements in one buffer
// allocated by the constructor; a push onto a full queue drops the oldest.
template <class T>
class Ring {
 public:
  explicit Ring(std::size_t capacity) : buf_(capacity == 0 ? 1 : capacity) {}

  std::size_t size() const { return n_; }
  std::size_t capacity() const { return buf_.size(); }
  bool empty() const { return n_ == 0; }

  void push_back(const T& v) {
    if (n_ == buf_.size()) pop_front();
    buf_[slot(n_)] = v;
    ++n_;
  }
  void pop_front() {
    if (n_ == 0) return;
    head_ = slot(1);
    --n_;
  }
  void clear() { head_ = n_ = 0; }

  // i = 0 is the oldest.
  const T& operator[](std::size_t i) const { return buf_[slot(i)]; }
  T& front() { return buf_[head_]; }
  const T& front() const { return buf_[head_]; }
  T& back() { return buf_[slot(n_ - 1)]; }
  const T& back() const { return buf_[slot(n_ - 1)]; }

 private:
  std::size_t slot(std::size_t i) const { return (head_ + i) % buf_.size(); }
  std::vector<T> buf_;
  std::size_t head_ = 0, n_ = 0;
};

// One plotted step: the target and what was measured for it.
struct Point {
  double t;
  double x_target[6], x_meas[6], r_meas[6];
};

class PlotHistory {
 public:
  // Targets whose Restoring has not come (yet): at most this many, the oldest dropped.
  static constexpr std::size_t kMaxPending = 4096;
  // The points of kMaxWindowS at kPlotRateHz: consecutive points are at least
  // 1 / kPlotRateHz apart (less a rounding allowance), so a window holds at
  // most kPlotRateHz * kMaxWindowS + 1 of them; one more for that allowance.
  static constexpr std::size_t kMaxPoints = static_cast<std::size_t>(kPlotRateHz * kMaxWindowS) + 2;

  PlotHistory() : pending_(kMaxPending), points_(kMaxPoints) {}

  // A Target of step `step` at simulation time `t`, displacement `x`.
  void target(std::uint64_t step, double t, const double (&x)[6]);
  // The Restoring of step `step`: with its Target, a point (decimated to
  // kPlotRateHz, the last kMaxWindowS kept). Targets of earlier steps still
  // waiting are dropped (their Restoring was lost, or will come too late to
  // plot). Returns false when no Target of that step waits.
  bool restoring(std::uint64_t step, const double (&x_meas)[6], const double (&r_meas)[6]);

  const Ring<Point>& points() const { return points_; }
  std::size_t pending() const { return pending_.size(); }
  // The ground motion moves this DOF (a nonzero target seen).
  bool excited(int dof) const { return excited_[dof]; }

 private:
  struct Pending {
    std::uint64_t step;
    double t;
    double x[6];
  };
  Ring<Pending> pending_;  // in the order of arrival, steps increasing
  Ring<Point> points_;
  bool excited_[6] = {};
};

inline void PlotHistory::target(std::uint64_t step, double t, const double (&x)[6]) {
  Pending p{step, t, {}};
  std::copy(std::begin(x), std::end(x), p.x);
  if (!pending_.empty() && step == pending_.back().step) {  // the same step again: the newest counts
    pending_.back() = p;
    return;
  }
  if (!pending_.empty() && step < pending_.back().step) pending_.clear();  // a new test (or out of order: a point less)
  pending_.push_back(p);
}

inline bool PlotHistory::restoring(std::uint64_t step, const double (&x_meas)[6], const double (&r_meas)[6]) {
  while (!pending_.empty() && pending_.front().step < step) pending_.pop_front();
  if (pending_.empty() || pending_.front().step != step) return false;
  Point p{};
  p.t = pending_.front().t;
  std::copy(std::begin(pending_.front().x), std::end(pending_.front().x), p.x_target);
  std::copy(std::begin(x_meas), std::end(x_meas), p.x_meas);
  std::copy(std::begin(r_meas), std::end(r_meas), p.r_meas);
  pending_.pop_front();
  // Decimation: one point per 1 / kPlotRateHz of the test's time.
  if (!points_.empty() && p.t < points_.back().t) points_.clear();  // a new test
  if (points_.empty() || p.t - points_.back().t >= 1.0 / kPlotRateHz - 1e-12) {
    points_.push_back(p);
    for (int d = 0; d < 6; ++d)
      if (p.x_target[d] != 0.0) excited_[d] = true;
  }
  while (!points_.empty() && points_.back().t - points_.front().t > kMaxWindowS) points_.pop_front();
  return true;
}

// The plots of the page's snapshot, as a JSON object appended to `out`:
//   {"t":[...],"dofs":{"x":{"x_target":[...],"x_meas":[...],"error":[...],
//    "r_meas":[...]},...},"wake":{"t":[...],"p99_us":[...],"max_us":[...]}}
// with the points of the last `window_s` of the history, every DOF the
// ground motion excites, and the controller's wake-up lateness (elapsed s,
// p99 us, max us) of the same window. A number that is not finite is null.
// Written straight into `out`, without a JSON tree: a snapshot has some
// 10 000 numbers five times a second, and a caller that keeps `out` from one
// snapshot to the next allocates nothing once it has grown.
inline void append_number(std::string& out, double v) {
  if (std::isfinite(v)) fmt::format_to(std::back_inserter(out), "{}", v);
  else out += "null";
}

inline void append_plots_json(std::string& out, const PlotHistory& history,
                              const Ring<std::array<double, 3>>& wake, double window_s) {
  static const char* const kDofName[] = {"x", "y", "z", "rx", "ry", "rz"};
  const Ring<Point>& points = history.points();
  const double t_end = points.empty() ? 0.0 : points.back().t;
  std::size_t first = 0;
  while (first < points.size() && points[first].t < t_end - window_s) ++first;
  // One array of the window's points: f(point) for each.
  auto series = [&](auto f) {
    out += '[';
    for (std::size_t i = first; i < points.size(); ++i) {
      if (i > first) out += ',';
      append_number(out, f(points[i]));
    }
    out += ']';
  };
  out += "{\"t\":";
  series([](const Point& p) { return p.t; });
  out += ",\"dofs\":{";
  bool any = false;
  for (int d = 0; d < 6; ++d) {
    if (!history.excited(d)) continue;
    if (any) out += ',';
    any = true;
    fmt::format_to(std::back_inserter(out), "\"{}\":{{\"x_target\":", kDofName[d]);
    series([d](const Point& p) { return p.x_target[d]; });
    out += ",\"x_meas\":";
    series([d](const Point& p) { return p.x_meas[d]; });
    out += ",\"error\":";
    series([d](const Point& p) { return p.x_meas[d] - p.x_target[d]; });
    out += ",\"r_meas\":";
    series([d](const Point& p) { return p.r_meas[d]; });
    out += '}';
  }
  out += "},\"wake\":{";
  const double e_end = wake.empty() ? 0.0 : wake.back()[0];
  std::size_t wfirst = 0;
  while (wfirst < wake.size() && wake[wfirst][0] < e_end - window_s) ++wfirst;
  const char* const kWakeName[] = {"t", "p99_us", "max_us"};
  for (int c = 0; c < 3; ++c) {
    if (c > 0) out += ',';
    fmt::format_to(std::back_inserter(out), "\"{}\":[", kWakeName[c]);
    for (std::size_t i = wfirst; i < wake.size(); ++i) {
      if (i > wfirst) out += ',';
      append_number(out, wake[i][c]);
    }
    out += ']';
  }
  out += "}}";
}

}  // namespace marths::launcher
