#include "common/rt_loop.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/prctl.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <thread>

#include <fmt/format.h>

namespace marths::rt {

std::vector<std::string> configure_current_thread(const ThreadOptions& o) {
  std::vector<std::string> warnings;
  // Normal scheduling otherwise wakes us at least 50 us late (timer slack).
  if (prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL) != 0) {
    warnings.push_back(fmt::format("timer slack 1 ns refused: {}", std::strerror(errno)));
  }
  if (o.lock_memory && mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
    warnings.push_back(fmt::format(
        "mlockall refused ({}): page faults may stall the loop; run as root or raise RLIMIT_MEMLOCK",
        std::strerror(errno)));
  }
  if (o.cpu >= 0) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(o.cpu, &set);
    const int rc = pthread_setaffinity_np(pthread_self(), sizeof(set), &set);
    if (rc != 0) {
      warnings.push_back(fmt::format("pinning to CPU {} refused: {}", o.cpu, std::strerror(rc)));
    }
  }
  if (o.priority > 0) {
    sched_param sp{};
    sp.sched_priority = o.priority;
    const int rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
    if (rc != 0) {
      warnings.push_back(fmt::format(
          "SCHED_FIFO priority {} refused ({}): the loop runs with normal scheduling and may miss "
          "deadlines; run as root or grant CAP_SYS_NICE / an rtprio limit",
          o.priority, std::strerror(rc)));
    }
  }
  return warnings;
}

std::string keep_off_cpus(const std::vector<int>& cpus) {
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(0, sizeof(set), &set) != 0) return fmt::format("CPUs unknown: {}", std::strerror(errno));
  for (int c : cpus)
    if (c >= 0 && c < CPU_SETSIZE) CPU_CLR(c, &set);
  if (CPU_COUNT(&set) == 0) return "no CPU but the loops' allowed: left where it is";
  if (sched_setaffinity(0, sizeof(set), &set) != 0)
    return fmt::format("keeping off the loops' CPUs refused: {}", std::strerror(errno));
  std::string on;
  for (int c = 0; c < CPU_SETSIZE; ++c)
    if (CPU_ISSET(c, &set)) on += (on.empty() ? "" : ",") + std::to_string(c);
  return "on CPU " + on;
}

bool fifo_allowed() {
  bool ok = false;
  std::thread probe([&ok] {
    sched_param sp{};
    sp.sched_priority = 1;
    ok = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
  });
  probe.join();
  return ok;
}

PeriodicLoop::PeriodicLoop(std::int64_t period_ns, std::int64_t phase_ns)
    : period_ns_(period_ns), phase_ns_(phase_ns) {
  if (period_ns <= 0) throw std::invalid_argument(fmt::format("loop period {} ns must be > 0", period_ns));
  if (phase_ns < 0 || phase_ns >= period_ns)
    throw std::invalid_argument(fmt::format("loop phase {} ns must be in [0, period {} ns)", phase_ns, period_ns));
}

void PeriodicLoop::sleep_until(std::int64_t t_ns) noexcept {
  const timespec ts = to_timespec(t_ns);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

}  // namespace marths::rt
