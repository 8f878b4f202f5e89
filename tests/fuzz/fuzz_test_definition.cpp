// The test definition as YAML text (common/config*.cpp). Handled: a
// definition inside the documented bounds whose canonical form loads again
// to the same hash (test_definition_checks.hpp), or ConfigError naming the
// file.
#include "tests/fuzz/test_definition_checks.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace marths;
  fuzz::definition_fixtures();
  const std::filesystem::path file = fuzz::write_input("test.yaml", data, size);
  TestDefinition t;
  try {
    t = load_test(file);
  } catch (const ConfigError& e) {
    fuzz::require_names(e, file);
    return 0;
  }
  fuzz::check_definition(t);
  return 0;
}
