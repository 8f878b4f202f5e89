// The general numerical substructure end to end over real DDS (domains 70-74;
// the offline CVODE mode 130):
// the RTHS benchmark's 3-DOF frame with a first-story specimen, checked
// against an independent scipy reference, and the same frame with two
// experimental interfaces served to two controller+plant pairs.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <thread>

namespace {

const std::string kBin = MARTHS_BIN_DIR;
const std::string kSrc = MARTHS_SOURCE_DIR;
const std::string kExample = kSrc + "/deploy/examples/benchmark-3dof.yaml";

std::string read_file(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

double number(const std::string& json, const std::string& key) {
  const std::regex re("\"" + key + "\": (-?[0-9.eE+-]+)");
  std::smatch m;
  if (!std::regex_search(json, m, re)) return std::nan("");
  return std::stod(m[1]);
}

std::filesystem::path fresh_dir(const std::string& name) {
  const auto d = std::filesystem::temp_directory_path() / (name + "_" + std::to_string(getpid()));
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

// A shell command in the background, its output in `log`.
pid_t spawn(const std::string& cmd, const std::filesystem::path& log) {
  const pid_t pid = fork();
  if (pid == 0) {
    const std::string full = cmd + " > '" + log.string() + "' 2>&1";
    execl("/bin/sh", "sh", "-c", full.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  return pid;
}

// Exit code, or -1 after `timeout` (the process is then killed).
int wait_for(pid_t pid, std::chrono::seconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    int status = 0;
    if (waitpid(pid, &status, WNOHANG) == pid) return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    if (std::chrono::steady_clock::now() > end) {
      kill(pid, SIGKILL);
      waitpid(pid, &status, 0);
      return -1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
}

// Benchmark case 1 with the example's specimen (plant.specimen x entries):
// the reference adds it to the frame at DOF 0.
// Liveness only (not accuracy): on a machine shared by several builds a
// lockstep peer can stall for seconds; the defaults (5 s, 20 s) are for rigs.
const std::string kPatient = " --set qos.step_timeout=30 --set qos.start_timeout=60";

const char* kReferenceArgs =
    " data/structures/benchmark_3dof_M_case1.mtx data/structures/benchmark_3dof_K.mtx"
    " data/ground_motions/RSN6_IMPVALL.I_I-ELC180-hor1.AT2 0.4 0.05 29.13 114.6 119000";

TEST(NumsubEndToEnd, Benchmark3dofMatchesIndependentReference) {
  const auto out = fresh_dir("marths_numsub_b3");
  const pid_t p = spawn(kBin + "/marths run " + kExample + " --out " + out.string() +
                            " --mode lockstep --no-progress --no-recorder --set test.domain_id=70"
                            " --set test.duration=25" + kPatient,
                        out / "run.log");
  ASSERT_EQ(wait_for(p, std::chrono::seconds(150)), 0) << read_file(out / "run.log");
  const std::string s = read_file(out / "summary.json");
  EXPECT_EQ(number(s, "steps_planned"), 25 * 1024 + 1);
  EXPECT_EQ(number(s, "steps_completed"), number(s, "steps_planned")) << s;
  EXPECT_NE(read_file(out / "numsub.log").find("matrix_market with 3 DOFs, modal damping"), std::string::npos);
  // The bounds and why: tests/integration/check_benchmark_3dof.py.
  const std::string check = "cd " + kSrc + " && /usr/bin/python3 tests/integration/check_benchmark_3dof.py " +
                            out.string() + kReferenceArgs;
  EXPECT_EQ(std::system(check.c_str()), 0);
  std::filesystem::remove_all(out);
}

// The offline reference mode: integrator.method cvode in lockstep, against the
// same scipy matrix-exponential solution, with a bound 1e-7 of the peak
// (measured 7.2e-8: CVODE restarts at every 1/1024 s output with rtol 1e-10,
// its error accumulates over the 25 600 restarts; ERK4's bound is 1e-6). And
// refused in realtime before any service starts, naming the field.
TEST(NumsubEndToEnd, CvodeReferenceModeLockstepOnly) {
  const auto out = fresh_dir("marths_numsub_cvode");
  const std::string cvode = " --set structure.integrator.method=cvode";
  const pid_t rt = spawn(kBin + "/marths run " + kExample + " --out " + out.string() +
                             " --mode realtime --no-progress --no-recorder --set test.domain_id=130" + cvode,
                         out / "realtime.log");
  EXPECT_NE(wait_for(rt, std::chrono::seconds(30)), 0);
  const std::string rlog = read_file(out / "realtime.log");
  EXPECT_NE(rlog.find("structure.integrator.method: cvode is the offline reference mode"), std::string::npos) << rlog;
  EXPECT_FALSE(std::filesystem::exists(out / "numsub.log")) << "a service started";
  // lease 5 s: liveliness only, on a machine shared with other builds.
  const pid_t p = spawn(kBin + "/marths run " + kExample + " --out " + out.string() +
                            " --mode lockstep --no-progress --no-recorder --set test.domain_id=130"
                            " --set test.duration=25 --set qos.lease=5" + kPatient + cvode,
                        out / "run.log");
  ASSERT_EQ(wait_for(p, std::chrono::seconds(200)), 0) << read_file(out / "run.log");
  const std::string s = read_file(out / "summary.json");
  EXPECT_EQ(number(s, "steps_completed"), 25 * 1024 + 1) << s;
  EXPECT_NE(read_file(out / "numsub.log").find("cvode (offline reference: BDF"), std::string::npos)
      << read_file(out / "numsub.log");
  const std::string check = "cd " + kSrc + " && /usr/bin/python3 tests/integration/check_benchmark_3dof.py " +
                            out.string() + kReferenceArgs + " 1e-7";
  EXPECT_EQ(std::system(check.c_str()), 0);
  std::filesystem::remove_all(out);
}

TEST(NumsubEndToEnd, TwoInterfacesTwoControllerPlantPairs) {
  // The first-story specimen (site 0) and a second one across the second
  // story (site 1): its drift is u1 - u0, so T = [-1 1] in x and the model
  // feels -r on floor 1 and +r on floor 2.
  const auto out = fresh_dir("marths_numsub_two");
  const std::string interfaces =
      "structure.interfaces=[{site: 0, dofs: [0], cartesian: [x]},"
      " {site: 1, dofs: [0, 1], transformation: [[-1, 1], [0, 0], [0, 0], [0, 0], [0, 0], [0, 0]]}]";
  const pid_t run = spawn(kBin + "/marths run " + kExample + " --out " + out.string() +
                              " --mode lockstep --no-progress --no-recorder --set test.domain_id=71"
                              " --set test.duration=5" + kPatient + " --set '" + interfaces + "'",
                          out / "run.log");
  // Site 1's controller and plant load the launcher's resolved definition,
  // as a second lab would load the same file.
  const auto resolved = out / "test.yaml";
  for (int i = 0; i < 200 && !std::filesystem::exists(resolved); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  ASSERT_TRUE(std::filesystem::exists(resolved)) << read_file(out / "run.log");
  std::this_thread::sleep_for(std::chrono::milliseconds(200));  // written whole
  const std::string site1 = " --test " + resolved.string() + " --mode lockstep --set test.site=1";
  const pid_t c1 = spawn(kBin + "/marths-controller" + site1, out / "controller1.log");
  const pid_t p1 = spawn(kBin + "/marths-plant" + site1, out / "plant1.log");
  const int run_rc = wait_for(run, std::chrono::seconds(120));
  const int c1_rc = wait_for(c1, std::chrono::seconds(30));
  const int p1_rc = wait_for(p1, std::chrono::seconds(30));
  EXPECT_EQ(run_rc, 0) << read_file(out / "run.log") << read_file(out / "numsub.log");
  EXPECT_EQ(c1_rc, 0) << read_file(out / "controller1.log");
  EXPECT_EQ(p1_rc, 0) << read_file(out / "plant1.log");
  const std::string s = read_file(out / "summary.json");
  EXPECT_EQ(number(s, "steps_planned"), 5 * 1024 + 1);
  EXPECT_EQ(number(s, "steps_completed"), number(s, "steps_planned")) << s;
  const std::string nlog = read_file(out / "numsub.log");
  EXPECT_NE(nlog.find("2 interface(s)"), std::string::npos) << nlog;
  EXPECT_NE(nlog.find("serving site(s) 0, 1"), std::string::npos) << nlog;
  EXPECT_NE(nlog.find("done after 5121 of 5121"), std::string::npos) << nlog;
  EXPECT_NE(read_file(out / "controller1.log").find("done after 5121 of 5121"), std::string::npos)
      << read_file(out / "controller1.log");
  std::filesystem::remove_all(out);
}

}  // namespace
