// The one place every SUNDIALS flag goes through: negative flags are errors
// (positive ones are warnings or informational returns), reported with the
// function name, the flag and SUNDIALS' own name for it. A constructor that
// returns NULL on failure is checked by not_null.
#pragma once

#include <arkode/arkode_arkstep.h>
#include <cvode/cvode.h>

#include <cstdlib>
#include <stdexcept>
#include <string>

namespace marths::numsub {

// Whose return-flag names to look up (ARKStep and ERKStep share ARKODE's).
enum class SundialsPackage { arkode, cvode, other };

inline void check(int flag, const char* function,
                  SundialsPackage package = SundialsPackage::arkode) {
  if (flag >= 0) return;
  std::string msg = std::string(function) + " failed: flag " + std::to_string(flag);
  char* name = nullptr;
  if (package == SundialsPackage::arkode) name = ARKStepGetReturnFlagName(flag);
  if (package == SundialsPackage::cvode) name = CVodeGetReturnFlagName(flag);
  if (name != nullptr) {
    msg += std::string(" (") + name + ")";
    std::free(name);  // malloc'd by SUNDIALS
  }
  throw std::runtime_error(msg);
}

template <class P>
P* not_null(P* p, const char* function) {
  if (p == nullptr) throw std::runtime_error(std::string(function) + " failed: returned NULL");
  return p;
}

}  // namespace marths::numsub
