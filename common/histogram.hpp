// A fixed-size latency histogram: written from a real-time thread (one
// relaxed atomic increment, no allocation), read from a status thread.
#pragma once

#include <algorithm>
#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <limits>

namespace marths {

class Histogram {
 public:
  // 1 us buckets up to 20 ms (a loop on one host), then 100 us buckets up
  // to 1 s (a wide-area link); larger values land in the last bucket, and
  // the exact maximum and minimum are kept besides.
  static constexpr std::int64_t kBucketNs = 1000;
  static constexpr int kFineBuckets = 20000;
  static constexpr std::int64_t kCoarseBucketNs = 100'000;
  static constexpr int kCoarseBuckets = 9800;
  static constexpr int kBuckets = kFineBuckets + kCoarseBuckets;
  static constexpr std::int64_t kFineEndNs = kFineBuckets * kBucketNs;

  void add(std::int64_t ns) noexcept {
    const std::int64_t v = std::max<std::int64_t>(ns, 0);
    const std::int64_t i = v < kFineEndNs ? v / kBucketNs : kFineBuckets + (v - kFineEndNs) / kCoarseBucketNs;
    buckets_[static_cast<std::size_t>(std::min<std::int64_t>(i, kBuckets - 1))].fetch_add(1, std::memory_order_relaxed);
    count_.fetch_add(1, std::memory_order_relaxed);
    std::int64_t m = max_.load(std::memory_order_relaxed);
    while (ns > m && !max_.compare_exchange_weak(m, ns, std::memory_order_relaxed)) {}
    m = min_.load(std::memory_order_relaxed);
    while (ns < m && !min_.compare_exchange_weak(m, ns, std::memory_order_relaxed)) {}
  }

  std::uint64_t count() const noexcept { return count_.load(std::memory_order_relaxed); }
  std::int64_t max() const noexcept { return count() ? max_.load(std::memory_order_relaxed) : 0; }
  std::int64_t min() const noexcept { return count() ? min_.load(std::memory_order_relaxed) : 0; }

  // Upper edge of the bucket holding quantile q (0..1); 0 when empty. Exact
  // to one bucket width (1 us below 20 ms, 100 us above); the top quantile reports the exact maximum.
  std::int64_t quantile(double q) const noexcept {
    const std::uint64_t n = count();
    if (n == 0) return 0;
    const auto rank = static_cast<std::uint64_t>(q * static_cast<double>(n - 1)) + 1;
    std::uint64_t seen = 0;
    for (int i = 0; i < kBuckets; ++i) {
      seen += buckets_[i].load(std::memory_order_relaxed);
      if (seen >= rank) return std::min<std::int64_t>(upper_edge(i), max());
    }
    return max();
  }

 private:
  static constexpr std::int64_t upper_edge(int i) noexcept {
    return i < kFineBuckets ? (i + 1) * kBucketNs : kFineEndNs + (i - kFineBuckets + 1) * kCoarseBucketNs;
  }

  std::array<std::atomic<std::uint32_t>, kBuckets> buckets_{};
  std::atomic<std::uint64_t> count_{0};
  std::atomic<std::int64_t> max_{std::numeric_limits<std::int64_t>::min()};
  std::atomic<std::int64_t> min_{std::numeric_limits<std::int64_t>::max()};
};

}  // namespace marths
