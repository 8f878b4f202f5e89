// The run's test.yaml: the test definition as `marths run` resolved it
// (after --set), which every service of the run then loads (load_test), so
// they agree on every value.
#pragma once

#include <filesystem>

#include "common/config.hpp"

namespace marths::formats {

// The canonical YAML under a comment naming the source file and the hash.
// Throws std::runtime_error naming the file if it cannot be written.
void write_resolved_test(const std::filesystem::path& file, const TestDefinition& t);

}  // namespace marths::formats
