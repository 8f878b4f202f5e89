#include "services/marths/calibrate/calibration.hpp"
#include "services/marths/calibrate/time_match.hpp"
#include "tests/unit/quasi_static_driver.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cstdint>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>

namespace marths::calibrate {
namespace {

constexpr double kDt = 1.0 / 1024.0;
constexpr double kDeg = std::numbers::pi / 180.0;
// Paper bounds (3.3 ii).
constexpr double kCmdT = 0.25e-3, kCmdR = 0.05 * kDeg;
constexpr double kMeasT = 0.20e-3, kMeasR = 0.03 * kDeg;
const std::string kPins = std::string(MARTHS_DATA_DIR) + "/lbcb/small_lbcb_pin_positions_in.txt";

constexpr int kFitPoses = 60;
constexpr int kValidationPoses = 30;

void print(const char* what, const Evaluation& e) {
  std::printf(
      "%-6s command: max %.4f mm %.4f deg, rms %.4f mm %.4f deg | measurement: max %.4f mm "
      "%.4f deg, rms %.4f mm %.4f deg (%d FK failures)\n",
      what, e.command.max_translation * 1e3, e.command.max_rotation / kDeg,
      e.command.rms_translation * 1e3, e.command.rms_rotation / kDeg,
      e.measurement.max_translation * 1e3, e.measurement.max_rotation / kDeg,
      e.measurement.rms_translation * 1e3, e.measurement.rms_rotation / kDeg,
      e.forward_failures);
}

// One calibration campaign for the whole suite: it is the expensive part.
class CalibrationCampaign : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const auto t0 = std::chrono::steady_clock::now();
    nominal_ = new Calibration;
    nominal_->actuators = lbcb::load_pin_file(kPins);
    nominal_->string_pots = lbcb::string_pots_along_axes(nominal_->actuators);
    // As built: pin errors 3 mm std, seed 1 (actuators) and 2 (string pots).
    const plant::LbcbPlantParams p = plant::LbcbPlantParams::small_lbcb(kPins, 0.003, 1);
    plant_ = new plant::LbcbPlant(p, kDt);
    driver_ = new QuasiStaticDriver(*plant_, DriverOptions{});

    const lbcb::LbcbKinematics kin(nominal_->actuators, nominal_->string_pots);
    const auto range = default_pattern_range();
    const auto fit_pattern = random_pattern(kFitPoses, range, 11, kin, p.capacity);
    const auto val_pattern = random_pattern(kValidationPoses, range, 12, kin, p.capacity);

    before_ = new Evaluation(evaluate(*driver_, val_pattern, *nominal_));
    const std::vector<Sample> samples = driver_->run(fit_pattern, nominal_->actuators);
    max_speed_ = 0.0;
    for (const Sample& s : samples) max_speed_ = std::max(max_speed_, s.residual_speed);
    FitOptions fo;
    fo.frame_stiffness = p.frame_stiffness;
    fitted_ = new Calibration(fit_calibration(*nominal_, samples, fo, &pots_, &acts_));
    after_ = new Evaluation(evaluate(*driver_, val_pattern, *fitted_));
    // The alternative: fit the actuators to the true lengths LVDT − f/k_frame.
    fo.subtract_frame_yield = true;
    Calibration alt = *fitted_;
    alt.actuators = fit_actuators(nominal_->actuators, samples, fo);
    after_frame_ = new Evaluation(evaluate(*driver_, val_pattern, alt));
    // Pin recovery, for the report.
    for (int i = 0; i < lbcb::kLegs; ++i) {
      pin_err_act_ = std::max({pin_err_act_, (fitted_->actuators.fixed[i] - p.actuators.fixed[i]).norm(),
                               (fitted_->actuators.platform[i] - p.actuators.platform[i]).norm()});
      pin_err_pot_ = std::max({pin_err_pot_, (fitted_->string_pots.fixed[i] - p.string_pots.fixed[i]).norm(),
                               (fitted_->string_pots.platform[i] - p.string_pots.platform[i]).norm()});
    }
    seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  static void TearDownTestSuite() {
    delete after_frame_;
    delete after_;
    delete before_;
    delete fitted_;
    delete driver_;
    delete plant_;
    delete nominal_;
  }

  static inline Calibration* nominal_ = nullptr;
  static inline Calibration* fitted_ = nullptr;
  static inline plant::LbcbPlant* plant_ = nullptr;
  static inline QuasiStaticDriver* driver_ = nullptr;
  static inline Evaluation* before_ = nullptr;
  static inline Evaluation* after_ = nullptr;
  static inline Evaluation* after_frame_ = nullptr;
  static inline FitSummary pots_{};
  static inline FitSummary acts_{};
  static inline double max_speed_ = 0.0;
  static inline double pin_err_act_ = 0.0;
  static inline double pin_err_pot_ = 0.0;
  static inline double seconds_ = 0.0;
};

TEST_F(CalibrationCampaign, FittedGeometryMeetsThePaperBounds) {
  print("before", *before_);
  print("after", *after_);
  print("after*", *after_frame_);
  std::printf("  (* actuators fitted to LVDT - f/k_frame)\n");
  std::printf("fit: pots rms %.2f um (%d it), actuators rms %.2f um (%d it); "
              "max pin error vs as-built: actuators %.3f mm, pots %.3f mm; "
              "max residual speed %.2g; campaign %.1f s\n",
              pots_.rms_residual * 1e6, pots_.iterations, acts_.rms_residual * 1e6,
              acts_.iterations, pin_err_act_ * 1e3, pin_err_pot_ * 1e3, max_speed_, seconds_);
  EXPECT_TRUE(pots_.usable);
  EXPECT_TRUE(acts_.usable);
  EXPECT_LT(max_speed_, 1e-5);  // quasi-static: settled at the scans
  EXPECT_EQ(after_->forward_failures, 0);
  EXPECT_EQ(after_->command.count, kValidationPoses);
  EXPECT_EQ(after_->measurement.count, kValidationPoses);
  EXPECT_LT(after_->command.max_translation, kCmdT);
  EXPECT_LT(after_->command.max_rotation, kCmdR);
  EXPECT_LT(after_->measurement.max_translation, kMeasT);
  EXPECT_LT(after_->measurement.max_rotation, kMeasR);
  // Fitting the actuators to the true lengths (LVDT − f/k_frame) meets them too.
  EXPECT_LT(after_frame_->command.max_translation, kCmdT);
  EXPECT_LT(after_frame_->command.max_rotation, kCmdR);
}

// The same campaign (smaller) on other as-built boxes: not tuned to one draw.
TEST(CalibrationRobustness, OtherPinErrorDrawsMeetTheBounds) {
  Calibration nominal;
  nominal.actuators = lbcb::load_pin_file(kPins);
  nominal.string_pots = lbcb::string_pots_along_axes(nominal.actuators);
  const lbcb::LbcbKinematics kin(nominal.actuators, nominal.string_pots);
  for (std::uint64_t seed : {3u, 5u, 7u}) {
    const plant::LbcbPlantParams p = plant::LbcbPlantParams::small_lbcb(kPins, 0.003, seed);
    plant::LbcbPlant plant(p, kDt);
    QuasiStaticDriver driver(plant, DriverOptions{});
    const auto range = default_pattern_range();
    const auto fit = random_pattern(40, range, 100 + seed, kin, p.capacity);
    const auto val = random_pattern(20, range, 200 + seed, kin, p.capacity);
    FitOptions fo;
    fo.frame_stiffness = p.frame_stiffness;
    const Calibration cal = fit_calibration(nominal, driver.run(fit, nominal.actuators), fo);
    const Evaluation before = evaluate(driver, val, nominal);
    const Evaluation after = evaluate(driver, val, cal);
    std::printf("pin seed %llu:\n", static_cast<unsigned long long>(seed));
    print("before", before);
    print("after", after);
    EXPECT_LT(after.command.max_translation, kCmdT) << seed;
    EXPECT_LT(after.command.max_rotation, kCmdR) << seed;
    EXPECT_LT(after.measurement.max_translation, kMeasT) << seed;
    EXPECT_LT(after.measurement.max_rotation, kMeasR) << seed;
    EXPECT_GT(before.command.max_translation, 2.0 * after.command.max_translation) << seed;
    EXPECT_GT(before.measurement.max_translation, 2.0 * after.measurement.max_translation) << seed;
  }
}

TEST_F(CalibrationCampaign, NominalGeometryIsClearlyWorse) {
  EXPECT_EQ(before_->forward_failures, 0);
  EXPECT_GT(before_->command.max_translation, 3.0 * kCmdT);
  EXPECT_GT(before_->measurement.max_translation, 3.0 * kMeasT);
  EXPECT_GT(before_->command.max_rotation, after_->command.max_rotation);
  EXPECT_GT(before_->measurement.max_rotation, after_->measurement.max_rotation);
}

TEST_F(CalibrationCampaign, SaveLoadRoundTripIsExact) {
  const std::string path = ::testing::TempDir() + "calibration_roundtrip.yaml";
  save_calibration(path, *fitted_);
  const Calibration back = load_calibration(path);
  for (int i = 0; i < lbcb::kLegs; ++i) {
    EXPECT_EQ(back.actuators.fixed[i], fitted_->actuators.fixed[i]) << i;
    EXPECT_EQ(back.actuators.platform[i], fitted_->actuators.platform[i]) << i;
    EXPECT_EQ(back.string_pots.fixed[i], fitted_->string_pots.fixed[i]) << i;
    EXPECT_EQ(back.string_pots.platform[i], fitted_->string_pots.platform[i]) << i;
  }
}

// ------------------------------------------------------------ load errors

std::string write(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + name;
  std::ofstream(path) << text;
  return path;
}

std::string good_text() {
  Calibration c;
  c.actuators = lbcb::load_pin_file(kPins);
  c.string_pots = lbcb::string_pots_along_axes(c.actuators);
  const std::string path = ::testing::TempDir() + "calibration_good.yaml";
  save_calibration(path, c);
  std::ifstream is(path);
  return std::string(std::istreambuf_iterator<char>(is), {});
}

void expect_load_error(const std::string& path, const std::string& fragment1,
                       const std::string& fragment2) {
  try {
    (void)load_calibration(path);
    ADD_FAILURE() << "no error for " << path;
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(path), std::string::npos) << m;
    EXPECT_NE(m.find(fragment1), std::string::npos) << m;
    EXPECT_NE(m.find(fragment2), std::string::npos) << m;
  }
}

std::string replace_line(std::string text, int line, const std::string& with) {
  std::size_t pos = 0;
  for (int l = 1; l < line; ++l) pos = text.find('\n', pos) + 1;
  const std::size_t end = text.find('\n', pos);
  return text.replace(pos, end - pos, with);
}

TEST(CalibrationFile, LoadErrorsNameFileAndLine) {
  const std::string good = good_text();
  // Line numbers of the file written by save_calibration: 1 comment,
  // 2 format, 3 version, 4 actuators:, 5 X1:, 6 fixed, 7 platform, 8 X2: ...
  ASSERT_NO_THROW(load_calibration(write("cal_ok.yaml", good)));
  expect_load_error(::testing::TempDir() + "does_not_exist.yaml", "cannot open", "");
  expect_load_error(write("cal_nan.yaml", replace_line(good, 6, "    fixed: [1, .nan, 0]")),
                    ":6:", "not finite");
  expect_load_error(write("cal_word.yaml", replace_line(good, 7, "    platform: [1, abc, 0]")),
                    ":7:", "not a number: 'abc'");
  expect_load_error(write("cal_two.yaml", replace_line(good, 7, "    platform: [1, 2]")),
                    ":7:", "three numbers");
  expect_load_error(write("cal_leg.yaml", replace_line(good, 8, "  X9:")), "no leg X2", ":");
  expect_load_error(write("cal_yaml.yaml", replace_line(good, 6, "    fixed: [1, 2, 3")),
                    "invalid YAML", ":");
  expect_load_error(write("cal_fmt.yaml", replace_line(good, 2, "format: other")), ":2:",
                    "format");
  // Coincident pins: Geometry::validate, reported with file and line.
  expect_load_error(
      write("cal_pins.yaml", replace_line(replace_line(good, 6, "    fixed: [0, 0, 0]"), 7,
                                          "    platform: [0, 0, 0]")),
      ":6:", "actuators.X1: pins coincide");
  std::string no_pots = good.substr(0, good.find("string_pots:"));
  expect_load_error(write("cal_nopots.yaml", no_pots), "missing 'string_pots'", ":");
}

TEST(CalibrationPattern, StaysWithinRangeAndStrokes) {
  const lbcb::Geometry g = lbcb::load_pin_file(kPins);
  const lbcb::LbcbKinematics kin(g, lbcb::string_pots_along_axes(g));
  const auto range = default_pattern_range();
  EXPECT_NEAR(range[0], 0.03048, 1e-12);
  EXPECT_NEAR(range[1], 0.01524, 1e-12);
  EXPECT_NEAR(range[5], 7.0 * kDeg, 1e-12);
  const lbcb::Capacity cap = lbcb::small_lbcb_capacity();
  const auto pat = random_pattern(50, range, 3, kin, cap, 0.85);
  ASSERT_EQ(pat.size(), 50u);
  for (const Vec6& q : pat) {
    for (int j = 0; j < 6; ++j) EXPECT_LE(std::abs(q[j]), range[j]);
    Vec6 s{};
    kin.inverse(q, s);
    for (int i = 0; i < 6; ++i) EXPECT_LE(std::abs(s[i]), 0.85 * cap.stroke[i]);
  }
  EXPECT_THROW(random_pattern(5, range, 3, kin, cap, 0.0), std::runtime_error);
}

TEST(CalibrationPattern, PathHoldsEachPoseAndEndsAtRest) {
  const TestDefinition t = load_test(std::string(MARTHS_SOURCE_DIR) + "/deploy/examples/paper-sdof.yaml",
                                     {"calibration.fit_poses=4", "calibration.validation_poses=2",
                                      "calibration.ramp=0.25", "calibration.settle=0.5"});
  const PassPoses p = pass_poses(t, "fit");
  ASSERT_EQ(p.poses.size(), 6u);
  EXPECT_EQ(p.validation_count, 2);
  // The validation pass's poses are the fit pass's first ones.
  const PassPoses v = pass_poses(t, "validation");
  ASSERT_EQ(v.poses.size(), 2u);
  EXPECT_EQ(v.poses[1], p.poses[1]);
  EXPECT_THROW(pass_poses(t, "none"), ConfigError);
  const QuasiStaticPath path = quasi_static_path(p.poses, t);
  const auto& x = path.path.x;
  ASSERT_EQ(path.windows.size(), 6u);
  EXPECT_EQ(x.front(), Vec6{});
  EXPECT_EQ(x.back(), Vec6{});
  EXPECT_EQ(x.size(), 1u + 7u * (256u + 512u));  // six poses and the way back, ramp + hold each
  for (std::size_t k = 0; k < path.windows.size(); ++k) {
    const PoseWindow& w = path.windows[k];
    EXPECT_EQ(w.target, p.poses[k]);
    for (std::uint64_t s = w.hold_start; s <= w.hold_end; ++s) ASSERT_EQ(x[s], w.target) << k << " " << s;
    // The scan window: the last 8 control ticks of the hold, a margin before its end.
    EXPECT_NEAR(w.scan_end_s - w.scan_start_s, 8.0 / 4096.0, 1e-12);
    EXPECT_LT(w.scan_end_s, static_cast<double>(w.hold_end) / 1024.0);
    EXPECT_GT(w.scan_start_s, static_cast<double>(w.hold_start) / 1024.0 + 0.25);
  }
  // The ramp is smooth: velocity is the derivative of the position.
  for (std::size_t k = 1; k < x.size(); ++k)
    for (int d = 0; d < 6; ++d)
      ASSERT_NEAR((x[k][d] - x[k - 1][d]) * 1024.0, 0.5 * (path.path.v[k][d] + path.path.v[k - 1][d]), 2e-4) << k;
}

TEST(CalibrationSamples, FromTheRecordByTime) {
  // Two poses held; the DAQ at 4096 Hz, the instrument at 100 Hz.
  std::vector<PoseWindow> w(2);
  w[0].target = {0.01, 0, 0, 0, 0, 0};
  w[0].scan_start_s = 1.0;
  w[0].scan_end_s = 1.002;
  w[1].target = {0, 0.01, 0, 0, 0, 0};
  w[1].scan_start_s = 3.0;
  w[1].scan_end_s = 3.002;
  DaqRecord daq;
  for (int k = 0; k < 4 * 4096; ++k) {
    const double t = k / 4096.0;
    daq.time.push_back(t);
    const double v = t < 2.0 ? 1.0 : 2.0;
    daq.stroke.push_back({v, 0, 0, 0, 0, 0});
    daq.force.push_back({0, v, 0, 0, 0, 0});
    daq.ext.push_back({0, 0, v + (k % 2 ? 1e-3 : -1e-3), 0, 0, 0});  // noise that the average removes
  }
  ReferenceRecord ref;
  for (int k = 0; k < 400; ++k) {
    ref.time.push_back(k / 100.0);
    ref.pose.push_back({k / 100.0, 0, 0, 0, 0, 0});  // the pose says when it was taken
  }
  std::vector<std::string> problems;
  const auto s = samples_at(w, daq, ref, 0.5, &problems);
  ASSERT_EQ(s.size(), 2u);
  EXPECT_TRUE(problems.empty());
  EXPECT_EQ(s[0].target, w[0].target);
  EXPECT_DOUBLE_EQ(s[0].stroke[0], 1.0);
  EXPECT_DOUBLE_EQ(s[1].force[1], 2.0);
  EXPECT_NEAR(s[0].ext[2], 1.0, 1e-12);
  EXPECT_DOUBLE_EQ(s[0].reference[0], 1.0);  // the sample nearest the window's middle
  EXPECT_DOUBLE_EQ(s[1].reference[0], 3.0);
  // No instrument sample near the second hold, no scan in the first: both named, left out.
  ReferenceRecord early;
  early.time = {1.0};
  early.pose = {Vec6{}};
  DaqRecord late = daq;
  late.time.erase(late.time.begin(), late.time.begin() + 2 * 4096);
  late.stroke.erase(late.stroke.begin(), late.stroke.begin() + 2 * 4096);
  late.force.erase(late.force.begin(), late.force.begin() + 2 * 4096);
  late.ext.erase(late.ext.begin(), late.ext.begin() + 2 * 4096);
  problems.clear();
  EXPECT_TRUE(samples_at(w, late, early, 0.5, &problems).empty());
  ASSERT_EQ(problems.size(), 2u);
  EXPECT_NE(problems[0].find("pose 0: no DAQ scan"), std::string::npos) << problems[0];
  EXPECT_NE(problems[1].find("pose 1: no reference sample"), std::string::npos) << problems[1];
}

// A pass of the pattern on the as-built box, recorded as the loop records it
// (the string pots at every step on the test's clock), and the instrument
// logging the true pose within its accuracy at 100 Hz on its own clock.
struct RecordedPass {
  DaqRecord daq;
  ReferenceRecord log;
};

RecordedPass record_pass(const TestDefinition& t, const std::vector<Vec6>& poses, double log_clock_ahead,
                         double log_from) {
  const QuasiStaticPath path = quasi_static_path(poses, t);
  const plant::LbcbPlantParams p = plant::LbcbPlantParams::small_lbcb(kPins, 0.003, 1);
  plant::LbcbPlant box(p, kDt);
  const lbcb::Geometry nominal = lbcb::load_pin_file(kPins);
  const lbcb::LbcbKinematics kin(nominal, lbcb::string_pots_along_axes(nominal));
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  RecordedPass r;
  auto log_at = [&](double test_time) {
    if (test_time < log_from) return;
    Vec6 q = box.pose();
    for (int j = 0; j < 6; ++j) q[j] += (j < 3 ? 0.02e-3 : 0.02e-3 / 0.15) * u(rng);
    r.log.time.push_back(test_time + log_clock_ahead);
    r.log.pose.push_back(q);
  };
  // The instrument is on half a second before the first command.
  for (int k = -50; k < 0; ++k) log_at(k / 100.0);
  plant::DaqReading d;
  for (std::size_t k = 0; k < path.path.x.size(); ++k) {
    Vec6 strokes{};
    kin.inverse(path.path.x[k], strokes);
    if (k > 0) box.step(strokes);
    box.measure(d);
    const double time = static_cast<double>(k) * kDt;
    r.daq.time.push_back(time);
    r.daq.stroke.push_back(d.stroke);
    r.daq.force.push_back(d.force);
    r.daq.ext.push_back(d.ext);
    if (k % 10 == 0) log_at(time);  // about 100 Hz
  }
  return r;
}

TEST(CalibrationTimeMatch, PlacesTheInstrumentsLogOnTheRecordsClock) {
  const TestDefinition t = load_test(std::string(MARTHS_SOURCE_DIR) + "/deploy/examples/paper-sdof.yaml",
                                     {"calibration.fit_poses=6", "calibration.validation_poses=2",
                                      "calibration.ramp=0.25", "calibration.settle=0.5"});
  const std::vector<Vec6> poses = pass_poses(t, "fit").poses;
  // The instrument's clock reads 1234.5678 s at the test's start.
  const double ahead = 1234.5678;
  const RecordedPass pass = record_pass(t, poses, ahead, -1.0);
  const lbcb::Geometry nominal = lbcb::load_pin_file(kPins);
  const lbcb::LbcbKinematics kin(nominal, lbcb::string_pots_along_axes(nominal));
  const TimeMatch m = match_log(pass.daq, pass.log, kin, "record.mat", "k600.csv");
  std::printf("offset %.6f s (true %.6f), first move %.4f s, coarse %.6f, halves %.6f %.6f, sigma %.3g ms, known to "
              "%.3g ms, %.4f mm RMS over %zu rows\n",
              m.offset_s, -ahead, m.first_move_s, m.coarse_offset_s, m.halves_s[0], m.halves_s[1], m.sigma_s * 1e3,
              m.known_to_s * 1e3, m.rms_residual * 1e3, m.rows);
  EXPECT_NEAR(m.coarse_offset_s, -ahead, 0.02);  // the first move alone: within two of the log's rows
  EXPECT_NEAR(m.offset_s, -ahead, 1e-3);          // the whole pass: well within a millisecond
  EXPECT_LE(std::abs(m.offset_s + ahead), m.known_to_s + 1e-4) << "the stated uncertainty covers the error";
  EXPECT_LT(m.known_to_s, 2e-3);
  EXPECT_LT(m.rms_residual, 1e-3);  // the nominal geometry's bias, not a mismatch
  EXPECT_GT(m.rows, 100u);
  // Placed on the test's clock, the log gives every pose its reference.
  std::vector<std::string> problems;
  const QuasiStaticPath path = quasi_static_path(poses, t);
  const auto s = samples_at(path.windows, pass.daq, shifted(pass.log, m.offset_s), t.calibration.settle_s, &problems);
  EXPECT_EQ(s.size(), poses.size());
  EXPECT_TRUE(problems.empty());
  EXPECT_DOUBLE_EQ(first_move(pass.daq, "record.mat"), m.first_move_s);
}

TEST(CalibrationTimeMatch, RefusesALogThatIsNotOfThePass) {
  const TestDefinition t = load_test(std::string(MARTHS_SOURCE_DIR) + "/deploy/examples/paper-sdof.yaml",
                                     {"calibration.fit_poses=6", "calibration.validation_poses=2",
                                      "calibration.ramp=0.25", "calibration.settle=0.5"});
  const std::vector<Vec6> poses = pass_poses(t, "fit").poses;
  const lbcb::Geometry nominal = lbcb::load_pin_file(kPins);
  const lbcb::LbcbKinematics kin(nominal, lbcb::string_pots_along_axes(nominal));
  const RecordedPass pass = record_pass(t, poses, 50.0, -1.0);
  auto refusal = [&](const DaqRecord& daq, const ReferenceRecord& log) {
    try {
      (void)match_log(daq, log, kin, "record.mat", "k600.csv");
    } catch (const MatchError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  // Started after the rig moved: the first row is at a pose, not at rest.
  const RecordedPass late = record_pass(t, poses, 50.0, 2.0);
  EXPECT_NE(refusal(pass.daq, late.log).find("k600.csv: its first row (time 52"), std::string::npos)
      << refusal(pass.daq, late.log);
  EXPECT_NE(refusal(pass.daq, late.log).find("must log from before the rig's first move"), std::string::npos);
  // Another pattern's log (other poses, the same first move): not this pass.
  const TestDefinition other = load_test(t.file, {"calibration.fit_poses=6", "calibration.validation_poses=2",
                                                  "calibration.ramp=0.25", "calibration.settle=0.5",
                                                  "calibration.seed=40"});
  const RecordedPass wrong = record_pass(other, pass_poses(other, "fit").poses, 50.0, -1.0);
  const std::string w = refusal(pass.daq, wrong.log);
  EXPECT_NE(w.find("k600.csv: its poses, as string-pot readings, differ from the record record.mat by"),
            std::string::npos)
      << w;
  EXPECT_NE(w.find("it is not this pass's log"), std::string::npos) << w;
  // An instrument that never saw the rig move.
  ReferenceRecord still;
  for (int k = 0; k < 200; ++k) {
    still.time.push_back(k / 100.0);
    still.pose.push_back(Vec6{});
  }
  EXPECT_NE(refusal(pass.daq, still).find("never leave rest"), std::string::npos) << refusal(pass.daq, still);
  // A record in which the rig never moved.
  DaqRecord parked = pass.daq;
  for (Vec6& e : parked.ext) e = parked.ext.front();
  EXPECT_THROW(first_move(parked, "record.mat"), MatchError);
}

}  // namespace
}  // namespace marths::calibrate
