#include "common/mode.hpp"

#include <fmt/format.h>

namespace marths {

Mode parse_mode(const std::string& s) {
  if (s == "lockstep") return Mode::lockstep;
  if (s == "realtime") return Mode::realtime;
  throw ConfigError(fmt::format("--mode '{}': use realtime or lockstep", s));
}

const char* to_string(Mode m) { return m == Mode::lockstep ? "lockstep" : "realtime"; }

void check_mode_allowed(const TestDefinition& t, Mode m) {
  if (m == Mode::realtime && t.structure.type != "sdof" && t.structure.integrator.method == "cvode") {
    throw ConfigError(fmt::format(
        "{}: structure.integrator.method: cvode is the offline reference mode (adaptive steps, no bound on a "
        "step's cost) and runs only with --mode lockstep; for realtime choose erk4, sdirk2, esdirk3 or newmark",
        t.file.string()));
  }
}

}  // namespace marths
