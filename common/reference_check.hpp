// What a reader does with a ReferencePose sample, as a pure function (the
// fit of `marths calibrate` applies it to every row of the record, the unit
// tests and fuzzers feed it any values): a sample of another test
// definition, or with a non-finite or negative time, a non-finite pose or
// an accuracy that is not a finite positive number, is refused, counted and
// never used.
#pragma once

#include <cmath>
#include <cstdint>

namespace marths {

enum class ReferenceVerdict { use, foreign, bad_time, non_finite_pose, bad_accuracy };

inline const char* to_string(ReferenceVerdict v) noexcept {
  switch (v) {
    case ReferenceVerdict::use: return "used";
    case ReferenceVerdict::foreign: return "of another test definition";
    case ReferenceVerdict::bad_time: return "time not finite or negative";
    case ReferenceVerdict::non_finite_pose: return "pose not finite";
    case ReferenceVerdict::bad_accuracy: return "accuracy not finite and > 0";
  }
  return "?";
}

inline ReferenceVerdict check_reference(std::uint64_t sample_hash, double time, const double* pose,
                                        double accuracy_translation, double accuracy_rotation,
                                        std::uint64_t test_hash) noexcept {
  if (sample_hash != test_hash) return ReferenceVerdict::foreign;
  if (!std::isfinite(time) || time < 0.0) return ReferenceVerdict::bad_time;
  for (int i = 0; i < 6; ++i)
    if (!std::isfinite(pose[i])) return ReferenceVerdict::non_finite_pose;
  if (!std::isfinite(accuracy_translation) || !(accuracy_translation > 0.0) || !std::isfinite(accuracy_rotation) ||
      !(accuracy_rotation > 0.0))
    return ReferenceVerdict::bad_accuracy;
  return ReferenceVerdict::use;
}

}  // namespace marths
