// LBCB pin files (common/lbcb_geometry, marths_lbcb). Handled: six legs of
// finite pins at least 1 mm apart (Geometry::validate passes) from which
// the string pots can be placed, or std::runtime_error naming the file.
#include "common/lbcb_geometry.hpp"
#include "tests/fuzz/fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace marths;
  const std::filesystem::path file = fuzz::write_input("pins.txt", data, size);
  lbcb::Geometry g;
  try {
    g = lbcb::load_pin_file(file.string());
  } catch (const std::runtime_error& e) {
    fuzz::require_names(e, file);
    return 0;
  }
  try {
    g.validate("pins");
  } catch (const std::invalid_argument& e) {
    fuzz::fail(std::string("load_pin_file accepted a geometry that does not validate: ") + e.what());
  }
  try {
    lbcb::string_pots_along_axes(g, 0.5).validate("string pots");
  } catch (const std::invalid_argument&) {
    // Pots placed along the axes may coincide for a degenerate box: a clear
    // error the plant's configure step reports; not a parse failure.
  }
  return 0;
}
