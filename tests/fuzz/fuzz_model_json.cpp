// model.json (common/formats/model): marths sysid's identified model as
// marths design and the extrapolation baseline read it. Handled: a checked
// state space (6 in, 6 out, finite, stable), or std::runtime_error naming
// the file.
#include "common/formats/model.hpp"
#include "tests/fuzz/fuzz_common.hpp"

namespace {

void check(const marths::formats::StateSpace& m) {
  try {
    marths::formats::check_model(m, "accepted model");
  } catch (const std::runtime_error& e) {
    marths::fuzz::fail(std::string("a model that does not check was accepted: ") + e.what());
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace marths;
  const std::filesystem::path file = fuzz::write_input("model.json", data, size);
  try {
    const formats::ModelFile m = formats::read_model_file(file);
    check(m.model);
  } catch (const std::runtime_error& e) {
    fuzz::require_names(e, file);
  }
  try {
    check(formats::load_model(file));
  } catch (const std::runtime_error& e) {
    fuzz::require_names(e, file);
  }
  (void)formats::model_control_rate(file);  // never throws: 0 without a rate
  return 0;
}
