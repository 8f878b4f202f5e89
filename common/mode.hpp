// The time modes of a test: realtime (the controller's clock drives the
// loop) and lockstep (every service waits for its inputs; deterministic).
#pragma once

#include <string>

#include "common/config.hpp"

namespace marths {

enum class Mode { lockstep, realtime };
Mode parse_mode(const std::string& s);  // throws ConfigError
const char* to_string(Mode m);
// What a definition allows in a mode: structure.integrator.method cvode (the
// offline reference, no bound on a step's cost) only in lockstep. Throws
// ConfigError naming the file and the field.
void check_mode_allowed(const TestDefinition& t, Mode m);

}  // namespace marths
