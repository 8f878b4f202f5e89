// calibration.yaml (common/formats/calibration): marths calibrate's file as
// the controller loads it. Handled: both geometries validate, or
// std::runtime_error naming the file.
#include "common/formats/calibration.hpp"
#include "tests/fuzz/fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace marths;
  const std::filesystem::path file = fuzz::write_input("calibration.yaml", data, size);
  formats::Calibration c;
  try {
    c = formats::load_calibration(file.string());
  } catch (const std::runtime_error& e) {
    fuzz::require_names(e, file);
    return 0;
  }
  try {
    c.actuators.validate("actuators");
    c.string_pots.validate("string_pots");
  } catch (const std::invalid_argument& e) {
    fuzz::fail(std::string("load_calibration accepted a geometry that does not validate: ") + e.what());
  }
  return 0;
}
