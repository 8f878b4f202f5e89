// A reference instrument's log (services/instrument/instrument_log): the csv
// export of a laser tracker or an optical CMM, as marths-instrument and
// marths calibrate read it. Handled: a log whose times are finite and
// strictly increasing and whose poses are finite, one pose per time, or
// LogError naming the file (its message bounded: at most 20 problems are
// listed, whatever the input).
#include "services/instrument/instrument_log.hpp"
#include "tests/fuzz/fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace marths;
  const std::filesystem::path file = fuzz::write_input("k600.csv", data, size);
  instrument::InstrumentLog log;
  try {
    log = instrument::read_log(file);
  } catch (const instrument::LogError& e) {
    fuzz::require_names(e, file);
    // 20 problems of a line each, whatever their number.
    fuzz::require(std::string_view(e.what()).size() < 20000,
                  "an error message of " + std::to_string(std::string_view(e.what()).size()) + " bytes");
    return 0;
  }
  fuzz::require(!log.time.empty(), "a log without rows accepted");
  fuzz::require(log.time.size() == log.pose.size(), "times and poses of different counts");
  for (std::size_t i = 0; i < log.time.size(); ++i) {
    fuzz::require_finite(log.time[i], "time of row " + std::to_string(i));
    fuzz::require(i == 0 || log.time[i] > log.time[i - 1], "times that do not increase at row " + std::to_string(i));
    for (int d = 0; d < 6; ++d) fuzz::require_finite(log.pose[i][d], "pose of row " + std::to_string(i));
  }
  return 0;
}
