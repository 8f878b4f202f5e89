// Ground-motion records (common/ground_motion): the loader's format sniffing
// and both parsers on the same bytes. Handled: a record with dt > 0 and
// every sample finite, or GroundMotionError naming the file.
#include <sstream>

#include "common/ground_motion.hpp"
#include "tests/fuzz/fuzz_common.hpp"

namespace {

void check(const marths::GroundMotion& g, const std::string& how) {
  using marths::fuzz::require;
  require(std::isfinite(g.dt) && g.dt > 0.0, how + ": dt " + std::to_string(g.dt) + " is not finite and positive");
  require(!g.accel.empty(), how + ": no samples");
  for (double a : g.accel) marths::fuzz::require_finite(a, how + ": a sample");
  marths::fuzz::require_finite(g.duration(), how + ": the duration");
  marths::fuzz::require_finite(g.at(0.5 * g.duration()), how + ": at(duration / 2)");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace marths;
  const std::filesystem::path file = fuzz::write_input("record.at2", data, size);
  try {
    check(load_ground_motion(file, 0.4), "load_ground_motion");
  } catch (const GroundMotionError& e) {
    fuzz::require_names(e, file);
  }
  const std::string text(reinterpret_cast<const char*>(data), size);
  for (int csv = 0; csv < 2; ++csv) {
    std::istringstream in(text);
    try {
      check(csv ? parse_csv(in, "record.csv", -2.0) : parse_at2(in, "record.at2", 1.0), csv ? "parse_csv" : "parse_at2");
    } catch (const GroundMotionError& e) {
      fuzz::require_names(e, csv ? "record.csv" : "record.at2");
    }
  }
  return 0;
}
