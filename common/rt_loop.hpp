// The real-time side: thread set-up and a periodic loop on absolute time.
//
// The loop sleeps with clock_nanosleep(TIMER_ABSTIME) to the next multiple of
// the period. A cycle that runs past its period is an overrun: the missed
// periods are counted and skipped (the loop re-phases to the next future
// period) instead of being run back to back in a burst. Two counts, because
// one stall of a millisecond skips several periods: overruns() are the
// periods skipped, overran_ticks() the cycles that ran past their deadline
// (cyclictest's "late wake-ups" count the same way: one per stall).
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

#include "common/clock.hpp"
#include "common/histogram.hpp"

namespace marths::rt {

struct ThreadOptions {
  int priority = 0;          // SCHED_FIFO priority 1..99; 0 keeps SCHED_OTHER
  int cpu = -1;              // pin to this CPU; -1 leaves the affinity alone
  bool lock_memory = false;  // mlockall(MCL_CURRENT | MCL_FUTURE)
};

// Applies what the system allows to the calling thread (and, for memory,
// the process). Always sets the timer slack to 1 ns. Returns one warning per
// request that was refused, naming the request and the errno text, so that a
// node can say clearly that it runs without real-time guarantees.
std::vector<std::string> configure_current_thread(const ThreadOptions& options);

// Moves the calling thread, and so every thread it creates afterwards, off
// `cpus` (the loops' CPUs), onto the other CPUs it may use. For a process
// that is no loop beside the loops (the dashboard): a thread of normal
// priority cannot preempt a SCHED_FIFO loop, but one woken on the loop's CPU
// runs in the loop's idle time and takes its caches. Returns what was done,
// or why nothing was (no other CPU allowed, or the call refused).
std::string keep_off_cpus(const std::vector<int>& cpus);

// Whether this process may use SCHED_FIFO (tried on a short-lived thread).
bool fifo_allowed();

class PeriodicLoop {
 public:
  // The loop wakes at t = n * period + phase on CLOCK_MONOTONIC, so that two
  // loops of the same period on one host keep a fixed phase to each other
  // (the plant runs half a period after the controller).
  explicit PeriodicLoop(std::int64_t period_ns, std::int64_t phase_ns = 0);

  // Calls body(cycle) once per period until it returns false or stop() is
  // called. body must be noexcept; the loop itself allocates nothing.
  template <typename Body>
  void run(Body&& body) noexcept {
    static_assert(noexcept(body(std::uint64_t{})), "the loop body must be noexcept");
    const std::int64_t now = monotonic_ns();
    std::int64_t next = (now / period_ns_ + 2) * period_ns_ + phase_ns_;
    std::int64_t last_wake = 0;
    std::uint64_t cycle = 0;
    while (!stop_.load(std::memory_order_relaxed)) {
      sleep_until(next);
      const std::int64_t wake = monotonic_ns();
      wake_late_.add(wake - next);
      if (last_wake != 0) period_.add(wake - last_wake);
      last_wake = wake;
      const bool go_on = body(cycle++);
      const std::int64_t done = monotonic_ns();
      exec_.add(done - wake);
      cycles_.fetch_add(1, std::memory_order_relaxed);
      next += period_ns_;
      if (done > next) {
        const std::int64_t missed = (done - next) / period_ns_ + 1;
        overruns_.fetch_add(static_cast<std::uint64_t>(missed), std::memory_order_relaxed);
        overran_ticks_.fetch_add(1, std::memory_order_relaxed);
        next += missed * period_ns_;
      }
      if (!go_on) break;
    }
  }

  void stop() noexcept { stop_.store(true, std::memory_order_relaxed); }
  std::int64_t period_ns() const noexcept { return period_ns_; }

  std::uint64_t cycles() const noexcept { return cycles_.load(std::memory_order_relaxed); }
  std::uint64_t overruns() const noexcept { return overruns_.load(std::memory_order_relaxed); }
  std::uint64_t overran_ticks() const noexcept { return overran_ticks_.load(std::memory_order_relaxed); }
  const Histogram& period_histogram() const noexcept { return period_; }
  const Histogram& exec_histogram() const noexcept { return exec_; }
  const Histogram& wake_late_histogram() const noexcept { return wake_late_; }

 private:
  static void sleep_until(std::int64_t t_ns) noexcept;

  std::int64_t period_ns_;
  std::int64_t phase_ns_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> cycles_{0};
  std::atomic<std::uint64_t> overruns_{0};
  std::atomic<std::uint64_t> overran_ticks_{0};
  Histogram period_, exec_, wake_late_;
};

}  // namespace marths::rt
