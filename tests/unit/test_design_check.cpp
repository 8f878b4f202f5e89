// `marths design --check`: the exit code says whether the designed loop is
// stable on the emulator's equations, so a script can rely on it. The fast
// weights without their roll-off are stable on the identified model and not
// on the emulator (test_lqg's FastDesignOnTheEmulatorsEquations); with it
// they are stable on both.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include <unistd.h>

#include "common/formats/controller_file.hpp"
#include "services/marths/design_cmd.hpp"

namespace marths::launcher {
namespace {

const std::filesystem::path kData(MARTHS_DATA_DIR);

int design_with(const std::string& rolloff, const std::filesystem::path& out) {
  const std::filesystem::path weights =
      std::filesystem::temp_directory_path() / ("marths_design_check_" + std::to_string(::getpid()) + ".yaml");
  std::ifstream in(kData / "models/paper-sdof-lqg-fast.yaml");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto at = text.find("rolloff_hz: [5, 5, 5, 5, 5, 5]");
  EXPECT_NE(at, std::string::npos);
  text.replace(at, 30, "rolloff_hz: " + rolloff);
  std::ofstream(weights) << text;
  DesignOptions o;
  o.model = kData / "models/paper-sdof-model.json";
  o.out = out;
  o.weights = weights;
  o.check = std::filesystem::path(MARTHS_SOURCE_DIR) / "deploy/examples/paper-sdof.yaml";
  const int rc = design(o);
  std::filesystem::remove(weights);
  return rc;
}

TEST(DesignCheck, ExitCodeSaysWhetherStableOnTheEmulator) {
  const std::filesystem::path out =
      std::filesystem::temp_directory_path() / ("marths_design_check_" + std::to_string(::getpid()) + ".json");
  EXPECT_EQ(design_with("[5, 5, 5, 5, 5, 5]", out), 0);
  EXPECT_LT(formats::read_controller_file(out).emulator_check["max_closed_loop_pole"].get<double>(), 1.0);
  EXPECT_NE(design_with("0", out), 0);
  // The file is still written, with the unstable pole in it.
  EXPECT_GT(formats::read_controller_file(out).emulator_check["max_closed_loop_pole"].get<double>(), 1.0);
  std::filesystem::remove(out);
}

}  // namespace
}  // namespace marths::launcher
