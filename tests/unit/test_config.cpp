// Test definitions: units, strict keys, --set overrides, and messages that
// name the file, the field and the value.
#include "common/config.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include <unistd.h>

namespace marths {
namespace {

const std::filesystem::path kExample = std::filesystem::path(MARTHS_SOURCE_DIR) / "deploy/examples/paper-sdof.yaml";
const std::filesystem::path kAxisExample =
    std::filesystem::path(MARTHS_SOURCE_DIR) / "deploy/examples/paper-sdof-axis.yaml";

// Writes a YAML beside the data folder so that relative record paths work.
class TempYaml {
 public:
  explicit TempYaml(const std::string& text) {
    dir_ = std::filesystem::temp_directory_path() / ("marths_cfg_" + std::to_string(getpid()));
    std::filesystem::create_directories(dir_);
    path_ = dir_ / "t.yaml";
    std::ofstream(path_) << text;
  }
  ~TempYaml() { std::filesystem::remove_all(dir_); }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path dir_, path_;
};

std::string minimal(const std::string& extra = "") {
  return std::string("test: {name: t1}\nground_motion: {file: ") + MARTHS_DATA_DIR +
         "/ground_motions/I-ELC180.AT2, scale: 0.03}\n" + extra;
}

std::string error_of(const std::filesystem::path& p, const std::vector<std::string>& sets = {}) {
  try {
    load_test(p, sets);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(Config, PaperExampleInSi) {
  const TestDefinition t = load_test(kExample);
  EXPECT_EQ(t.name, "paper-sdof");
  EXPECT_DOUBLE_EQ(t.structure.stiffness, 19902.6);          // 19.9026 N/mm
  EXPECT_DOUBLE_EQ(t.structure.damping_ratio, 0.05);         // 5 %
  EXPECT_DOUBLE_EQ(t.ground_motion.scale, 0.03);             // 3 %
  EXPECT_EQ(t.ground_motion.direction, 0);
  EXPECT_EQ(t.ticks_per_step(), 4);
  EXPECT_EQ(t.plant.model, "lbcb");
  EXPECT_DOUBLE_EQ(t.controller.stroke_limit[1], 0.0508);    // X2: 50.8 mm
  EXPECT_DOUBLE_EQ(t.controller.stroke_limit[3], 0.0254);    // Z1: 25.4 mm
  EXPECT_NEAR(t.controller.pose_limit[3], 16.0 * M_PI / 180.0, 1e-15);  // 16 deg
  EXPECT_DOUBLE_EQ(t.plant.column.lateral_stiffness, 19902.6);
  EXPECT_DOUBLE_EQ(t.plant.lbcb.pin_error, 0.003);
  EXPECT_TRUE(std::filesystem::exists(t.plant.lbcb.pins));
  EXPECT_TRUE(std::filesystem::exists(t.ground_motion.file));
  EXPECT_NE(t.hash, 0u);
}

// The +adaptive modes' section: read in SI, refused with another mode, each
// bad value named by its field.
TEST(Config, AdaptiveSectionIsCheckedAndNamesTheField) {
  const std::string model = std::string("controller.model=") + MARTHS_DATA_DIR + "/models/paper-sdof-model.json";
  const TestDefinition t = load_test(kExample, {"controller.compensation=ff+fb+adaptive", model,
                                                "controller.adaptive.forgetting=8 s", "controller.adaptive.filter=15 Hz",
                                                "controller.adaptive.lead_limit=5 ms", "controller.adaptive.second_order=false"});
  EXPECT_EQ(t.controller.compensation, "ff+fb+adaptive");
  EXPECT_DOUBLE_EQ(t.controller.adaptive.forgetting_s, 8.0);
  EXPECT_DOUBLE_EQ(t.controller.adaptive.filter_hz, 15.0);
  EXPECT_DOUBLE_EQ(t.controller.adaptive.lead_limit_s, 0.005);
  EXPECT_FALSE(t.controller.adaptive.second_order);
  EXPECT_DOUBLE_EQ(t.controller.adaptive.gain_limit, 0.3);  // the default
  std::string e = error_of(kExample, {"controller.compensation=ff+fb", model, "controller.adaptive.filter=15 Hz"});
  EXPECT_NE(e.find("controller.adaptive"), std::string::npos) << e;
  EXPECT_NE(e.find("applies to controller.compensation ff+adaptive or ff+fb+adaptive"), std::string::npos) << e;
  e = error_of(kExample, {"controller.compensation=ff+adaptive", model, "controller.adaptive.filter=3000 Hz"});
  EXPECT_NE(e.find("controller.adaptive.filter"), std::string::npos) << e;
  e = error_of(kExample, {"controller.compensation=ff+adaptive", model, "controller.adaptive.gain_limit=2"});
  EXPECT_NE(e.find("controller.adaptive.gain_limit"), std::string::npos) << e;
  e = error_of(kExample, {"controller.compensation=ff+adaptive", model, "controller.adaptive.forgetting=0.1 ms"});
  EXPECT_NE(e.find("controller.adaptive.forgetting"), std::string::npos) << e;
  e = error_of(kExample, {"controller.compensation=ff+adaptive", model, "controller.adaptive.speed=1"});
  EXPECT_NE(e.find("controller.adaptive.speed"), std::string::npos) << e;
  e = error_of(kExample, {"controller.compensation=ff+adaptive"});
  EXPECT_NE(e.find("needs controller.model"), std::string::npos) << e;
}

TEST(Config, AxisModelIsPerCartesianDof) {
  const TestDefinition t = load_test(kAxisExample);
  EXPECT_EQ(t.plant.model, "axis");
  EXPECT_DOUBLE_EQ(t.controller.stroke_limit[0], 0.0508);    // 50.8 mm
  EXPECT_NEAR(t.controller.stroke_limit[3], 16.0 * M_PI / 180.0, 1e-15);  // 16 deg
  EXPECT_DOUBLE_EQ(t.plant.force.range[3], 1130.0);          // 1.13 kN m
  // Sections of the other model are refused, not ignored.
  std::string e = error_of(kExample, {"plant.specimen.mass=3"});
  EXPECT_NE(e.find("plant.specimen"), std::string::npos) << e;
  e = error_of(kExample, {"plant.lbcb.pins=/no/such/pins.txt"});
  EXPECT_NE(e.find("/no/such/pins.txt"), std::string::npos) << e;
}

TEST(Config, QuantityUnits) {
  EXPECT_DOUBLE_EQ(parse_quantity("19.9026 N/mm", "stiffness", "f"), 19902.6);
  EXPECT_DOUBLE_EQ(parse_quantity("2 in", "length", "f"), 0.0508);
  EXPECT_DOUBLE_EQ(parse_quantity("4096", "frequency", "f"), 4096.0);
  EXPECT_DOUBLE_EQ(parse_quantity("3 %", "ratio", "f"), 0.03);
  EXPECT_THROW(parse_quantity("1 kg", "stiffness", "f"), ConfigError);
  EXPECT_THROW(parse_quantity("fast", "frequency", "f"), ConfigError);
  EXPECT_THROW(parse_quantity("nan", "length", "f"), ConfigError);
}

TEST(Config, SetOverridesAndChangesTheHash) {
  const TestDefinition a = load_test(kExample);
  const TestDefinition b = load_test(kExample, {"ground_motion.scale=0.05", "rates.control=2048 Hz"});
  EXPECT_DOUBLE_EQ(b.ground_motion.scale, 0.05);
  EXPECT_DOUBLE_EQ(b.control_rate_hz, 2048.0);
  EXPECT_NE(a.hash, b.hash);
  const TestDefinition c = load_test(kExample, {"ground_motion.file=" + std::string(MARTHS_DATA_DIR) +
                                                    "/ground_motions/I-ELC180.AT2"});
  EXPECT_EQ(c.ground_motion.file.filename(), "I-ELC180.AT2");
}

// Hosts hold the test's files under different folders: the hash follows
// their content, not their paths.
TEST(Config, HashCoversFileContentNotPaths) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("marths_hash_" + std::to_string(getpid()));
  const std::filesystem::path a = dir / "a", b = dir / "elsewhere/b";
  for (const auto& d : {a, b}) {
    std::filesystem::create_directories(d);
    std::filesystem::copy_file(std::filesystem::path(MARTHS_DATA_DIR) / "ground_motions/I-ELC180.AT2", d / "gm.AT2");
    std::filesystem::copy_file(std::filesystem::path(MARTHS_DATA_DIR) / "lbcb/small_lbcb_pin_positions_in.txt",
                               d / "pins.txt");
    std::ofstream(d / "t.yaml") << "test: {name: t1}\nground_motion: {file: gm.AT2, scale: 0.03}\n"
                                   "plant: {lbcb: {pins: pins.txt}}\n";
  }
  const TestDefinition ta = load_test(a / "t.yaml"), tb = load_test(b / "t.yaml");
  EXPECT_NE(ta.ground_motion.file, tb.ground_motion.file);
  EXPECT_EQ(ta.hash, tb.hash);
  // The same name with other bytes is another test.
  std::ofstream(b / "gm.AT2", std::ios::app) << "\n";
  EXPECT_NE(load_test(b / "t.yaml").hash, ta.hash);
  std::ofstream(a / "pins.txt", std::ios::app) << "\n";
  EXPECT_NE(load_test(a / "t.yaml").hash, ta.hash);
  std::filesystem::remove_all(dir);
}

TEST(Config, UnknownKeysAreErrors) {
  std::string e = error_of(kExample, {"structure.stifness=1"});
  EXPECT_NE(e.find("structure.stifness"), std::string::npos) << e;
  e = error_of(kExample, {"structure.stifness=1"});
  EXPECT_NE(e.find("structure.stifness"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown key"), std::string::npos) << e;
  EXPECT_NE(e.find("--set"), std::string::npos) << e;
  TempYaml y(minimal("plant: {model: axis, specimen: {mas: 3}}\n"));
  e = error_of(y.path());
  EXPECT_NE(e.find("plant.specimen.mas"), std::string::npos) << e;
  EXPECT_NE(e.find(":3:"), std::string::npos) << "line number expected: " << e;
}

TEST(Config, AnErrorInASetValueNamesSetNotALine) {
  const std::string e = error_of(kExample, {"test.domain_id=300"});
  EXPECT_NE(e.find("test.domain_id: "), std::string::npos) << e;
  EXPECT_NE(e.find("(given with --set)"), std::string::npos) << e;
  EXPECT_NE(e.find("300"), std::string::npos) << "the offending value: " << e;
  EXPECT_EQ(e.find(".yaml:1:"), std::string::npos) << "a line of the file: " << e;
}

TEST(Config, SetPathsAreRelativeToTheWorkingFolder) {
  // In the file, relative to the file's folder (the example's ../../data/...);
  // with --set, relative to where the command runs, as a shell user means it.
  const std::filesystem::path cwd = std::filesystem::current_path();
  std::filesystem::current_path(MARTHS_DATA_DIR);
  const TestDefinition t = load_test(kExample, {"plant.lbcb.pins=lbcb/small_lbcb_pin_positions_in.txt"});
  EXPECT_EQ(t.plant.lbcb.pins,
            (std::filesystem::absolute(MARTHS_DATA_DIR) / "lbcb/small_lbcb_pin_positions_in.txt").lexically_normal());
  EXPECT_TRUE(std::filesystem::exists(load_test(kExample).plant.lbcb.pins));
  const std::string e = error_of(kExample, {"plant.lbcb.pins=../../data/lbcb/small_lbcb_pin_positions_in.txt"});
  std::filesystem::current_path(cwd);
  EXPECT_NE(e.find("plant.lbcb.pins: '"), std::string::npos) << e;
  EXPECT_NE(e.find("does not exist"), std::string::npos) << e;
}

TEST(Config, SensorNoiseFromTheConvertersSnr) {
  // std = range / sqrt(2) * 10^(-snr/20): 80 dB over +-50.8 mm is 3.592 um.
  EXPECT_NEAR(noise_std_from_snr(0.0508, 80.0), 3.5921e-6, 1e-10);
  EXPECT_NEAR(noise_std_from_snr(1.0, 20.0), 0.1 / std::sqrt(2.0), 1e-15);
  const TestDefinition t = load_test(kExample);  // snr: 80 dB on every channel
  EXPECT_NEAR(t.plant.ext.noise_std[0], 3.5921e-6, 1e-10);
  EXPECT_NEAR(t.plant.stroke.noise_std[0], 3.5921e-6, 1e-10);  // X1: +-50.8 mm
  EXPECT_NEAR(t.plant.stroke.noise_std[2], 1.7961e-6, 1e-10);  // Y1: +-25.4 mm
  EXPECT_NEAR(t.plant.force.noise_std[5], 0.62933, 1e-5);       // +-8.9 kN
  // Per channel, and a --set of noise_std replaces the file's snr (and back).
  TestDefinition u = load_test(kExample, {"plant.ext.snr=[80, 80, 80, 80, 80, 86 dB]"});
  EXPECT_NEAR(u.plant.ext.noise_std[5] / u.plant.ext.noise_std[0], std::pow(10.0, -6.0 / 20.0), 1e-12);
  u = load_test(kExample, {"plant.ext.noise_std=0"});
  EXPECT_EQ(u.plant.ext.noise_std[3], 0.0);
  u = load_test(kExample, {"plant.ext.noise_std=0", "plant.ext.snr=60 dB"});  // the last one counts
  EXPECT_NEAR(u.plant.ext.noise_std[0], noise_std_from_snr(0.0508, 60.0), 1e-12);
  std::string e = error_of(TempYaml(minimal(std::string("plant: {lbcb: {pins: ") + MARTHS_DATA_DIR +
                                            "/lbcb/small_lbcb_pin_positions_in.txt}, ext: {snr: 80, noise_std: 0}}\n"))
                               .path());
  EXPECT_NE(e.find("plant.ext.snr: give noise_std or snr, not both"), std::string::npos) << e;
  e = error_of(kExample, {"plant.force.snr=10 dB"});
  EXPECT_NE(e.find("plant.force.snr"), std::string::npos) << e;
  EXPECT_NE(e.find("10"), std::string::npos) << e;
  e = error_of(kExample, {"plant.force.snr=80 Hz"});
  EXPECT_NE(e.find("unit 'Hz' is not a level unit (use dB)"), std::string::npos) << e;
  // Without either key the box's channels take the 80 dB converter.
  const TestDefinition m = load_test(TempYaml(minimal(std::string("plant: {lbcb: {pins: ") + MARTHS_DATA_DIR +
                                                       "/lbcb/small_lbcb_pin_positions_in.txt}}\n"))
                                         .path());
  EXPECT_NEAR(m.plant.ext.noise_std[1], 3.5921e-6, 1e-10);
}

TEST(Config, BadValuesNameFieldAndValue) {
  std::string e = error_of(kExample, {"structure.damping_ratio=150 %"});
  EXPECT_NE(e.find("structure.damping_ratio"), std::string::npos) << e;
  EXPECT_NE(e.find("1.5"), std::string::npos) << e;
  e = error_of(kExample, {"structure.stiffness=19 kg"});
  EXPECT_NE(e.find("unit 'kg'"), std::string::npos) << e;
  e = error_of(kExample, {"rates.control=3000 Hz"});
  EXPECT_NE(e.find("integer multiple"), std::string::npos) << e;
  e = error_of(kExample, {"ground_motion.direction=w"});
  EXPECT_NE(e.find("'w'"), std::string::npos) << e;
  e = error_of(kExample, {"ground_motion.file=/nonexistent.AT2"});
  EXPECT_NE(e.find("/nonexistent.AT2"), std::string::npos) << e;
  e = error_of(kExample, {"controller.stroke_limit=[1 mm, 2 mm]"});
  EXPECT_NE(e.find("list of 6"), std::string::npos) << e;
  e = error_of(kExample, {"scale"});
  EXPECT_NE(e.find("key.path=value"), std::string::npos) << e;
}

const std::filesystem::path kUdpExample =
    std::filesystem::path(MARTHS_SOURCE_DIR) / "deploy/examples/paper-sdof-udp.yaml";

TEST(Config, UdpBackendKeepsTheBoxGeometry) {
  const TestDefinition t = load_test(kUdpExample);
  EXPECT_EQ(t.plant.backend, "udp");
  EXPECT_EQ(t.plant.model, "lbcb");  // plant.udp.kinematics: what the controller commands
  EXPECT_EQ(t.plant.udp.target, "127.0.0.1:25410");
  EXPECT_EQ(t.plant.udp.local_port, 25411);
  EXPECT_DOUBLE_EQ(t.plant.udp.timeout_s, 0.2);
  EXPECT_TRUE(t.plant.udp.start_rig);
  EXPECT_EQ(t.plant.udp.scan_fields.size(), 20u);
  EXPECT_FALSE(t.plant.lbcb.pins.empty());
  // The emulators are unchanged.
  EXPECT_EQ(load_test(kExample).plant.backend, "emulator");
}

TEST(Config, UdpFieldsAreCheckedByName) {
  std::string e = error_of(kUdpExample, {"plant.udp.target=10.0.0.5"});
  EXPECT_NE(e.find("plant.udp.target"), std::string::npos) << e;
  EXPECT_NE(e.find("HOST:PORT"), std::string::npos) << e;
  e = error_of(kUdpExample, {"plant.udp.target=10.0.0.5:70000"});
  EXPECT_NE(e.find("70000"), std::string::npos) << e;
  e = error_of(kUdpExample, {"plant.udp.local_port=0"});
  EXPECT_NE(e.find("plant.udp.local_port"), std::string::npos) << e;
  e = error_of(kUdpExample, {"plant.udp.kinematics=hexapod"});
  EXPECT_NE(e.find("plant.udp.kinematics"), std::string::npos) << e;
  e = error_of(kUdpExample, {"plant.udp.timeout=-1 ms"});
  EXPECT_NE(e.find("plant.udp.timeout"), std::string::npos) << e;
  e = error_of(kUdpExample, {"plant.udp.layout.type=int16"});
  EXPECT_NE(e.find("plant.udp.layout.type"), std::string::npos) << e;
  e = error_of(kUdpExample, {"plant.udp.layout.scan=[command_tick, stroke_0, status]"});
  EXPECT_NE(e.find("plant.udp.layout.scan"), std::string::npos) << e;
  EXPECT_NE(e.find("'stroke_1' is missing"), std::string::npos) << e;
  e = error_of(kUdpExample, {"plant.udp.layout.command=[tick, tick, stroke_cmd_0]"});
  EXPECT_NE(e.find("plant.udp.layout.command"), std::string::npos) << e;
  EXPECT_NE(e.find("given twice"), std::string::npos) << e;
  e = error_of(kUdpExample, {"plant.udp.porty=3"});
  EXPECT_NE(e.find("plant.udp.porty"), std::string::npos) << e;
  e = error_of(kExample, {"plant.udp.target=127.0.0.1:1"});
  EXPECT_NE(e.find("applies to plant.model udp"), std::string::npos) << e;
  e = error_of(kUdpExample, {"plant.udp.target="});
  EXPECT_NE(e.find("plant.udp.target"), std::string::npos) << e;
}

TEST(Config, ReferenceInstrumentAndCalibrationSections) {
  // The emulated instrument: off in a test, on in a calibration pass unless switched off.
  EXPECT_FALSE(load_test(kExample).plant.reference.enabled);
  const TestDefinition c = load_test(kExample, {"calibration.pass=fit", "plant.reference.rate=250 Hz",
                                                "plant.reference.translation_accuracy=0.01 mm"});
  EXPECT_TRUE(c.plant.reference.enabled);
  EXPECT_DOUBLE_EQ(c.plant.reference.rate_hz, 250.0);
  EXPECT_DOUBLE_EQ(c.plant.reference.translation_accuracy, 1e-5);
  EXPECT_EQ(c.calibration.fit_poses, 60);
  EXPECT_DOUBLE_EQ(c.calibration.settle_s, 1.5);
  EXPECT_FALSE(load_test(kExample, {"calibration.pass=fit", "plant.reference.enabled=false"}).plant.reference.enabled);
  // A real-time target has no true pose; a udp calibration's reference is marths-instrument.
  std::string e = error_of(kUdpExample, {"plant.reference.enabled=true"});
  EXPECT_NE(e.find("plant.reference: applies to the emulator"), std::string::npos) << e;
  EXPECT_FALSE(load_test(kUdpExample, {"calibration.pass=fit"}).plant.reference.enabled);
  e = error_of(kAxisExample, {"plant.reference.enabled=true"});
  EXPECT_NE(e.find("plant.reference: applies to plant.model lbcb"), std::string::npos) << e;
  e = error_of(kAxisExample, {"calibration.pass=fit"});
  EXPECT_NE(e.find("calibration.pass"), std::string::npos) << e;
  e = error_of(kExample, {"plant.reference.rate=0 Hz"});
  EXPECT_NE(e.find("plant.reference.rate"), std::string::npos) << e;
  e = error_of(kExample, {"plant.reference.rate=10 kHz"});
  EXPECT_NE(e.find("plant.reference.rate"), std::string::npos) << e;
  e = error_of(kExample, {"plant.reference.translation_accuracy=nan mm"});
  EXPECT_NE(e.find("plant.reference.translation_accuracy"), std::string::npos) << e;
  e = error_of(kExample, {"plant.reference.instrument=" + std::string(40, 'k')});
  EXPECT_NE(e.find("plant.reference.instrument: must be 1 to 31 characters"), std::string::npos) << e;
  e = error_of(kExample, {"calibration.pass=sideways"});
  EXPECT_NE(e.find("calibration.pass"), std::string::npos) << e;
  e = error_of(kExample, {"calibration.settle=1 ms"});
  EXPECT_NE(e.find("calibration.settle"), std::string::npos) << e;
  EXPECT_NE(e.find("calibration.scans 8"), std::string::npos) << e;
  e = error_of(kExample, {"calibration.fit_poses=0"});
  EXPECT_NE(e.find("calibration.fit_poses"), std::string::npos) << e;
  e = error_of(kExample, {"instrument.log=/nonexistent/k600.csv"});
  EXPECT_NE(e.find("instrument.log"), std::string::npos) << e;
  e = error_of(kExample, {"instrument.rotation_accuracy=0 deg"});
  EXPECT_NE(e.find("instrument.rotation_accuracy"), std::string::npos) << e;
}

TEST(Config, UdpWatchdogDefaultsToAFewTicks) {
  TempYaml y(minimal("rates: {simulation: 1024 Hz, control: 2048 Hz}\n"
                     "plant: {model: udp, udp: {target: '127.0.0.1:5000', local_port: 5001, kinematics: axis}}\n"));
  const TestDefinition t = load_test(y.path());
  EXPECT_EQ(t.plant.model, "axis");
  EXPECT_DOUBLE_EQ(t.plant.udp.timeout_s, 8.0 / 2048.0);
  EXPECT_EQ(t.plant.udp.value_type, "float64");
  EXPECT_EQ(t.plant.udp.byte_order, "little");
}

TEST(Config, NonFiniteAndWrongKindOfUnitNameFieldAndValue) {
  std::string e = error_of(kExample, {"structure.stiffness=nan N/mm"});
  EXPECT_NE(e.find("structure.stiffness"), std::string::npos) << e;
  EXPECT_NE(e.find("not finite"), std::string::npos) << e;
  e = error_of(kExample, {"controller.stroke_limit=[50.8 mm, 50.8 mm, 25.4 mm, 25.4 mm, 25.4 mm, inf mm]"});
  EXPECT_NE(e.find("controller.stroke_limit[5]"), std::string::npos) << e;
  e = error_of(kExample, {"qos.lease=1 m"});
  EXPECT_NE(e.find("qos.lease"), std::string::npos) << e;
  EXPECT_NE(e.find("not a time unit"), std::string::npos) << e;
  e = error_of(kExample, {"controller.velocity_limit=5 mm"});
  EXPECT_NE(e.find("not a velocity unit"), std::string::npos) << e;
  e = error_of(kExample, {"controller.ramp_velocity=-5 mm/s"});
  EXPECT_NE(e.find("controller.ramp_velocity"), std::string::npos) << e;
  EXPECT_NE(e.find("-0.005"), std::string::npos) << e;
  e = error_of(kExample, {"structure.frequency=abc"});
  EXPECT_NE(e.find("'abc' is not a number"), std::string::npos) << e;
  e = error_of(kExample, {"test.domain_id=300"});
  EXPECT_NE(e.find("300"), std::string::npos) << e;
}

TEST(Config, VelocityLimitInSi) {
  const TestDefinition t = load_test(kExample, {"controller.velocity_limit=30 mm/s"});
  EXPECT_DOUBLE_EQ(t.controller.velocity_limit, 0.03);
  EXPECT_DOUBLE_EQ(load_test(kExample).controller.velocity_limit, 0.5);
}

TEST(Config, SlowDownForLateTargetsNamesBadValues) {
  const TestDefinition d = load_test(kExample);
  EXPECT_TRUE(d.controller.slow_down);
  EXPECT_DOUBLE_EQ(d.controller.slow_down_at, 1.0);
  // Tied to the step (1/1024 s here): a stop from the nominal rate takes a quarter of the interval.
  EXPECT_DOUBLE_EQ(d.controller.slow_down_time_s, (1.0 / 1024.0) / (2.0 * (1.0 / 1.5 + 0.25)));
  EXPECT_DOUBLE_EQ(load_test(kExample, {"rates.time_scale=4"}).controller.slow_down_time_s,
                   (4.0 / 1024.0) / (2.0 * (1.0 / 1.5 + 0.25)));
  const TestDefinition t =
      load_test(kExample, {"controller.slow_down_at=0.6", "controller.slow_down_time=50 ms", "controller.slow_down=false"});
  EXPECT_DOUBLE_EQ(t.controller.slow_down_at, 0.6);
  EXPECT_DOUBLE_EQ(t.controller.slow_down_time_s, 0.05);
  EXPECT_FALSE(t.controller.slow_down);
  std::string e = error_of(kExample, {"controller.slow_down_at=1.5"});
  EXPECT_NE(e.find("controller.slow_down_at"), std::string::npos) << e;
  EXPECT_NE(e.find("1.5 is outside (0, 1]"), std::string::npos) << e;
  e = error_of(kExample, {"controller.slow_down_at=0"});
  EXPECT_NE(e.find("0 is outside (0, 1]"), std::string::npos) << e;
  e = error_of(kExample, {"controller.slow_down_time=0 s"});
  EXPECT_NE(e.find("controller.slow_down_time"), std::string::npos) << e;
  e = error_of(kExample, {"controller.slow_down_time=20 mm"});
  EXPECT_NE(e.find("not a time unit"), std::string::npos) << e;
  e = error_of(kExample, {"controller.slow_down=sometimes"});
  EXPECT_NE(e.find("controller.slow_down"), std::string::npos) << e;
  EXPECT_NE(e.find("'sometimes' is not true or false"), std::string::npos) << e;
}

TEST(Config, MalformedYamlGivesLine) {
  TempYaml y("test: {name: t1}\nrates: [1, 2\n");
  const std::string e = error_of(y.path());
  EXPECT_NE(e.find("malformed YAML"), std::string::npos) << e;
  EXPECT_NE(e.find("t.yaml"), std::string::npos) << e;
}

TEST(Config, MissingFileAndRequiredFields) {
  EXPECT_NE(error_of("/no/such/test.yaml").find("cannot open"), std::string::npos);
  TempYaml y("test: {name: t1}\n");
  EXPECT_NE(error_of(y.path()).find("ground_motion.file"), std::string::npos);
}

}  // namespace
}  // namespace marths
