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
#include <cstddef>
#include <cstdint>
#include <iterator>
#include <vector>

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

}  // namespace marths::launcher
