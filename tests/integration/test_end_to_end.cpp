// The paper example end to end over real DDS: `marths run` starts numsub,
// controller and plant as processes on loopback, each run in its own domain.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include <hdf5.h>

#include "services/recorder/record_reader.hpp"

namespace {

const std::string kBin = MARTHS_BIN_DIR;
const std::string kExample = std::string(MARTHS_SOURCE_DIR) + "/deploy/examples/paper-sdof.yaml";

struct Result {
  int exit_code = -1;
  std::string output;
};

// A shell command's exit code and output (stdout and stderr).
Result shell(const std::string& cmd) {
  Result r;
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return r;
  char buf[4096];
  while (fgets(buf, sizeof buf, p)) r.output += buf;
  const int status = pclose(p);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

Result run(const std::string& args) { return shell(kBin + "/marths run " + args); }

std::string read_file(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The value of a top-level number in summary.json (a small, fixed format).
double number(const std::string& json, const std::string& key) {
  const std::regex re("\"" + key + "\": (-?[0-9.eE+-]+)");
  std::smatch m;
  if (!std::regex_search(json, m, re)) return std::nan("");
  return std::stod(m[1]);
}

std::filesystem::path fresh_dir(const std::string& name) {
  const auto d = std::filesystem::temp_directory_path() / (name + "_" + std::to_string(getpid()));
  std::filesystem::remove_all(d);
  return d;
}

TEST(EndToEnd, PaperExampleLockstep) {
  const auto out = fresh_dir("marths_e2e_lockstep");
  const Result r = run(kExample + " --out " + out.string() + " --mode lockstep --no-progress --set test.domain_id=51");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string s = read_file(out / "summary.json");
  const double planned = number(s, "steps_planned");
  EXPECT_EQ(number(s, "steps_completed"), planned);
  // RSN6 El Centro: 5372 points at 0.01 s = 53.71 s at 1024 Hz, plus step 0.
  EXPECT_EQ(planned, std::floor(53.71 * 1024 + 1e-9) + 1);
  // The uncompensated band of the issue (paper: 9.1429 %).
  const double rms = number(s, "rms_error_pct");
  EXPECT_GE(rms, 7.0);
  EXPECT_LE(rms, 12.0);
  // The emulated actuator lags by about 14.4 ms at 1 Hz (its transfer function).
  const double j1 = number(s, "j1_delay_ms");
  EXPECT_GT(j1, 12.0);
  EXPECT_LT(j1, 17.0);
  EXPECT_NE(s.find("\"mode\": \"lockstep\""), std::string::npos);
  // Lockstep is reliable end to end: nothing lost, no index gaps.
  const nlohmann::json j = nlohmann::json::parse(s);
  EXPECT_EQ(j["samples_lost"]["Target"]["offered"], 0) << s;
  EXPECT_EQ(j["samples_lost"]["Target"]["requested"], 0) << s;
  EXPECT_TRUE(j["samples_lost"]["Target"].contains("samples_written")) << s;
  EXPECT_EQ(j["index_gaps"], nlohmann::json({{"ActuatorCommand", 0}, {"DaqSample", 0}, {"Restoring", 0}, {"Target", 0}}))
      << s;

  // timeseries.csv: a header and one row per step, recomputed here.
  std::ifstream csv(out / "timeseries.csv");
  std::string header;
  std::getline(csv, header);
  EXPECT_EQ(header.rfind("t,x_target_0,", 0), 0u) << header;
  double num = 0, den = 0;
  std::size_t rows = 0;
  for (std::string line; std::getline(csv, line); ++rows) {
    std::stringstream ls(line);
    std::vector<double> v;
    for (std::string cell; std::getline(ls, cell, ',');) v.push_back(std::stod(cell));
    ASSERT_EQ(v.size(), 19u);
    num += (v[7] - v[1]) * (v[7] - v[1]);
    den += v[1] * v[1];
  }
  EXPECT_EQ(static_cast<double>(rows), planned);
  EXPECT_NEAR(std::sqrt(num / den) * 100, rms, 1e-3);

  // And independently with numpy, where Debian's python3-numpy is there.
  if (std::system("/usr/bin/python3 -c 'import numpy' 2>/dev/null") == 0) {
    const std::string check = "/usr/bin/python3 " + std::string(MARTHS_SOURCE_DIR) +
                              "/tests/integration/check_run.py " + out.string();
    EXPECT_EQ(std::system(check.c_str()), 0);
  }
  std::filesystem::remove_all(out);
}

TEST(EndToEnd, RealtimeShortRunCompletes) {
  // Timing is not asserted here (BENCHMARKS.md has the numbers); only that
  // the realtime loop runs the test to the end and reports its loop.
  const auto out = fresh_dir("marths_e2e_realtime");
  const Result r = run(kExample + " --out " + out.string() +
                       " --mode realtime --no-progress --set test.domain_id=52 --set test.duration=3"
                       " --set rates.control=2048 --set controller.target_late_hold=60s");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string s = read_file(out / "summary.json");
  EXPECT_EQ(number(s, "steps_completed"), number(s, "steps_planned"));
  EXPECT_EQ(number(s, "steps_planned"), 3 * 1024 + 1);
  const nlohmann::json j = nlohmann::json::parse(s);
  EXPECT_TRUE(j["loops"]["controller"].contains("cycles")) << s;
  // Where the ticks went: every tick of each loop filed in each phase, the
  // received samples' delivery, figures in order (values not asserted).
  for (const char* loop : {"controller", "plant"}) {
    SCOPED_TRACE(loop);
    ASSERT_TRUE(j["loops"][loop].contains("breakdown")) << s;
    const auto& b = j["loops"][loop]["breakdown"];
    const auto cycles = j["loops"][loop]["cycles"].get<std::uint64_t>();
    EXPECT_GT(cycles, 0u);
    for (const char* phase : {"read_us", "compute_us", "write_us", "wake_late_us"}) {
      SCOPED_TRACE(phase);
      const auto n = b[phase]["count"].get<std::uint64_t>();
      EXPECT_LE(n, cycles + 1);
      EXPECT_GE(n + 1, cycles);
      EXPECT_LE(b[phase]["p50"].get<double>(), b[phase]["p99"].get<double>());
      EXPECT_LE(b[phase]["p99"].get<double>(), b[phase]["max"].get<double>() + 1.0);
    }
    const char* received = std::string(loop) == "controller" ? "DaqSample" : "ActuatorCommand";
    ASSERT_TRUE(b["delivery_us"].contains(received)) << b.dump();
    EXPECT_GT(b["delivery_us"][received]["count"].get<std::uint64_t>(), cycles / 2);
    // A tick that ran late skips one period or more.
    EXPECT_LE(b["overran_ticks"].get<std::uint64_t>(), j["loops"][loop]["overruns"].get<std::uint64_t>());
    const auto& slow = b["slowest_tick_us"];
    EXPECT_LE(slow["read"].get<double>() + slow["compute"].get<double>() + slow["write"].get<double>(),
              slow["total"].get<double>() + 1e-3);
  }
  EXPECT_TRUE(j["loops"]["controller"]["breakdown"]["delivery_us"].contains("Target"));
  EXPECT_NE(r.output.find("loop controller tick p50/p99/max us: wake-up late "), std::string::npos) << r.output;
  // The same in record.mat (LoopBreakdown), where Debian's python3-h5py is there.
  if (std::system("/usr/bin/python3 -c 'import h5py' 2>/dev/null") == 0) {
    const std::string check = "/usr/bin/python3 " + std::string(MARTHS_SOURCE_DIR) +
                              "/tests/integration/check_breakdown.py " + out.string();
    EXPECT_EQ(std::system(check.c_str()), 0);
  }
  std::filesystem::remove_all(out);
}

TEST(EndToEnd, BadInputStopsBeforeAnythingStarts) {
  const auto out = fresh_dir("marths_e2e_bad");
  Result r = run(kExample + " --out " + out.string() + " --set structure.stifness=1");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("structure.stifness"), std::string::npos) << r.output;

  // A truncated record: the error names the file and what is missing.
  std::filesystem::create_directories(out);
  const auto at2 = out / "short.AT2";
  {
    std::ifstream in(std::string(MARTHS_DATA_DIR) + "/ground_motions/I-ELC180.AT2");
    std::ofstream o(at2);
    std::string line;
    for (int i = 0; i < 30 && std::getline(in, line); ++i) o << line << "\n";
  }
  r = run(kExample + " --out " + out.string() + " --set ground_motion.file=" + at2.string());
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("short.AT2"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("marths-numsub"), std::string::npos) << "no service should have started:\n" << r.output;
  std::filesystem::remove_all(out);
}

TEST(EndToEnd, CommandPastALimitHoldsRampsToRestAndSaysSo) {
  // 60 % El Centro asks the box for about 0.2 m in x: the controller refuses
  // the first command past the Table 1 limit (50.8 mm), holds, ramps the
  // actuators to rest, and the test ends with a message naming the limit.
  const auto out = fresh_dir("marths_e2e_limit");
  const Result r = run(kExample + " --out " + out.string() +
                       " --no-progress --set test.domain_id=53 --set test.duration=8 --set ground_motion.scale=0.6");
  EXPECT_NE(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("interlock"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("past its limit"), std::string::npos) << r.output;
  const std::string s = read_file(out / "summary.json");
  EXPECT_NE(s.find("\"code\": \"interlock\""), std::string::npos) << "the Event is in the summary:\n" << s;
  const std::string log = read_file(out / "controller.log");
  EXPECT_NE(log.find("ramped to rest"), std::string::npos) << log;
  // The commands after the trip: no step larger than the ramp allows
  // (5 mm/s at 4096 Hz: 1.2 um per tick), read from the record.
  if (std::system("/usr/bin/python3 -c 'import h5py' 2>/dev/null") == 0) {
    const std::string check =
        "/usr/bin/python3 -c \"import h5py, numpy as np, sys; f = h5py.File(sys.argv[1], 'r'); "
        "c = np.array(f['ActuatorCommand/stroke_cmd']); c = c if c.shape[-1] == 6 else c.T; "
        "d = np.abs(np.diff(c[-3000:], axis=0)).max(); print('max step in the last 3000 commands', d); "
        "sys.exit(0 if d < 2e-6 and np.abs(c[-1]).max() < 1e-9 else 1)\" " + (out / "record.mat").string();
    EXPECT_EQ(std::system(check.c_str()), 0);
  }
  std::filesystem::remove_all(out);
}

// A calibration pattern short enough for the suite (28 + 8 poses, 0.8 s
// each, ~30 s of the test's time in lockstep); `marths calibrate` without
// these sets runs the paper's 60 + 30 poses of 2 s.
const std::string kCalibrationSets =
    " --set test.domain_id=207 --set calibration.fit_poses=20 --set calibration.validation_poses=8"
    " --set calibration.ramp=0.3 --set calibration.settle=0.5";

int calibrate(const std::string& args, std::string* output) {
  const Result r = shell(kBin + "/marths calibrate " + kExample + " " + args + kCalibrationSets + " --no-progress");
  *output += r.output;
  return r.exit_code;
}

// Paper 3.3 ii, asserted on the figures themselves.
void expect_paper_bounds(const nlohmann::json& s, const std::string& context) {
  const auto& a = s["after"];
  EXPECT_LT(a["command"]["max_translation_mm"].get<double>(), 0.25) << context;
  EXPECT_LT(a["command"]["max_rotation_deg"].get<double>(), 0.05) << context;
  EXPECT_LT(a["measurement"]["max_translation_mm"].get<double>(), 0.2) << context;
  EXPECT_LT(a["measurement"]["max_rotation_deg"].get<double>(), 0.03) << context;
  EXPECT_EQ(a["forward_failures"].get<int>(), 0) << context;
  EXPECT_EQ(s["validation_poses"].get<int>(), 8) << context;
  EXPECT_EQ(s["fit_poses"].get<int>(), 20) << context;
  EXPECT_TRUE(s["within_bounds"].get<bool>()) << context;
  // The nominal geometry is clearly worse: the fit did something.
  EXPECT_GT(s["before"]["command"]["max_translation_mm"].get<double>(),
            3.0 * a["command"]["max_translation_mm"].get<double>()) << context;
}

// A pass's ReferencePose as an instrument's export would give it: the
// instrument's clock `clock_offset` s ahead of the test's, mm and deg.
void write_instrument_log(const std::filesystem::path& record, const std::filesystem::path& csv, double clock_offset) {
  const marths::recorder::RecordReader r(record);
  const auto time = r.doubles("ReferencePose", "time", 1);
  const auto pose = r.doubles("ReferencePose", "pose", 6);
  ASSERT_GT(time.size(), 100u) << record;
  std::ofstream out(csv);
  out << "# exported by the test from " << record.string() << "\n"
      << "time [s], x [mm], y [mm], z [mm], rx [deg], ry [deg], rz [deg]\n";
  char line[512];
  for (std::size_t k = 0; k < time.size(); ++k) {
    const double* q = &pose[6 * k];
    std::snprintf(line, sizeof line, "%.9f, %.17g, %.17g, %.17g, %.17g, %.17g, %.17g\n", time[k] + clock_offset,
                  q[0] * 1e3, q[1] * 1e3, q[2] * 1e3, q[3] * 180.0 / M_PI, q[4] * 180.0 / M_PI, q[5] * 180.0 / M_PI);
    out << line;
  }
}

// Overwrites one value of row `row` of /ReferencePose/`column` in a record.
template <typename T>
void poke(const std::filesystem::path& record, const std::string& column, hsize_t row, hsize_t col, T value,
          hid_t mem_type) {
  const hid_t f = H5Fopen(record.string().c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  ASSERT_GE(f, 0) << record;
  const hid_t d = H5Dopen2(f, ("ReferencePose/" + column).c_str(), H5P_DEFAULT);
  ASSERT_GE(d, 0) << column;
  const hid_t space = H5Dget_space(d);
  const int rank = H5Sget_simple_extent_ndims(space);
  const hsize_t start[2] = {row, col}, count[2] = {1, 1};
  H5Sselect_hyperslab(space, H5S_SELECT_SET, start, nullptr, count, nullptr);
  const hid_t mem = H5Screate_simple(rank, count, nullptr);
  EXPECT_GE(H5Dwrite(d, mem_type, mem, space, H5P_DEFAULT, &value), 0) << column;
  H5Sclose(mem);
  H5Sclose(space);
  H5Dclose(d);
  H5Fclose(f);
}

TEST(EndToEnd, CalibrateOverDdsThenFromAnInstrumentLogThenRun) {
  // Paper 3.3 ii through the operator's command: the pattern runs through
  // the loop over DDS (marths-excite, controller, plant, recorder), the fit
  // on the record; the emulated instrument is the reference.
  const auto out = fresh_dir("marths_e2e_calibrate");
  std::string o1;
  ASSERT_EQ(calibrate("--out " + (out / "emulated").string(), &o1), 0) << o1;
  const auto s1 = nlohmann::json::parse(read_file(out / "emulated" / "summary.json"));
  expect_paper_bounds(s1, o1);
  EXPECT_EQ(s1["reference"], "emulator");
  EXPECT_EQ(s1["passes"]["fit"]["reference_refused"].get<int>(), 0);
  EXPECT_EQ(s1["passes"]["fit"]["instruments"].get<std::string>().rfind("k600-emulated", 0), 0u) << o1;
  EXPECT_NE(o1.find("after   command"), std::string::npos) << o1;

  // ReferencePose rows with bad fields are refused by the fit, counted,
  // never used: the first calibration's records with three rows spoiled
  // (another definition's hash and a pose 5 mm off, a non-finite pose, no
  // accuracy), fitted again offline (--refit).
  {
    const auto tampered = out / "tampered";
    std::filesystem::copy(out / "emulated", tampered, std::filesystem::copy_options::recursive);
    const auto rec = tampered / "fit" / "record.mat";
    const hsize_t rows = marths::recorder::RecordReader(rec).rows("ReferencePose", "time");
    ASSERT_GT(rows, 1000u);
    const auto hash = marths::recorder::RecordReader(rec).u64("ReferencePose", "test_hash");
    const auto pose = marths::recorder::RecordReader(rec).doubles("ReferencePose", "pose", 6);
    poke<std::uint64_t>(rec, "test_hash", rows / 3, 0, hash[rows / 3] ^ 1u, H5T_NATIVE_UINT64);
    poke<double>(rec, "pose", rows / 3, 0, pose[6 * (rows / 3)] + 5e-3, H5T_NATIVE_DOUBLE);
    poke<double>(rec, "pose", rows / 2, 2, std::nan(""), H5T_NATIVE_DOUBLE);
    poke<double>(rec, "accuracy_translation", 2 * rows / 3, 0, 0.0, H5T_NATIVE_DOUBLE);
    std::string o;
    ASSERT_EQ(calibrate("--out " + tampered.string() + " --refit", &o), 0) << o;
    const auto st = nlohmann::json::parse(read_file(tampered / "summary.json"));
    EXPECT_EQ(st["passes"]["fit"]["reference_refused"].get<int>(), 3) << o;
    EXPECT_EQ(st["passes"]["fit"]["reference_samples"].get<int>(),
              s1["passes"]["fit"]["reference_samples"].get<int>() - 3) << o;
    EXPECT_NE(o.find("1 ReferencePose sample(s) refused: of another test definition"), std::string::npos) << o;
    EXPECT_NE(o.find("1 ReferencePose sample(s) refused: pose not finite"), std::string::npos) << o;
    EXPECT_NE(o.find("1 ReferencePose sample(s) refused: accuracy not finite and > 0"), std::string::npos) << o;
    expect_paper_bounds(st, o);
  }

  // The same box with a rig's instrument instead: the emulator's reference
  // off, the poses of the first calibration's records exported as the
  // instrument's logs (its clock 100 s ahead, undone by time_offset),
  // published by marths-instrument and matched to the holds by time.
  write_instrument_log(out / "emulated" / "fit" / "record.mat", out / "fit.csv", 100.0);
  write_instrument_log(out / "emulated" / "validation" / "record.mat", out / "validation.csv", 100.0);
  std::string o2;
  ASSERT_EQ(calibrate("--out " + (out / "instrument").string() + " --instrument-log " + (out / "fit.csv").string() +
                          " --validation-log " + (out / "validation.csv").string() +
                          " --set instrument.time_offset=-100 --set instrument.id=k600",
                      &o2),
            0)
      << o2;
  const auto s2 = nlohmann::json::parse(read_file(out / "instrument" / "summary.json"));
  expect_paper_bounds(s2, o2);
  EXPECT_EQ(s2["reference"], "instrument log");
  EXPECT_EQ(s2["passes"]["fit"]["instruments"].get<std::string>().rfind("k600 (", 0), 0u) << o2;
  EXPECT_EQ(s2["passes"]["fit"]["reference_samples"], s1["passes"]["fit"]["reference_samples"]);
  // The same references at the same times: the same fit, to the csv's rounding.
  for (const char* e : {"command", "measurement"})
    for (const char* f : {"max_translation_mm", "max_rotation_deg"})
      EXPECT_NEAR(s2["after"][e][f].get<double>(), s1["after"][e][f].get<double>(), 1e-6) << e << " " << f;

  // The controller loads the file and the example still runs within the band.
  const Result r = run(kExample + " --out " + (out / "run").string() +
                       " --no-progress --set test.domain_id=54 --set test.duration=10"
                       " --set controller.calibration=" + (out / "instrument" / "calibration.yaml").string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string s = read_file(out / "run" / "summary.json");
  EXPECT_EQ(number(s, "steps_completed"), number(s, "steps_planned"));
  EXPECT_GE(number(s, "rms_error_pct"), 7.0);
  EXPECT_LE(number(s, "rms_error_pct"), 12.0);
  std::filesystem::remove_all(out);
}

TEST(EndToEnd, CalibrateRefusesABadInstrumentLog) {
  // A bad row stops the calibration before anything moves, naming the file,
  // the line and the column.
  const auto out = fresh_dir("marths_e2e_calibrate_badlog");
  std::filesystem::create_directories(out);
  {
    std::ofstream f(out / "bad.csv");
    f << "time [s], x [mm], y [mm], z [mm], rx [deg], ry [deg], rz [deg]\n"
         "0.0, 0, 0, 0, 0, 0, 0\n"
         "0.01, 0, nan, 0, 0, 0, 0\n";
  }
  std::string o;
  EXPECT_NE(calibrate("--out " + (out / "cal").string() + " --instrument-log " + (out / "bad.csv").string() +
                          " --set test.domain_id=208",
                      &o),
            0);
  EXPECT_NE(o.find((out / "bad.csv").string() + ":3: column 3 (y): 'nan' is not finite"), std::string::npos) << o;
  EXPECT_FALSE(std::filesystem::exists(out / "cal" / "calibration.yaml"));
  std::filesystem::remove_all(out);
}

// ---- a rig whose instrument only logs ------------------------------------
// The box behind plant.model udp is marths-rig, started by the test for each
// pass as a lab's target would be, with its emulated K600 beside it: the
// true pose within the instrument's accuracy, logged to a csv on its own
// clock (which this test sets far from the test's) while the rig moves. The
// passes run with no instrument on DDS; the fit and the validation are done
// afterwards from the records and the logs.
const std::string kUdpExample = std::string(MARTHS_SOURCE_DIR) + "/deploy/examples/paper-sdof-udp.yaml";
const std::string kRigSets =
    " --set plant.udp.target=127.0.0.1:25470 --set plant.udp.local_port=25471 --set plant.udp.start_rig=false";
// One domain for its runs, one after another: that of
// CalibrateRefusesABadInstrumentLog, which refuses before any DDS starts
// (test.domain_id is 0..230: Cyclone's default ports).
constexpr int kRigDomain = 208;
const std::string kPatternSets =
    " --set calibration.fit_poses=20 --set calibration.validation_poses=8 --set calibration.ramp=0.3"
    " --set calibration.settle=0.5";

// marths-rig in the background (its output to `log`), its instrument
// logging to `csv` with its clock reading `clock` s at the rig's start.
pid_t start_rig(const std::filesystem::path& csv, double clock, const std::filesystem::path& log) {
  const std::string cmd = "exec " + kBin + "/marths-rig --test " + kUdpExample + " --mode lockstep" + kRigSets +
                          " --instrument-log " + csv.string() + " --instrument-clock " + std::to_string(clock) +
                          " > " + log.string() + " 2>&1";
  const pid_t pid = fork();
  if (pid == 0) {
    execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  return pid;
}

int stop_rig(pid_t pid) {
  kill(pid, SIGTERM);
  int status = 0;
  waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// The true offset of the rig's instrument clock, as the rig reports it.
double rig_offset(const std::string& rig_log) {
  std::smatch m;
  if (!std::regex_search(rig_log, m, std::regex("the test's time = its clock \\+ (-?[0-9.]+) s"))) return std::nan("");
  return std::stod(m[1]);
}

// One pass through the loop with the rig and its instrument; the offset.
double rig_pass(const std::filesystem::path& out, const std::string& pass, double clock, int domain) {
  const auto csv = out / (pass + ".csv"), log = out / ("rig-" + pass + ".log");
  const pid_t rig = start_rig(csv, clock, log);
  const Result r = shell(kBin + "/marths calibrate " + kUdpExample + " --out " + (out / "cal").string() + kRigSets +
                         kPatternSets + " --no-progress --pass " + pass + " --set test.domain_id=" + std::to_string(domain));
  const int rig_rc = stop_rig(rig);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(rig_rc, 0) << read_file(log);
  EXPECT_NE(r.output.find("the " + pass + " pass is recorded in"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("next: export the instrument's log"), std::string::npos) << r.output;
  // No instrument on DDS: nothing but the DAQ to go by.
  const marths::recorder::RecordReader rec(out / "cal" / pass / "record.mat");
  EXPECT_TRUE(!rec.has_table("ReferencePose") || rec.rows("ReferencePose", "time") == 0);
  return rig_offset(read_file(log));
}

// The offline step; the instrument's clock offset estimated from the record
// unless `offset` says otherwise.
Result offline(const std::filesystem::path& dir, const std::string& args, const std::string& offset = "auto") {
  return shell(kBin + "/marths calibrate " + kUdpExample + " --out " + dir.string() + kRigSets + kPatternSets +
               " --no-progress --refit --set instrument.time_offset=" + offset + " " + args);
}

void expect_time_match(const nlohmann::json& tm, double truth, const std::string& context) {
  const double offset = tm["offset_s"].get<double>(), known = tm["known_to_s"].get<double>();
  EXPECT_NEAR(offset, truth, 1e-3) << context;                 // a millisecond, of 1000 s
  EXPECT_LE(std::abs(offset - truth), known + 1e-4) << context;  // the stated uncertainty holds
  EXPECT_LT(known, 2e-3) << context;
  EXPECT_FALSE(tm["given"].get<bool>()) << context;
  EXPECT_LT(tm["rms_residual_mm"].get<double>(), 1.0) << context;
}

TEST(EndToEnd, CalibrateARigWhoseInstrumentOnlyLogs) {
  const auto out = fresh_dir("marths_e2e_calibrate_rig");
  std::filesystem::create_directories(out);
  // 1. The fit pass (the validation poses, then the fitting poses).
  const double fit_truth = rig_pass(out, "fit", 1000.0, kRigDomain);
  ASSERT_TRUE(std::isfinite(fit_truth));
  ASSERT_FALSE(std::filesystem::exists(out / "cal" / "calibration.yaml"));
  // 2. The fit offline, the log placed on the record's clock by the record.
  const Result f = offline(out / "cal", "--instrument-log " + (out / "fit.csv").string());
  ASSERT_EQ(f.exit_code, 0) << f.output;
  EXPECT_NE(f.output.find("fitted, not validated yet"), std::string::npos) << f.output;
  const auto s1 = nlohmann::json::parse(read_file(out / "cal" / "summary.json"));
  EXPECT_FALSE(s1["validated"].get<bool>());
  EXPECT_FALSE(s1.contains("within_bounds"));
  EXPECT_EQ(s1["fit_poses"].get<int>(), 20);
  expect_time_match(s1["passes"]["fit"]["time_match"], fit_truth, f.output);
  EXPECT_EQ(s1["passes"]["fit"]["poses_measured"].get<int>(), 28);
  const std::string fitted = read_file(out / "cal" / "calibration.yaml");
  // 3. The validation poses through that file, on a rig and a clock of their own.
  const double val_truth = rig_pass(out, "validation", 5000.25, kRigDomain);
  ASSERT_TRUE(std::isfinite(val_truth));
  // 4. Fit and validation offline: the paper's bounds.
  const Result v = offline(out / "cal", "--instrument-log " + (out / "fit.csv").string() + " --validation-log " +
                                            (out / "validation.csv").string());
  ASSERT_EQ(v.exit_code, 0) << v.output;
  const auto s2 = nlohmann::json::parse(read_file(out / "cal" / "summary.json"));
  expect_paper_bounds(s2, v.output);
  EXPECT_TRUE(s2["validated"].get<bool>());
  EXPECT_EQ(s2["reference"], "instrument log");
  expect_time_match(s2["passes"]["fit"]["time_match"], fit_truth, v.output);
  expect_time_match(s2["passes"]["validation"]["time_match"], val_truth, v.output);
  EXPECT_EQ(read_file(out / "cal" / "calibration.yaml"), fitted) << "validated through the very file it ran through";

  // Refused, naming the file, writing nothing:
  auto only_fit = [&](const std::string& name) {
    const auto d = out / name;
    std::filesystem::create_directories(d);
    std::filesystem::copy(out / "cal" / "fit", d / "fit", std::filesystem::copy_options::recursive);
    return d;
  };
  // a log that does not cover the pass (the instrument stopped half way);
  {
    const auto d = only_fit("short_log");
    const std::string full = read_file(out / "fit.csv");
    std::ofstream(out / "half.csv") << full.substr(0, full.find('\n', full.size() / 2) + 1);
    const Result r = offline(d, "--instrument-log " + (out / "half.csv").string());
    EXPECT_NE(r.exit_code, 0) << r.output;
    EXPECT_NE(r.output.find((out / "half.csv").string() + ": covers the test's"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("to 27 of 28 are not in it"), std::string::npos) << r.output;
    EXPECT_FALSE(std::filesystem::exists(d / "calibration.yaml"));
    EXPECT_FALSE(std::filesystem::exists(d / "summary.json"));
  }
  // a time offset given by the operator that puts the rows outside the holds
  // (0, the default, would too: the instrument's clock is 1000 s off);
  {
    const auto d = only_fit("wrong_offset");
    const Result r = offline(d, "--instrument-log " + (out / "fit.csv").string(), std::to_string(fit_truth + 0.3));
    EXPECT_NE(r.exit_code, 0) << r.output;
    EXPECT_NE(r.output.find("instrument.time_offset"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("more than a quarter of a hold"), std::string::npos) << r.output;
    EXPECT_FALSE(std::filesystem::exists(d / "calibration.yaml"));
    const Result z = offline(d, "--instrument-log " + (out / "fit.csv").string(), "0");
    EXPECT_NE(z.exit_code, 0) << z.output;
    EXPECT_NE(z.output.find("set instrument.time_offset="), std::string::npos) << z.output;
    EXPECT_NE(z.output.find(" or auto"), std::string::npos) << z.output;
    EXPECT_FALSE(std::filesystem::exists(d / "calibration.yaml"));
  }
  // a record that is not a calibration pass (a test's run);
  {
    const auto d = out / "not_a_pass";
    const Result run_r = run(kExample + " --out " + (d / "fit").string() +
                             " --mode lockstep --no-progress --set test.domain_id=" + std::to_string(kRigDomain) + " --set test.duration=1");
    ASSERT_EQ(run_r.exit_code, 0) << run_r.output;
    const Result r = offline(d, "--instrument-log " + (out / "fit.csv").string());
    EXPECT_NE(r.exit_code, 0) << r.output;
    EXPECT_NE(r.output.find((d / "fit" / "test.yaml").string() + ": calibration.pass is 'none'"), std::string::npos)
        << r.output;
    EXPECT_FALSE(std::filesystem::exists(d / "calibration.yaml"));
  }
  // and before anything moves: a validation pass with nothing fitted, a pass given a log.
  {
    const Result r = shell(kBin + "/marths calibrate " + kUdpExample + " --out " + (out / "nothing").string() + kRigSets +
                           " --no-progress --pass validation --set test.domain_id=" + std::to_string(kRigDomain));
    EXPECT_NE(r.exit_code, 0) << r.output;
    EXPECT_NE(r.output.find("calibration.yaml: no calibration to validate"), std::string::npos) << r.output;
    EXPECT_FALSE(std::filesystem::exists(out / "nothing" / "validation"));
    const Result l = shell(kBin + "/marths calibrate " + kUdpExample + " --out " + (out / "nothing").string() +
                           kRigSets + " --no-progress --pass fit --instrument-log " + (out / "fit.csv").string());
    EXPECT_NE(l.exit_code, 0) << l.output;
    EXPECT_NE(l.output.find("--pass moves the rig with no instrument on DDS"), std::string::npos) << l.output;
    EXPECT_FALSE(std::filesystem::exists(out / "nothing" / "fit"));
  }
  std::filesystem::remove_all(out);
}

TEST(EndToEnd, KinematicsCommandRoundTrip) {
  // ik then fk through the operator's command: the pose comes back.
  FILE* p = popen((kBin + "/marths kinematics ik --json 0.012 -0.004 0.002 0.01 -0.02 0.015").c_str(), "r");
  ASSERT_NE(p, nullptr);
  char buf[4096] = {};
  ASSERT_NE(fgets(buf, sizeof buf, p), nullptr);
  pclose(p);
  const std::string ik(buf);
  std::smatch m;
  ASSERT_TRUE(std::regex_search(ik, m, std::regex("\"strokes\": ?\\[([^\\]]*)\\]"))) << ik;
  std::string strokes = m[1];
  std::replace(strokes.begin(), strokes.end(), ',', ' ');
  p = popen((kBin + "/marths kinematics fk --json " + strokes).c_str(), "r");
  ASSERT_NE(p, nullptr);
  ASSERT_NE(fgets(buf, sizeof buf, p), nullptr);
  pclose(p);
  const std::string fk(buf);
  ASSERT_TRUE(std::regex_search(fk, m, std::regex("\"pose\": ?\\[([^\\]]*)\\]"))) << fk;
  std::stringstream ss{m[1].str()};
  const double expected[6] = {0.012, -0.004, 0.002, 0.01, -0.02, 0.015};
  for (double e : expected) {
    double v = 0;
    char comma;
    ss >> v;
    ss >> comma;
    EXPECT_NEAR(v, e, 1e-8) << fk;  // strokes printed to 9 significant digits
  }
}

}  // namespace
