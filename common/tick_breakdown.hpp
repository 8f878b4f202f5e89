// Where a periodic loop's tick goes: the time of each phase (read the DDS
// samples, compute, write) summed over the tick, and the delivery time of
// each sample taken (its DDS source timestamp to its take), in fixed-size
// histograms. The wake-up lateness is the loop's own (rt::PeriodicLoop).
//
// Written by the loop's thread only (noexcept, no allocation; the caller
// reads the clock: clock_gettime through the vDSO, no syscall), read by the
// status thread. A tick's phases may interleave (the controller reads its
// scan, computes, writes Restoring, then reads Targets, computes again and
// writes its command): lap() adds the time since the previous mark to the
// named phase, and end() files the tick's three sums.
//
// The slowest tick (its total from begin() to end()) is kept with its three
// sums, so that an overrun can be traced to the phase that took the time.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>

#include "common/histogram.hpp"

namespace marths::rt {

class TickBreakdown {
 public:
  enum Phase : int { kRead = 0, kCompute = 1, kWrite = 2 };
  static constexpr int kPhases = 3;
  static constexpr int kDeliveryTopics = 2;  // the received topics timed, at most
  static constexpr const char* kPhaseNames[kPhases] = {"read", "compute", "write"};

  // The loop's thread, at the start of the tick's work.
  void begin(std::int64_t now_ns) noexcept {
    start_ns_ = mark_ns_ = now_ns;
    sum_ = {};
  }

  // The time since the previous mark (begin or lap) belongs to `phase`.
  void lap(Phase phase, std::int64_t now_ns) noexcept {
    sum_[static_cast<std::size_t>(phase)] += now_ns - mark_ns_;
    mark_ns_ = now_ns;
  }

  // Files the tick: each phase's sum, and the tick if it is the slowest yet.
  // Time after the last lap() belongs to no phase (it is in the loop's exec).
  void end() noexcept {
    filed_ = true;
    for (int p = 0; p < kPhases; ++p) phase_[static_cast<std::size_t>(p)].add(sum_[static_cast<std::size_t>(p)]);
    const std::int64_t total = mark_ns_ - start_ns_;
    if (total > slowest_total_.load(std::memory_order_relaxed)) {
      for (int p = 0; p < kPhases; ++p)
        slowest_[static_cast<std::size_t>(p)].store(sum_[static_cast<std::size_t>(p)], std::memory_order_relaxed);
      slowest_total_.store(total, std::memory_order_release);
    }
  }

  // A sample of received topic `topic` (0 or 1, the service's own order)
  // sent at `source_ns` (its DDS source timestamp, CLOCK_REALTIME) was taken
  // at `taken_ns` (CLOCK_REALTIME). Comparable across hosts only with
  // synchronised clocks, as every one-way latency. Counted from the second
  // tick on: the first takes what queued up before the loop started (the
  // peer's samples while this service was still starting), which says
  // nothing about the delivery.
  void delivered(int topic, std::int64_t source_ns, std::int64_t taken_ns) noexcept {
    if (!filed_ || topic < 0 || topic >= kDeliveryTopics || source_ns <= 0) return;
    delivery_[static_cast<std::size_t>(topic)].add(taken_ns - source_ns);
  }

  const Histogram& phase(Phase p) const noexcept { return phase_[static_cast<std::size_t>(p)]; }
  const Histogram& delivery(int topic) const noexcept { return delivery_[static_cast<std::size_t>(topic)]; }
  // The slowest tick's total (0 before the first tick) and its phases.
  std::int64_t slowest_total_ns() const noexcept { return slowest_total_.load(std::memory_order_acquire); }
  std::int64_t slowest_phase_ns(Phase p) const noexcept {
    return slowest_[static_cast<std::size_t>(p)].load(std::memory_order_relaxed);
  }

 private:
  std::int64_t start_ns_ = 0, mark_ns_ = 0;
  bool filed_ = false;  // a tick has ended
  std::array<std::int64_t, kPhases> sum_{};
  std::array<Histogram, kPhases> phase_;
  std::array<Histogram, kDeliveryTopics> delivery_;
  std::atomic<std::int64_t> slowest_total_{0};
  std::array<std::atomic<std::int64_t>, kPhases> slowest_{};
};

}  // namespace marths::rt
