// What numsub does with a received Restoring sample, as a pure function of
// its fields (the node takes them from DDS; tests/unit/test_sample_checks.cpp
// and tests/fuzz/fuzz_numsub_samples.cpp feed it any values). No DDS here.
#pragma once

#include <cmath>
#include <cstdint>

namespace marths::numsub {

enum class RestoringVerdict {
  other_site,  // not an interface this numsub serves: ignored
  foreign,     // of another test definition: refused, the test stops
  stale,       // older than the step waited for, or a second one for it: skipped
  non_finite,  // a measured value is not finite: refused before integrating, the test stops
  accept,      // the restoring force of the step waited for
};

struct RestoringFields {
  long interface = -1;             // index of its site among the served ones (-1: none)
  std::uint64_t step = 0;
  std::uint64_t test_hash = 0;
  const double* x_meas = nullptr;  // six values each
  const double* r_meas = nullptr;
};

// k: the step whose Restoring numsub waits for; already: that interface's
// has come. A later step than k is accepted for k (a lost sample in
// realtime; the node counts the gap). The hash is checked before anything
// else of the sample is used.
inline RestoringVerdict check_restoring(const RestoringFields& s, std::uint64_t test_hash, std::uint64_t k,
                                        bool already) noexcept {
  if (s.interface < 0) return RestoringVerdict::other_site;
  if (s.test_hash != test_hash) return RestoringVerdict::foreign;
  if (s.step < k || already) return RestoringVerdict::stale;
  for (int c = 0; c < 6; ++c) {
    if (!std::isfinite(s.r_meas[c]) || !std::isfinite(s.x_meas[c])) return RestoringVerdict::non_finite;
  }
  return RestoringVerdict::accept;
}

}  // namespace marths::numsub
