// Field values for the DDS-sample targets: mostly in the range a sane peer
// sends (so the test runs on), sometimes anything (huge, tiny, NaN, inf).
#pragma once

#include <fuzzer/FuzzedDataProvider.h>

#include <cstdint>
#include <limits>

namespace marths::fuzz {

inline double any_double(FuzzedDataProvider& in, double sane) {
  switch (in.ConsumeIntegralInRange<int>(0, 7)) {
    case 0: return in.ConsumeFloatingPoint<double>();
    case 1: return std::numeric_limits<double>::quiet_NaN();
    case 2: return in.ConsumeBool() ? std::numeric_limits<double>::infinity() : -std::numeric_limits<double>::infinity();
    case 3: return in.ConsumeBool() ? std::numeric_limits<double>::max() : std::numeric_limits<double>::denorm_min();
    default: return in.ConsumeFloatingPointInRange<double>(-sane, sane);
  }
}

// The right hash most of the time, another one sometimes.
inline std::uint64_t any_hash(FuzzedDataProvider& in, std::uint64_t right) {
  return in.ConsumeIntegralInRange<int>(0, 15) == 0 ? in.ConsumeIntegral<std::uint64_t>() : right;
}

// An index near `near` most of the time, any value sometimes.
inline std::uint64_t any_index(FuzzedDataProvider& in, std::uint64_t near) {
  if (in.ConsumeIntegralInRange<int>(0, 7) == 0) return in.ConsumeIntegral<std::uint64_t>();
  return near + in.ConsumeIntegralInRange<std::uint64_t>(0, 4) - (near >= 2 ? 2 : near);
}

}  // namespace marths::fuzz
