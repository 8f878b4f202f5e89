// What the plant does with a received ActuatorCommand, as a pure function of
// its fields (the node takes them from DDS; tests/unit/test_sample_checks.cpp
// and tests/fuzz/fuzz_plant_samples.cpp feed it any values). No DDS here.
// What it accepts the emulated box still checks against its capacities
// (LbcbPlant's interlock).
#pragma once

#include <cmath>
#include <cstdint>

namespace marths::plant {

enum class CommandVerdict {
  foreign,     // of another test definition: never applied, nor counted as the last command
  non_finite,  // a stroke is not finite: refused, the last good command is held
  apply,       // the strokes to move to
};

struct CommandCheck {
  CommandVerdict verdict = CommandVerdict::foreign;
  std::uint64_t gap = 0;  // ticks missing before this one (for the index_gaps counter)
};

// applied_tick: the tick of the last command applied (0: none yet). The hash
// is checked before anything else of the sample is used.
inline CommandCheck check_command(std::uint64_t test_hash, std::uint64_t tick, const double* stroke_cmd,
                                  std::uint64_t expected_hash, std::uint64_t applied_tick) noexcept {
  CommandCheck c;
  if (test_hash != expected_hash) return c;
  if (applied_tick > 0 && tick > applied_tick + 1) c.gap = tick - applied_tick - 1;
  for (int i = 0; i < 6; ++i) {
    if (!std::isfinite(stroke_cmd[i])) {
      c.verdict = CommandVerdict::non_finite;
      return c;
    }
  }
  c.verdict = CommandVerdict::apply;
  return c;
}

}  // namespace marths::plant
