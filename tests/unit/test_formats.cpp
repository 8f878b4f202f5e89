// The file formats of common/formats: each written then read back equal to
// the bit, and a malformed file refused with the file, the field and the
// value named.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <random>
#include <string>

#include <unistd.h>

#include "common/formats/calibration.hpp"
#include "common/formats/controller_file.hpp"
#include "common/formats/json.hpp"
#include "common/formats/model.hpp"
#include "common/formats/run_summary.hpp"
#include "common/lbcb_geometry.hpp"

namespace marths::formats {
namespace {

const std::string kPins = std::string(MARTHS_DATA_DIR) + "/lbcb/small_lbcb_pin_positions_in.txt";

std::filesystem::path temp(const std::string& name) {
  return std::filesystem::temp_directory_path() / ("marths_formats_" + std::to_string(::getpid()) + "_" + name);
}

bool same_bits(double a, double b) { return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b); }

void expect_same(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, const std::string& what) {
  ASSERT_EQ(a.rows(), b.rows()) << what;
  ASSERT_EQ(a.cols(), b.cols()) << what;
  for (Eigen::Index i = 0; i < a.rows(); ++i)
    for (Eigen::Index j = 0; j < a.cols(); ++j)
      EXPECT_TRUE(same_bits(a(i, j), b(i, j))) << what << "(" << i << ", " << j << "): " << a(i, j) << " vs " << b(i, j);
}

// Doubles of every size and awkward ones: the last bit of each must survive.
Eigen::MatrixXd awkward(Eigen::Index rows, Eigen::Index cols, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::uniform_int_distribution<int> e(-300, 300);
  Eigen::MatrixXd m(rows, cols);
  for (Eigen::Index i = 0; i < rows; ++i)
    for (Eigen::Index j = 0; j < cols; ++j) m(i, j) = std::ldexp(u(rng), e(rng));
  return m;
}

void expect_throws_naming(const std::function<void()>& f, const std::vector<std::string>& fragments) {
  try {
    f();
    ADD_FAILURE() << "no throw";
  } catch (const std::runtime_error& e) {
    for (const std::string& s : fragments) EXPECT_NE(std::string(e.what()).find(s), std::string::npos) << e.what() << " lacks " << s;
  }
}

void write_text(const std::filesystem::path& p, const std::string& text) { std::ofstream(p) << text; }

TEST(Formats, JsonDoublesReadBackExactly) {
  const double special[] = {0.1, 1.0 / 3.0, 976.5625e-6, 1.0 / 1024.0, -0.0, 5e-324, 2.2250738585072014e-308,
                            std::numeric_limits<double>::max(), std::nextafter(1.0, 2.0), 123456789.123456789};
  Json j = Json::array();
  for (double v : special) j.push_back(v);
  const Eigen::MatrixXd m = awkward(20, 20, 1);
  j.push_back(matrix(m));
  const auto file = temp("doubles.json");
  write_json(file, j);
  const Json back = read_json(file);
  for (std::size_t k = 0; k < std::size(special); ++k)
    EXPECT_TRUE(same_bits(back[k].get<double>(), special[k])) << special[k];
  expect_same(read_matrix(back[std::size(special)], file.string(), "m"), m, "matrix");
  // Non-finite: null (JSON has neither), read back as NaN where allowed.
  EXPECT_TRUE(number(std::numeric_limits<double>::infinity()).is_null());
  EXPECT_TRUE(std::isnan(read_number_or_null(Json(nullptr), "f", "x")));
  std::filesystem::remove(file);
}

TEST(Formats, CalibrationRoundTrip) {
  Calibration c;
  c.actuators = lbcb::load_pin_file(kPins);
  c.string_pots = lbcb::string_pots_along_axes(c.actuators, 0.1);
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n(0.0, 1e-3);
  for (int i = 0; i < lbcb::kLegs; ++i)
    for (int k = 0; k < 3; ++k) {
      c.actuators.fixed[i][k] += n(rng);
      c.string_pots.platform[i][k] += n(rng);
    }
  const auto file = temp("calibration.yaml");
  save_calibration(file.string(), c);
  const Calibration back = load_calibration(file.string());
  for (int i = 0; i < lbcb::kLegs; ++i) {
    expect_same(back.actuators.fixed[i], c.actuators.fixed[i], "actuators.fixed");
    expect_same(back.actuators.platform[i], c.actuators.platform[i], "actuators.platform");
    expect_same(back.string_pots.fixed[i], c.string_pots.fixed[i], "string_pots.fixed");
    expect_same(back.string_pots.platform[i], c.string_pots.platform[i], "string_pots.platform");
  }
  std::ifstream in(file);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto at = text.find("platform: [");
  ASSERT_NE(at, std::string::npos);
  const auto comma = text.find(',', at);
  text.replace(at + 11, comma - (at + 11), "zz");  // the first leg's (actuators) platform x
  write_text(file, text);
  expect_throws_naming([&] { (void)load_calibration(file.string()); }, {file.string(), "actuators.X1.platform", "zz"});
  std::filesystem::remove(file);
}

ModelFile sample_model() {
  ModelFile m;
  m.test = "paper \"sdof\"";  // quotes must survive too
  m.test_hash = 0xfedcba9876543210ULL;
  m.order_per_output = 2;
  const Eigen::Index n = 12;
  m.model.a = -Eigen::MatrixXd::Identity(n, n) * 3.7 + 0.01 * awkward(n, n, 4).cwiseMin(1.0).cwiseMax(-1.0);
  m.model.a.diagonal() = -Eigen::VectorXd::LinSpaced(n, 1.1, 9.3);
  m.model.b = awkward(n, 6, 5);
  m.model.c = awkward(6, n, 6);
  m.model.d = Eigen::MatrixXd::Zero(6, 6);
  for (int i = 0; i < 6; ++i) {
    ModelRow r;
    r.denominator = {1.0, 0.1 * i + 1.0 / 3.0, 2.0 / 7.0};
    for (int j = 0; j < 6; ++j) r.numerators.push_back({1.0 / (i + j + 3.0), -0.0});
    r.poles = {{-1.0 / 3.0, 2.0 / 3.0}, {-1.0 / 3.0, -2.0 / 3.0}};
    r.ceres_iterations = 17 + i;
    r.cost_initial = 1.0 / 7.0;
    r.cost_final = 1e-300;
    m.rows.push_back(r);
  }
  m.fit.band_low_hz = 0.5;
  m.fit.band_high_hz = 25.0;
  m.fit.lines = 394;
  m.fit.sample_rate_hz = 1024;
  m.fit.control_rate_hz = 4096;
  m.fit.segment_samples = 16384;
  m.fit.averages = 7;
  m.fit.excitation_rms = {0.001, 1e-3 / 3, 2e-4, 1.7e-3, 0.1, 1.0 / 9};
  m.fit.relative_rms_error = awkward(6, 6, 7).cwiseAbs();
  m.fit.max_normalised_error = awkward(6, 6, 8).cwiseAbs();
  return m;
}

TEST(Formats, ModelRoundTrip) {
  const ModelFile m = sample_model();
  const auto file = temp("model.json");
  write_model_file(file, m);
  const ModelFile b = read_model_file(file);
  EXPECT_EQ(b.test, m.test);
  EXPECT_EQ(b.test_hash, m.test_hash);
  EXPECT_EQ(b.order_per_output, m.order_per_output);
  expect_same(b.model.a, m.model.a, "A");
  expect_same(b.model.b, m.model.b, "B");
  expect_same(b.model.c, m.model.c, "C");
  expect_same(b.model.d, m.model.d, "D");
  ASSERT_EQ(b.rows.size(), m.rows.size());
  for (std::size_t i = 0; i < m.rows.size(); ++i) {
    ASSERT_EQ(b.rows[i].denominator.size(), m.rows[i].denominator.size());
    for (std::size_t k = 0; k < m.rows[i].denominator.size(); ++k)
      EXPECT_TRUE(same_bits(b.rows[i].denominator[k], m.rows[i].denominator[k]));
    ASSERT_EQ(b.rows[i].numerators.size(), 6u);
    for (std::size_t j = 0; j < 6; ++j)
      for (std::size_t k = 0; k < 2; ++k)
        EXPECT_TRUE(same_bits(b.rows[i].numerators[j][k], m.rows[i].numerators[j][k]));
    ASSERT_EQ(b.rows[i].poles.size(), 2u);
    for (std::size_t k = 0; k < 2; ++k) {
      EXPECT_TRUE(same_bits(b.rows[i].poles[k].real(), m.rows[i].poles[k].real()));
      EXPECT_TRUE(same_bits(b.rows[i].poles[k].imag(), m.rows[i].poles[k].imag()));
    }
    EXPECT_EQ(b.rows[i].ceres_iterations, m.rows[i].ceres_iterations);
    EXPECT_TRUE(same_bits(b.rows[i].cost_initial, m.rows[i].cost_initial));
    EXPECT_TRUE(same_bits(b.rows[i].cost_final, m.rows[i].cost_final));
  }
  EXPECT_TRUE(same_bits(b.fit.band_low_hz, m.fit.band_low_hz));
  EXPECT_TRUE(same_bits(b.fit.band_high_hz, m.fit.band_high_hz));
  EXPECT_EQ(b.fit.lines, m.fit.lines);
  EXPECT_TRUE(same_bits(b.fit.control_rate_hz, m.fit.control_rate_hz));
  EXPECT_EQ(b.fit.segment_samples, m.fit.segment_samples);
  EXPECT_EQ(b.fit.averages, m.fit.averages);
  for (std::size_t d = 0; d < 6; ++d) EXPECT_TRUE(same_bits(b.fit.excitation_rms[d], m.fit.excitation_rms[d]));
  expect_same(b.fit.relative_rms_error, m.fit.relative_rms_error, "relative_rms_error");
  expect_same(b.fit.max_normalised_error, m.fit.max_normalised_error, "max_normalised_error");
  EXPECT_EQ(model_control_rate(file), 4096.0);
  // What the design reads of it.
  expect_same(load_model(file).a, m.model.a, "A");
  // Malformed: an entry of B that is not a number, named with its place.
  Json j = read_json(file);
  j["B"][3][2] = "1.5e-3x";
  write_json(file, j);
  expect_throws_naming([&] { (void)load_model(file); }, {file.string(), "'B'[3][2]", "1.5e-3x"});
  j = read_json(file);
  j["B"][3][2] = 0.0;
  j["fit"]["lines"] = 3.5;
  write_json(file, j);
  expect_throws_naming([&] { (void)read_model_file(file); }, {file.string(), "fit.lines", "3.5"});
  write_text(file, "{\"A\": [[-1]], ");
  expect_throws_naming([&] { (void)load_model(file); }, {file.string(), "not valid JSON"});
  std::filesystem::remove(file);
}

ControllerFile sample_controller(bool with_filter) {
  ControllerFile c;
  c.source_model = "/data/models/paper-sdof-model.json";
  c.feedforward.order = 3;
  c.feedforward.band_hz = 5.0;
  for (std::size_t k = 0; k < 4; ++k) c.feedforward.g[k] = awkward(6, 6, 10 + k);
  c.check = {{"what", "max over lines"}, {"0_1hz", 1.0 / 3.0}, {"0_2hz", 2e-3}};
  FeedbackGains g;
  g.dt = 1.0 / 4096;
  const Eigen::Index n = with_filter ? 36 : 24;
  g.ad = awkward(n, n, 20);
  g.bd = awkward(n, 6, 21);
  g.c = awkward(6, n, 22);
  g.m = awkward(n, 6, 23);
  g.kx = awkward(6, n, 24);
  g.kz = awkward(6, 6, 25);
  g.limit = {2e-3, 2e-3, 1.0 / 3e3, 0.01, 0.01, 0.1 / 7};
  if (with_filter) {
    g.filter.af = awkward(12, 12, 26);
    g.filter.bf = awkward(12, 6, 27);
    g.filter.cf = awkward(6, 12, 28);
    g.filter.df = awkward(6, 6, 29);
  } else {
    g.filter.af = Eigen::MatrixXd::Zero(0, 0);
    g.filter.bf = Eigen::MatrixXd::Zero(0, 6);
    g.filter.cf = Eigen::MatrixXd::Zero(6, 0);
    g.filter.df = Eigen::MatrixXd::Identity(6, 6);
  }
  c.feedback = g;
  c.feedback_design = {{"description", "LQG/LTR"},
                       {"control_rate_hz", 4096.0},
                       {"states", n},
                       {"integrator", true},
                       {"weights", {{"error", array6({10, 10, 10, 10, 10, 10})}, {"limit", array6(g.limit)}}},
                       {"riccati", {{"lqr_iterations", 12}, {"lqr_residual", 1e-13}}}};
  c.margins = {{"gain_margin_db", array6({1.0 / 3, std::numeric_limits<double>::infinity(), 3, 4, 5, 6})},
               {"disk_alpha", 0.842}};
  c.emulator_check = {{"max_closed_loop_pole", 0.99999999999}, {"plant", {{"dt", g.dt}, {"phi", matrix(awkward(3, 3, 30))}}}};
  return c;
}

void expect_same(const FeedbackGains& a, const FeedbackGains& b) {
  EXPECT_TRUE(same_bits(a.dt, b.dt));
  expect_same(a.ad, b.ad, "Ad");
  expect_same(a.bd, b.bd, "Bd");
  expect_same(a.c, b.c, "C");
  expect_same(a.m, b.m, "M");
  expect_same(a.kx, b.kx, "Kx");
  expect_same(a.kz, b.kz, "Kz");
  expect_same(a.filter.af, b.filter.af, "Af");
  expect_same(a.filter.bf, b.filter.bf, "Bf");
  expect_same(a.filter.cf, b.filter.cf, "Cf");
  expect_same(a.filter.df, b.filter.df, "Df");
  for (std::size_t i = 0; i < 6; ++i) EXPECT_TRUE(same_bits(a.limit[i], b.limit[i])) << i;
}

TEST(Formats, ControllerFileRoundTrip) {
  for (bool with_filter : {false, true}) {
    const ControllerFile c = sample_controller(with_filter);
    const auto file = temp("controller.json");
    write_controller_file(file, c);
    const ControllerFile b = read_controller_file(file);
    EXPECT_EQ(b.source_model, c.source_model);
    EXPECT_EQ(b.feedforward.order, c.feedforward.order);
    EXPECT_TRUE(same_bits(b.feedforward.band_hz, c.feedforward.band_hz));
    for (std::size_t k = 0; k < 4; ++k) expect_same(b.feedforward.g[k], c.feedforward.g[k], "G");
    EXPECT_EQ(b.check, c.check);
    ASSERT_TRUE(b.feedback.has_value());
    expect_same(*b.feedback, *c.feedback);
    EXPECT_EQ(b.feedback_design, c.feedback_design);
    // The infinite margin is null in the file.
    Json margins = c.margins;
    margins["gain_margin_db"][1] = nullptr;
    EXPECT_EQ(b.margins, margins);
    EXPECT_EQ(b.emulator_check, c.emulator_check);
    // What the controller reads.
    for (std::size_t k = 0; k < 4; ++k) expect_same(read_feedforward(file).g[k], c.feedforward.g[k], "G");
    expect_same(read_feedback(file), *c.feedback);
    // And the keys the tests and scripts read.
    const Json j = read_json(file);
    for (const char* k : {"description", "source_model", "feedforward", "check", "feedback", "margins", "emulator_check"})
      EXPECT_TRUE(j.contains(k)) << k;
    EXPECT_EQ(j["feedback"].contains("Af"), with_filter);
    EXPECT_EQ(j["feedback"]["weights"]["limit"].size(), 6u);
    std::filesystem::remove(file);
  }
}

TEST(Formats, MalformedControllerFilesAreNamed) {
  const auto file = temp("bad_controller.json");
  write_controller_file(file, sample_controller(true));
  Json j = read_json(file);
  j["feedforward"]["G"][2][4][1] = "fast";
  write_json(file, j);
  expect_throws_naming([&] { (void)read_feedforward(file); }, {file.string(), "'feedforward.G[2]'[4][1]", "fast"});
  j = read_json(file);
  j["feedforward"]["G"][2][4][1] = 0.0;
  j["feedforward"]["order"] = 7;
  write_json(file, j);
  expect_throws_naming([&] { (void)read_feedforward(file); }, {file.string(), "feedforward.order", "7"});
  j = read_json(file);
  j["feedforward"]["order"] = 3;
  j["feedback"]["weights"]["limit"][4] = -1.0;
  write_json(file, j);
  expect_throws_naming([&] { (void)read_feedback(file); }, {file.string(), "feedback.weights.limit", "-1"});
  j = read_json(file);
  j["feedback"]["Kz"] = Json::array({Json::array({1.0, 2.0})});
  write_json(file, j);
  expect_throws_naming([&] { (void)read_feedback(file); }, {file.string(), "feedback.Kz", "1x2"});
  j.erase("feedback");
  write_json(file, j);
  expect_throws_naming([&] { (void)read_feedback(file); }, {file.string(), "no 'feedback' section"});
  // A model where a controller file belongs: what to do instead.
  write_model_file(file, sample_model());
  expect_throws_naming([&] { (void)read_feedforward(file); }, {file.string(), "marths design"});
  std::filesystem::remove(file);
}

TEST(Formats, RunSummaryRoundTrip) {
  RunSummary s;
  s.test = "paper-sdof";
  s.definition = "/deploy/examples/paper-sdof.yaml";
  s.test_hash = 0x0123456789abcdefULL;
  s.mode = "lockstep";
  s.security = true;
  s.completed = true;
  s.sim_rate_hz = 1024;
  s.control_rate_hz = 4096;
  s.steps_planned = 40961;
  s.steps_completed = 40961;
  s.simulated_time_s = 40961.0 / 1024;
  s.wall_time_s = 1.0 / 3.0;
  s.real_time_factor = s.simulated_time_s / s.wall_time_s;
  s.ground_motion = {"/data/el_centro.txt", 0.35, "x"};
  s.excited_dof = "y";
  s.per_dof[1] = {0.123456789012345, 1.0 / 7.0, 976.5625e-3};
  s.per_dof[4] = {std::nullopt, 2.5, std::nullopt};
  s.slow_down = nullptr;
  s.latency = {{"controller/DaqSample", {{"kind", "round_trip"}, {"p50_us", 12.3456789}}}};
  s.windows = {{"window_s", 1.0}, {"quiet_below", 0.5}, {"start_s", {0.0, 1.0}}, {"end_s", {1.0, 2.0009765625}},
               {"per_dof", {{"x", nullptr}, {"y", {{"rms_error_pct", {0.25, nullptr}}, {"target_rms", {1e-3, 0.0}},
                                                   {"quiet", {false, true}}}}}}};
  s.events = Json::array({{{"source", "plant"}, {"severity", "info"}, {"code", "x"}, {"step", 3}, {"message", "a\nb\"c"}}});
  const auto file = temp("summary.json");
  write_run_summary(file, s);
  RunSummary b = read_run_summary(file);
  EXPECT_EQ(b.test, s.test);
  EXPECT_EQ(b.definition, s.definition);
  EXPECT_EQ(b.test_hash, s.test_hash);
  EXPECT_EQ(b.mode, s.mode);
  EXPECT_EQ(b.security, s.security);
  EXPECT_TRUE(b.completed);
  EXPECT_FALSE(b.failure.has_value());
  EXPECT_EQ(b.steps_planned, s.steps_planned);
  EXPECT_EQ(b.steps_completed, s.steps_completed);
  EXPECT_TRUE(same_bits(b.simulated_time_s, s.simulated_time_s));
  EXPECT_TRUE(same_bits(b.wall_time_s, s.wall_time_s));
  EXPECT_TRUE(same_bits(*b.real_time_factor, *s.real_time_factor));
  EXPECT_EQ(b.ground_motion.file, s.ground_motion.file);
  EXPECT_TRUE(same_bits(b.ground_motion.scale, s.ground_motion.scale));
  EXPECT_EQ(b.ground_motion.direction, "x");
  EXPECT_EQ(b.excited_dof, "y");
  for (std::size_t d = 0; d < 6; ++d) {
    for (auto m : {&DofErrors::rms_error_pct, &DofErrors::peak_error_pct, &DofErrors::j1_delay_ms}) {
      ASSERT_EQ((b.per_dof[d].*m).has_value(), (s.per_dof[d].*m).has_value()) << d;
      if ((s.per_dof[d].*m)) {
        EXPECT_TRUE(same_bits(*(b.per_dof[d].*m), *(s.per_dof[d].*m))) << d;
      }
    }
  }
  EXPECT_EQ(b.latency, s.latency);
  EXPECT_EQ(b.events, s.events);
  EXPECT_EQ(b.windows, s.windows);
  // The excited DOF's figures are also the top-level ones (what the tests read).
  const Json j = read_json(file);
  EXPECT_TRUE(same_bits(j["rms_error_pct"].get<double>(), *s.per_dof[1].rms_error_pct));
  EXPECT_TRUE(j["per_dof"]["rx"]["j1_delay_ms"].is_null());
  // Malformed.
  Json bad = j;
  bad["steps_completed"] = "many";
  write_json(file, bad);
  expect_throws_naming([&] { (void)read_run_summary(file); }, {file.string(), "steps_completed", "many"});
  bad = j;
  bad["per_dof"]["ry"]["peak_error_pct"] = "2.5 %";
  write_json(file, bad);
  expect_throws_naming([&] { (void)read_run_summary(file); }, {file.string(), "per_dof.ry.peak_error_pct", "2.5 %"});
  std::filesystem::remove(file);
}

}  // namespace
}  // namespace marths::formats
