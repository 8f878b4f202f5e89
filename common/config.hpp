// Test definitions: YAML in, validated SI values out.
//
// Every value is checked where it is read; an error names the file, the field
// (dotted path), the line and the offending value. Unknown keys are errors,
// so a typo never silently falls back to a default. A quantity may be written
// as a plain number (SI) or as a string with a unit, "19.9026 N/mm", "5 %",
// "1 Hz"; the conversion to SI happens here, at the edge, and nowhere else.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

namespace marths {

struct ConfigError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

using Array6 = std::array<double, 6>;

struct ActuatorConfig {
  double a1b0 = 2.1283e13, a2 = 4.2297e6, a3 = 3.3, beta1 = 425.0, beta2 = 9.9976e4;
  double kp = 1.4;
  // The benchmark's transfer-system gain (command to displacement, 1.0261
  // there); plant.model axis only.
  double gain = 1.0;
};

struct SensorConfig {
  Array6 range{};      // +- full scale, SI
  Array6 noise_std{};  // SI
  int bits = 16;
};

// The rms noise of a converter channel of +-range whose signal-to-noise ratio
// is snr_db: a full-scale sine (rms range/sqrt 2) over the noise's rms.
double noise_std_from_snr(double range, double snr_db);

struct TestDefinition {
  std::filesystem::path file;  // the YAML it came from
  std::string name;            // also the DDS partition
  int domain_id = 0;
  int site = 0;
  double duration_s = 0.0;     // 0: the whole ground-motion record

  double sim_rate_hz = 1024.0;
  double control_rate_hz = 4096.0;
  // Expanded time: each simulation step takes time_scale times its duration
  // in wall-clock time (for wide-area tests); 1 is real time.
  double time_scale = 1.0;
  // Control ticks per simulation step: control_rate / sim_rate * time_scale,
  // an integer by validation.
  int ticks_per_step() const;
  // Simulation steps per wall-clock second: the rate of Target and Restoring.
  double step_rate_hz() const { return sim_rate_hz / time_scale; }

  struct GroundMotionDef {
    std::filesystem::path file;  // absolute
    double scale = 1.0;
    int direction = 0;           // 0 x, 1 y, 2 z
  } ground_motion;               // the first component (the only one in the single form)
  // Every component, one per direction (1 to 3), in the order x, y, z.
  std::vector<GroundMotionDef> ground_motions;

  struct Structure {
    // sdof: the paper's example. shear_building, frame2d, frame3d,
    // matrix_market: a general model integrated by services/numsub.
    std::string type = "sdof";
    // type sdof
    double frequency_hz = 1.0;
    double damping_ratio = 0.05;
    double stiffness = 0.0;           // numerical column, N/m
    double physical_stiffness = 0.0;  // nominal physical column, N/m

    int dofs = 0;                     // model size (all types but sdof: 1)
    // shear_building: one lateral DOF per floor (0 = first) along `direction`.
    std::vector<double> masses;           // kg
    std::vector<double> story_stiffness;  // N/m, story below floor i
    int direction = 0;
    // frame2d (x-z plane) and frame3d: regular moment frames.
    struct Frame {
      int bays = 1, bays_y = 1, stories = 1;
      double bay_width = 6.0, bay_width_y = 6.0, story_height = 3.5;  // m
      double E = 2.0e11, G = 7.7e10;           // Pa
      double A_col = 1.0e-2, I_col = 1.0e-4;   // m^2, m^4 (frame3d: both bending axes)
      double A_beam = 8.0e-3, I_beam = 2.0e-4;
      double J_col = 2.0e-4, J_beam = 1.0e-5;  // frame3d torsion constants, m^4
      double rho_A = 80.0;                     // kg/m
      double floor_mass = 2.0e4;               // kg per floor
    } frame;
    // matrix_market: M, K (and optionally C) files, absolute.
    std::filesystem::path mass_file, stiffness_file, damping_file;
    // Ground influence per direction (x, y, z): empty (none) or one entry per DOF.
    std::array<std::vector<double>, 3> influence;

    struct Damping {
      std::string type = "none";          // none | rayleigh | modal
      // rayleigh: the two anchor frequencies, from `frequencies` or `modes`.
      std::array<double, 2> frequencies_hz{0.0, 0.0};
      std::array<int, 2> modes{0, 0};     // 1-based mode numbers; 0: frequencies given
      std::vector<double> ratios;         // rayleigh: 2; modal: 1 (all modes) or one per mode
    } damping;

    struct Element {
      std::string type;                   // bilinear | bouc_wen
      int i = 0, j = -1;                  // model DOFs; j < 0: to the ground
      double k0 = 0.0, fy = 0.0, alpha = 0.0;             // bilinear and bouc_wen
      double A = 1.0, beta = 0.0, gamma = 0.0, n = 1.0;   // bouc_wen
    };
    std::vector<Element> elements;

    struct Integrator {
      std::string method = "erk4";        // erk4 | sdirk2 | esdirk3 | newmark | cvode
      std::string linear_solver = "klu";  // dense | klu | schur (sdirk2, esdirk3); dense | klu (cvode)
      int newton_iterations = 3;          // sdirk2, esdirk3, newmark
      // cvode (offline reference, lockstep only): CVODE BDF's tolerances;
      // atol for displacements, rotations and Bouc-Wen z (m, rad), atol_velocity
      // for velocities (m/s, rad/s).
      double rtol = 1e-10, atol = 1e-13, atol_velocity = 1e-12;
    } integrator;

    // One experimental interface per site: x_cart = T u(dofs).
    struct Interface {
      int site = 0;
      std::vector<int> dofs;              // model DOFs, 0-based
      std::vector<double> T;              // 6 x dofs.size(), row-major
    };
    std::vector<Interface> interfaces;    // type sdof: one, at test.site
    // The interface this service serves (index into interfaces), by test.site.
    const Interface* interface_of_site(int site) const;
  } structure;

  struct Controller {
    std::string compensation = "none";
    std::filesystem::path calibration;  // marths calibrate's file; empty: nominal geometry
    std::filesystem::path model;        // marths design's file or marths sysid's model.json
    double derivative_lowpass_hz = 0.0;  // low-pass of the target's a and j in the compensator (0: off)
    // Tunable while the test runs (services/controller/parameters.hpp):
    // the feedforward's on/off (at rest), the feedback's gain scale and its
    // authority, a fraction of the design's limit (both 0..1, any time).
    bool feedforward = true;
    double feedback_gain_scale = 1.0;
    double feedback_authority = 1.0;
    Array6 stroke_limit{};     // |stroke_cmd| beyond this trips the interlock (per actuator)
    Array6 pose_limit{};       // |x_cmd| beyond this trips it (Cartesian, paper Table 1)
    double velocity_limit = 0.5;  // |d stroke_cmd / dt| beyond this trips it (m/s; rad/s for axis rotations)
    // After an interlock, an abort or a lost numsub: hold, then ramp to rest.
    double ramp_hold_s = 0.25;
    double ramp_velocity = 0.005;      // m/s, the farthest actuator
    double ramp_acceleration = 0.05;   // m/s^2
    // Realtime: how long the loop may hold still waiting for a late Target
    // (after the slow-down below has brought the test's time to rest) before
    // it stops the test.
    double target_late_hold_s = 0.1;
    // Realtime: event-driven slow-down of the test's time for a late Target
    // (services/controller/late_target_pacer.hpp). The rate of the test's
    // time changes with |rate'| <= 1.5 / slow_down_time and |rate''| <=
    // 6 / slow_down_time^2; a Target still missing at slow_down_at of its
    // interval (fraction), or when a stop at those bounds would otherwise
    // not end before the interval does, slows the test to rest on the
    // predicted path. Off: the interval's end is held at once (a step).
    bool slow_down = true;
    double slow_down_at = 1.0;
    double slow_down_time_s = 0.0;  // default: the step's duration / 1.833 (config.cpp)
    // ff+adaptive, ff+fb+adaptive: the actuator-space adaptation beneath the
    // Cartesian compensation (services/controller/adaptive_stroke.hpp).
    struct Adaptive {
      double forgetting_s = 4.0;     // the estimate's memory
      double filter_hz = 20.0;       // the regression's low-pass (both sides)
      double settle_s = 0.25;        // after a freeze, before it adapts again
      double gain_limit = 0.3, lead_limit_s = 0.02, lead2_limit_s2 = 2e-5;   // |c| per actuator
      double gain_rate = 0.5, lead_rate = 0.02, lead2_rate = 2e-5;          // |dc/dt|, per second
      double min_excitation = 2e-5;  // m: below it no estimation
      bool second_order = true;      // estimate the lead^2 term too
    } adaptive;
  } controller;

  struct Plant {
    // The box's geometry: lbcb, the six-actuator box (paper 3.1); axis, one
    // actuator per Cartesian DOF, aligned with it. With plant.model lbcb or
    // axis the plant service emulates that box; with plant.model udp a
    // real-time target is behind it (backend udp) and the geometry is
    // plant.udp.kinematics. The rest of this section then describes the box
    // marths-rig emulates (the pin file is the controller's nominal geometry
    // either way).
    std::string model = "lbcb";
    std::string backend = "emulator";  // emulator | udp
    // plant.model udp: the target's address, the plant's port, the watchdog
    // and the datagram layout (common/udp/layout.hpp).
    struct Udp {
      std::string target;           // HOST:PORT of the real-time target
      std::string local_host = "0.0.0.0";  // where the plant binds
      int local_port = 0;
      double timeout_s = 0.0;       // watchdog: no valid scan for this long is a fault
      double start_timeout_s = 0.0; // the first scan (default: qos.start_timeout)
      bool start_rig = false;       // marths run starts marths-rig
      std::string rig_host = "127.0.0.1";  // where marths-rig sends its scans from its side: the plant's host
      double start_tolerance = 1e-3;  // m: the farthest a reported start stroke may be from rest
      std::vector<std::string> command_fields, scan_fields;
      std::string value_type = "float64", byte_order = "little";
    } udp;
    std::array<ActuatorConfig, 6> actuator{};
    // axis model: per-DOF moving mass, damping and stiffness.
    Array6 mass{}, damping{}, stiffness{};
    // lbcb model: geometry, platform, reaction frame and the column specimen.
    struct Lbcb {
      std::filesystem::path pins;        // pin file (inches), absolute
      double pin_error = 0.003;          // std of the as-built pin errors, m
      std::uint64_t pin_seed = 1;
      double string_pot_offset = 0.5;    // anchors this far from the platform, m
      Array6 frame_stiffness{};          // N/m per actuator
      double platform_mass = 15.0;       // kg
      std::array<double, 3> platform_inertia{0.115625, 0.15625, 0.265625};  // kg m^2
    } lbcb;
    struct Column {
      double lateral_stiffness = 19902.6;  // N/m, 12 E I / L^3
      double length = 0.3, diameter = 0.1, poisson = 0.49;
      double lateral_damping = 50.0;       // N s/m (stiffness-proportional)
    } column;
    SensorConfig stroke, force, ext;
    std::uint64_t seed = 1;
    // plant.uncertainty.seed: the plant draws the RTHS benchmark's
    // uncertainty (services/plant/uncertainty.hpp) with it; absent: nominal.
    bool uncertainty = false;
    std::uint64_t uncertainty_seed = 0;
    double uncertainty_stiffness_std = 0.0;  // N/m; 0: relative, 20 %
    // plant.reference: the emulated LBCB's reference instrument (an emulated
    // Krypton K600 optical CMM), publishing the platform's true pose within
    // its accuracy (uniform +-) on ReferencePose at `rate_hz`. On with a
    // calibration pass (calibration.pass) unless plant.reference.enabled is
    // false; never with plant.model udp (a rig's instrument is
    // marths-instrument).
    struct Reference {
      bool enabled = false;
      std::string instrument = "k600-emulated";
      double rate_hz = 100.0;
      double translation_accuracy = 0.02e-3;          // m
      double rotation_accuracy = 0.02e-3 / 0.15;      // rad: 0.02 mm over the platform's 0.15 m half size
      std::uint64_t seed = 7;
    } reference;
  } plant;

  struct Qos {
    double deadline_factor = 4.0;  // deadline = period * factor
    double lease_s = 1.0;
    double start_timeout_s = 20.0; // discovery and readiness
    double step_timeout_s = 5.0;   // lockstep: longest wait for a peer's sample
    double flush_timeout_s = 30.0; // at exit: longest wait for readers to acknowledge
    // Expected one-way latency of the link between numsub and the controller
    // when they run at different sites (a hosts file's link_latency); the
    // deadline of Target and Restoring allows a round trip of it.
    double link_latency_s = 0.0;
  } qos;

  struct Realtime {
    int priority = 80;
    int controller_cpu = 1;
    int plant_cpu = 1;
    int numsub_cpu = -1;        // -1: not pinned
    bool lock_memory = true;
    // Every other thread of the services (DDS's, status, numsub, recorder,
    // launcher) off controller_cpu and plant_cpu, where the machine has others.
    bool keep_off_loop_cpus = true;
  } realtime;

  // `marths sysid` (section sysid, optional): the excitation that
  // marths-excite publishes as Target, and the estimate's parameters.
  struct SysId {
    double duration_s = 60.0;                 // excitation length, fades included
    double band_low_hz = 0.1, band_high_hz = 25.0;
    // Per DOF, m / rad: within 80 % of controller.velocity_limit's 0.5 m/s
    // on every stroke of the paper's box over the 25 Hz band.
    Array6 rms{0.75e-3, 0.75e-3, 0.75e-3, 0.2 * 3.14159265358979323846 / 180.0, 0.2 * 3.14159265358979323846 / 180.0,
               0.2 * 3.14159265358979323846 / 180.0};
    double fade_s = 1.0;                      // cosine fade-in and fade-out
    std::uint64_t seed = 1;
    double segment_s = 2.0;                   // Welch segment (Hann, 50 % overlap)
    int order = 4;                            // common denominator order per output
  } sysid;

  // `marths calibrate` (section calibration, optional): the quasi-static
  // pattern that marths-excite publishes as Target in place of the sysid
  // excitation when `pass` is fit or validation. Each pose is ramped to
  // (cosine, ramp_s) and held (settle_s, then the scan window); the fit
  // averages `scans` DAQ scans at the end of each hold and takes the
  // reference instrument's sample nearest to them.
  struct Calibration {
    std::string pass = "none";   // none | fit (validation poses, then fitting poses) | validation
    int fit_poses = 60;
    int validation_poses = 30;
    std::uint64_t seed = 11;     // fitting poses; the validation poses use seed + 1
    double ramp_s = 0.5;
    double settle_s = 1.5;
    int scans = 8;
  } calibration;

  // A rig's reference instrument (section instrument, optional): with `log`
  // set, `marths run` starts marths-instrument, which publishes the log (csv:
  // time, x, y, z, rx, ry, rz; services/instrument/) on ReferencePose as the
  // test's time reaches each row's. time_offset is added to the log's times to
  // put them on the test's clock (s since the start); NaN: `auto`, estimated
  // offline from a pass's record (marths calibrate --refit, time_match.hpp).
  struct Instrument {
    std::filesystem::path log;
    std::string id = "instrument";
    double time_offset_s = 0.0;
    double translation_accuracy = 0.02e-3;      // m, as stated by the instrument's maker
    double rotation_accuracy = 0.02e-3 / 0.15;  // rad
  } instrument;

  // Where the Target comes from (section numerical, optional): numsub, from
  // the structure and ground_motion sections, or an OpenFresco client (an
  // OpenSees model) through marths-openfresco (docs/opensees.md).
  struct Numerical {
    std::string source = "numsub";       // numsub | openfresco
    std::string protocol = "simapp";     // simapp (element genericClient) | actor (expSite ShadowSite)
    int port = 8090;
    std::string bind = "127.0.0.1";      // IPv4 address to listen on
    std::vector<std::string> allow;      // client IPv4 addresses; empty: any that reaches `bind`
    // The client model's units; marths converts to SI and back.
    std::string length_unit = "m", force_unit = "N";
    double length_factor = 1.0, force_factor = 1.0;  // SI per client unit
    double timeout_s = 4.0;              // longest silence of a stepping client (< qos.step_timeout)
    double connect_timeout_s = 300.0;    // longest wait for the client to connect and set up
    // The client's DOFs (its trial vector) to the interface's Cartesian
    // DOFs: x_cart = T d, 6 x n_dofs row-major.
    int n_dofs = 1;
    std::vector<double> T{1, 0, 0, 0, 0, 0};
    // The answers to getInitialStiff, getTangentStiff, getDamp, getMass:
    // n_dofs x n_dofs row-major, in the client's units (force/length,
    // force*time/length, force*time^2/length); zeros when not given.
    std::vector<double> initial_stiffness, tangent_stiffness, damping, mass;
    // The test ends at this step at the latest (the client decides when
    // before: shutdown, die or a closed connection).
    std::uint64_t max_steps = 10000000;
  } numerical;
  // evaluation.benchmark_j: the run's summary gives the RTHS benchmark's
  // criteria J1..J9 against the whole structure (services/marths/benchmark_eval.hpp).
  struct Evaluation {
    bool benchmark_j = false;
  } evaluation;

  std::string canonical_yaml;  // the definition after --set, as YAML
  // FNV-1a of the values after --set, with each referenced file (record,
  // pins, calibration) by the hash of its bytes, not its path: all services
  // must agree, on any host and under any folder.
  std::uint64_t hash = 0;
};

// Loads and validates a test definition. `overrides` are "key.path=value"
// strings (the launcher's --set); a key that the schema does not know is an
// error naming it. Relative file paths resolve against the YAML's folder.
TestDefinition load_test(const std::filesystem::path& file,
                         const std::vector<std::string>& overrides = {});

// Parses "19.9026 N/mm" style quantities; `dimension` is one of "length",
// "stiffness", "frequency", "force", "mass", "damping", "time", "ratio",
// "angle", "number". Throws ConfigError naming `field`.
double parse_quantity(const std::string& text, const std::string& dimension,
                      const std::string& field);

}  // namespace marths
