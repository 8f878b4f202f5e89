// Every input the fuzz targets (tests/fuzz) found to crash, hang or allocate
// without bound, fed to its parser as the file it was: each now gets the
// project's error, naming the file and what is wrong. The inputs live in
// tests/fuzz/findings/<target>/ (and in the target's seed corpus).
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "common/config.hpp"
#include "common/formats/model.hpp"
#include "common/ground_motion.hpp"
#include "services/controller/feedback.hpp"
#include "services/marths/hosts.hpp"
#include "services/numsub/structure_models.hpp"

namespace marths {
namespace {

namespace fs = std::filesystem;

fs::path finding(const std::string& target, const std::string& name) {
  return fs::path(MARTHS_SOURCE_DIR) / "tests/fuzz/findings" / target / name;
}

// A test definition's finding beside the files its corpus refers to.
class DefinitionDir {
 public:
  DefinitionDir() : dir_(fs::temp_directory_path() / ("marths_fuzz_findings_" + std::to_string(::getpid()))) {
    fs::create_directories(dir_);
    const fs::path data(MARTHS_DATA_DIR);
    fs::copy_file(data / "ground_motions/I-ELC180.AT2", dir_ / "record.AT2", fs::copy_options::overwrite_existing);
    fs::copy_file(data / "lbcb/small_lbcb_pin_positions_in.txt", dir_ / "pins.txt",
                  fs::copy_options::overwrite_existing);
  }
  ~DefinitionDir() { fs::remove_all(dir_); }
  fs::path add(const fs::path& file) const {
    fs::copy_file(file, dir_ / file.filename(), fs::copy_options::overwrite_existing);
    return dir_ / file.filename();
  }

 private:
  fs::path dir_;
};

// The message of the error `f` throws (of type E), or a note that it threw none.
template <class E, class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(FuzzFindings, CsvTimesWhoseStepOverflowsAreRefused) {
  const fs::path f = finding("ground_motion", "csv_time_step_overflows.csv");
  const std::string e = error_of<GroundMotionError>([&] { load_ground_motion(f); });
  EXPECT_NE(e.find(f.string() + ":3: time step overflows"), std::string::npos) << e;
}

TEST(FuzzFindings, DefinitionKeyThatIsAMappingIsNamed) {
  DefinitionDir d;
  const fs::path f = d.add(finding("test_definition", "key_is_a_mapping.yaml"));
  const std::string e = error_of<ConfigError>([&] { load_test(f); });
  EXPECT_NE(e.find(f.string() + ":1: test: a key must be a plain name"), std::string::npos) << e;
}

TEST(FuzzFindings, DefinitionBooleanThatIsAListIsNamed) {
  DefinitionDir d;
  const fs::path f = d.add(finding("test_definition", "boolean_is_a_list.yaml"));
  const std::string e = error_of<ConfigError>([&] { load_test(f); });
  EXPECT_NE(e.find(f.string() + ":4: realtime.lock_memory: must be true or false"), std::string::npos) << e;
}

TEST(FuzzFindings, DefinitionNamingADeviceIsRefusedBeforeReadingIt) {
  DefinitionDir d;
  const fs::path f = d.add(finding("test_definition", "record_is_dev_zero.yaml"));
  const std::string e = error_of<ConfigError>([&] { load_test(f); });
  EXPECT_NE(e.find(f.string() + ":2: ground_motion.file: '/dev/zero' is not a regular file"), std::string::npos) << e;
}

TEST(FuzzFindings, SetOfABooleanToAMappingIsNamed) {
  DefinitionDir d;
  const fs::path f = d.add(finding("test_definition", "boolean_is_a_list.yaml"));
  std::vector<std::string> sets;
  {
    std::ifstream in(finding("set_override", "boolean_is_a_mapping"));
    for (std::string line; std::getline(in, line);) sets.push_back(line);
  }
  // The file's own list is replaced by the --set's mapping.
  const std::string e = error_of<ConfigError>([&] { load_test(f, sets); });
  EXPECT_NE(e.find(f.string() + ": realtime.lock_memory: must be true or false, not a list or mapping (given with --set)"),
            std::string::npos)
      << e;
}

TEST(FuzzFindings, MatrixMarketSizesAndCountsPastMemoryAreRefused) {
  struct Case {
    const char* file;
    const char* error;
  };
  for (const Case& c : {Case{"comment_hides_size_line.mtx", ":5: index (2,1) outside 1x1"},
                        Case{"nnz_past_memory.mtx", ":3: expected 99999999999 entries, found 1"},
                        Case{"size_past_int.mtx", ":2: size 3000000000 x 3000000000 is larger than 10000000 x 10000000"},
                        Case{"nnz_overflows_long.mtx", ":2: expected 9223372036854775807 entries, found 0"}}) {
    const fs::path f = finding("matrix_market", c.file);
    const std::string e = error_of<std::runtime_error>([&] { numsub::read_matrix_market(f.string()); });
    EXPECT_NE(e.find(f.string() + c.error), std::string::npos) << e;
  }
}

TEST(FuzzFindings, JsonNumberPastADoubleIsAnErrorNamingTheFile) {
  const fs::path f = finding("model_json", "number_past_double.json");
  const std::string e = error_of<std::runtime_error>([&] { formats::load_model(f); });
  EXPECT_NE(e.find(f.string() + ": not valid JSON:"), std::string::npos) << e;
  EXPECT_NE(e.find("1e999"), std::string::npos) << e;
}

TEST(FuzzFindings, FeedbackDesignedAtAnotherRateNamesTheControllerFile) {
  const fs::path f = finding("controller_file", "feedback_at_another_rate.json");
  const std::string e =
      error_of<std::runtime_error>([&] { controller::make_feedback("ff+fb", f, 1.0 / 4096.0); });
  EXPECT_NE(e.find(f.string() + ": feedback: designed for a control period of 0.000244131796 s"), std::string::npos)
      << e;
}

TEST(FuzzFindings, HostsFileKeysNamesAndValuesOfTheWrongKindAreNamed) {
  struct Case {
    const char* file;
    const char* error;
  };
  for (const Case& c : {Case{"key_is_a_list.yaml", ":1: deployment: a key must be a plain name"},
                        Case{"host_name_is_a_mapping.yaml", ":3: hosts: a host's name must be a plain name"},
                        Case{"remote_shell_is_a_list.yaml", ":3: hosts.here.remote_shell: must be true or false"},
                        Case{"dds_file_is_dev_zero.yaml", ":3: hosts.here.dds: '/dev/zero' is not a regular file"}}) {
    const fs::path f = finding("hosts", c.file);
    const std::string e = error_of<ConfigError>([&] { launcher::load_deployment(f); });
    EXPECT_NE(e.find(f.string() + c.error), std::string::npos) << c.file << ": " << e;
  }
}

TEST(FuzzFindings, SymmetricMatrixMarketThatIsNotSquareIsRefused) {
  // Its mirrored entries would fall outside the matrix.
  const fs::path f = finding("matrix_market", "symmetric_not_square.mtx");
  const std::string e = error_of<std::runtime_error>([&] { numsub::read_matrix_market(f.string()); });
  EXPECT_NE(e.find(f.string()), std::string::npos) << e;
  EXPECT_NE(e.find("symmetric matrix of size 3 x 2 is not square"), std::string::npos) << e;
}

TEST(FuzzFindings, SetWithABlankKeyIsRefused) {
  std::vector<std::string> sets;
  {
    std::ifstream in(finding("set_override", "blank_key"));
    for (std::string line; std::getline(in, line);) sets.push_back(line);
  }
  const fs::path def = fs::path(MARTHS_SOURCE_DIR) / "deploy/examples/paper-sdof.yaml";
  const std::string e = error_of<ConfigError>([&] { load_test(def, sets); });
  EXPECT_NE(e.find("--set ' =2 Hz': expected key.path=value"), std::string::npos) << e;
}

}  // namespace
}  // namespace marths
