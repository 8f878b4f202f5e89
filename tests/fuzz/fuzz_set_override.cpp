// `--set key.path=value` strings (the launcher's overrides), one per line of
// the input, applied to a valid definition. Handled as for the YAML text; a
// refusal names the definition or the --set it comes from.
#include <string>
#include <vector>

#include "tests/fuzz/test_definition_checks.hpp"

namespace {

// The paper's SDOF example with the fixtures' names.
const char* const kBase = R"(test: {name: fuzz-sdof, site: 0, duration: 2 s}
rates: {simulation: 1024 Hz, control: 4096 Hz}
ground_motion: {file: record.AT2, scale: 40 %, direction: x}
structure: {type: sdof, frequency: 1 Hz, damping_ratio: 5 %, stiffness: 19.9026 N/mm}
controller: {compensation: none}
plant:
  model: lbcb
  lbcb: {pins: pins.txt, pin_error: 3 mm}
qos: {step_timeout: 5 s}
)";

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace marths;
  fuzz::definition_fixtures();
  static const std::filesystem::path base = [] {
    const std::filesystem::path p = fuzz::work_dir() / "base.yaml";
    std::ofstream(p) << kBase;
    return p;
  }();
  std::vector<std::string> sets;
  fuzz::for_each_line(data, size, [&](std::string_view line) { sets.emplace_back(line); });
  TestDefinition t;
  try {
    t = load_test(base, sets);
  } catch (const ConfigError& e) {
    const std::string msg = e.what();
    if (msg.find("--set") == std::string::npos) fuzz::require_names(e, base);
    return 0;
  }
  fuzz::check_definition(t);
  return 0;
}
