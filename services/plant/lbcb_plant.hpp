// The emulated six-actuator LBCB (paper 3.1) as a pure model: no DDS inside.
//
// A rigid platform (mass, 3x3 inertia) is moved by six servo-hydraulic
// actuators along their pin-to-pin axes; a rubber cantilever column under the
// platform is the specimen. Each actuator follows the RTHS benchmark model
// (see plant_model.hpp), closed on its own LVDT:
//   servo-valve  q'' + β1 q' + β2 q = a1b0·kp·(stroke_cmd − s)
//   actuator     f'  = q − a3 f − a2 s'        (s: piston stroke, the LVDT)
// The actuators are coupled through the platform (control–structure
// interaction acts on the common body), so the six loops interact.
//
// Reaction-frame flexibility: a spring k_frame in series with each actuator.
// The massless piston transmits f, so the frame mount yields f/k_frame and
// the true pin-to-pin length change is ℓ = s − f/k_frame: the LVDT over-reads
// the platform motion under load, which is why the controller measures with
// the external string pots (true lengths, their own anchors).
//
// The plant uses the TRUE geometry (as built: nominal plus pin errors); the
// controller uses the nominal one, so kinematic errors are emulated too.
//
// Integration: fixed-step RK4 with `substeps` per control period, the
// command held (zero-order hold) over the period. With substeps = 0 the
// constructor picks the smallest count with |λ|max·h ≤ 0.25 for the
// linearisation at rest (|λ|max ≈ 1.4e3 1/s for the defaults: 2 substeps at
// 4096 Hz, 3 at 2048 Hz, 6 at 1024 Hz; see substeps()). RK4's stability
// limit is |λh| ≈ 2.8, and at 0.25 its amplitude error on the fastest mode
// is below 1e-5 per step. The constructor also rejects a closed loop whose
// linearisation is not stable.
//
// Gravity is not modelled: the servo loop takes the platform's weight as a
// constant offset that does not affect the dynamics about the rest pose.
#pragma once

#include <array>
#include <cstdint>
#include <random>

#include <Eigen/Dense>

#include "common/lbcb_geometry.hpp"
#include "common/lbcb_kinematics.hpp"
#include "services/plant/plant_model.hpp"

namespace marths::plant {

// A cantilever column fixed at its base, a distance `length` below the
// platform reference point, its top attached to the platform at the
// reference point; Euler–Bernoulli, circular section. E follows from the
// required lateral stiffness 12EI/L³; G = E/(2(1+ν)).
struct ColumnParams {
  double lateral_stiffness = 19902.6;  // N/m, 12EI/L³ (paper: 19.9026 N/mm)
  double length = 0.3;                 // m
  double diameter = 0.1;               // m
  double poisson = 0.49;               // rubber: nearly incompressible
  // Stiffness-proportional damping C = β K; the default gives 50 N·s/m
  // laterally, the single-axis plant's value.
  double beta = 50.0 / 19902.6;  // s
  // Throws std::invalid_argument naming the field and value.
  void validate() const;
  // 6x6 stiffness at the top in pose coordinates (x, y, z, θx, θy, θz).
  Eigen::Matrix<double, 6, 6> stiffness() const;
};

// The moving body: platform plus the pistons' share. 15 kg, with the inertia
// of a 0.35 x 0.30 x 0.05 m plate of that mass. Why not the single-axis
// plant's 29.13 kg: the benchmark loop (kp = 1.4) loses stability when one
// actuator drives more than ~30 kg, and Y1 alone, inclined ~15°, carries the
// whole platform in y: at 29.13 kg the coupled box has a growing 40 Hz mode,
// at 20 kg a 49 Hz mode with 0.2 % damping; at 15 kg the least damped mode
// is a rotational oil-column mode near 180 Hz with about 0.8 %.
struct PlatformParams {
  double mass = 15.0;                                   // kg
  Eigen::Vector3d inertia{0.115625, 0.15625, 0.265625};  // kg m², principal, platform frame
};

struct LbcbPlantParams {
  lbcb::Geometry actuators;   // TRUE actuator pin geometry (as built)
  lbcb::Geometry string_pots; // TRUE string-pot anchors/attachments
  std::array<ActuatorParams, 6> actuator{};
  PlatformParams platform{};
  ColumnParams column{};
  std::array<double, 6> frame_stiffness{5e7, 5e7, 5e7, 5e7, 5e7, 5e7};  // N/m, per actuator
  std::array<SensorParams, 6> stroke{};  // LVDTs, m
  std::array<SensorParams, 6> force{};   // load cells, N
  std::array<SensorParams, 6> ext{};     // string pots, m
  lbcb::Capacity capacity = lbcb::small_lbcb_capacity();
  // Interlock ramp toward rest after a trip: hold, then bounded velocity
  // and acceleration in actuator space (each actuator within both bounds).
  double interlock_hold = 0.25;         // s
  double interlock_velocity = 0.005;    // m/s
  double interlock_acceleration = 0.05; // m/s²
  int substeps = 0;                     // RK4 substeps per step; 0: automatic
  std::uint64_t seed = 1;

  // The 1/5-scale box: nominal pins from `pin_file`, string pots 0.5 m along
  // the axes, both perturbed by N(0, pin_sigma²) per coordinate (seeds
  // `pin_seed` and `pin_seed + 1`); noise 5 µm and 2 N, 16-bit channels over
  // the Table 1 strokes, ±8.9 kN load cells and ±50.8 mm pots.
  static LbcbPlantParams small_lbcb(const std::string& pin_file, double pin_sigma = 0.003,
                                    std::uint64_t pin_seed = 1);
  // Throws std::invalid_argument naming the field and the value.
  void validate() const;
};

enum class InterlockReason : std::uint8_t {
  kNone,
  kCommandNotFinite,  // index: actuator
  kCommandStroke,     // index: actuator; value: the command, m
  kStroke,            // index: actuator; value: the LVDT stroke, m
  kPose,              // index: DOF 0..5; value: m or rad
  kForce,             // index: DOF 0..5 of the actuators' wrench; value: N or N m
  kStateNotFinite,    // index: -1
};
const char* to_string(InterlockReason r) noexcept;

struct InterlockStatus {
  bool tripped = false;
  InterlockReason reason = InterlockReason::kNone;
  int index = -1;
  double value = 0.0;
  double limit = 0.0;
  std::uint64_t step = 0;  // the step() call that tripped (0-based)
  bool at_rest = false;    // the ramp has reached the rest position
};

class LbcbPlant {
 public:
  static constexpr int kStates = 30;  // t, θ, v, ω, then (q, q', f) per actuator
  using State = Eigen::Matrix<double, kStates, 1>;

  // dt: the control period. Throws std::invalid_argument on bad parameters,
  // a closed loop that is not stable, or an RK4 step that would be.
  LbcbPlant(const LbcbPlantParams& params, double dt);

  // Real-time safe (noexcept, no allocation): one control period with the
  // commanded strokes held; checks the command and the resulting state
  // against the capacities and trips the interlock on a breach.
  void step(const lbcb::Vec6& stroke_cmd) noexcept;
  // Real-time safe: one DAQ scan of the current state.
  void measure(DaqReading& out) noexcept;

  const InterlockStatus& interlock() const noexcept { return interlock_; }
  // Clears a latched trip once the ramp is at rest; returns false otherwise.
  bool reset_interlock() noexcept;

  // True (noise-free) quantities, for tests.
  lbcb::Vec6 pose() const noexcept;
  lbcb::Vec6 velocity() const noexcept;          // (v, ω), world frame
  lbcb::Vec6 lengths() const noexcept;           // true pin-to-pin length changes ℓ
  lbcb::Vec6 strokes() const noexcept;           // LVDT: s = ℓ + f/k_frame
  lbcb::Vec6 forces() const noexcept;            // actuator forces f
  lbcb::Vec6 string_pot_lengths() const noexcept;
  lbcb::Vec6 specimen_wrench() const noexcept;   // force/moment of the column on the platform
  const lbcb::Vec6& applied_command() const noexcept { return applied_; }
  const lbcb::LbcbKinematics& true_kinematics() const noexcept { return kin_; }
  const Eigen::Matrix<double, 6, 6>& column_stiffness() const noexcept { return k_col_; }
  double dt() const noexcept { return dt_; }
  int substeps() const noexcept { return substeps_; }
  double fastest_mode() const noexcept { return lambda_max_; }  // |λ|max at rest, 1/s
  // Closed-loop poles of the linearisation at rest (1/s), for tests and tuning.
  const Eigen::VectorXcd& poles() const noexcept { return poles_; }
  const State& state() const noexcept { return x_; }

  // The linearisation at rest, state' = a·state + b·stroke_cmd (state as
  // state(), central differences; exact up to rounding, see the
  // constructor), with the diagonal power-of-two scaling `balance` = diag(D)
  // for which D⁻¹ a D is balanced (Parlett–Reinsch): the servo gain sits
  // beside unit entries, so eigenvalues and matrix functions are computed on
  // the balanced matrices. Not real-time safe (allocates).
  struct Linearization {
    Eigen::MatrixXd a, b;
    Eigen::VectorXd balance;
  };
  Linearization linearize() const;

 private:
  State rhs(const State& x, const lbcb::Vec6& cmd) const noexcept;
  void check_state() noexcept;
  void trip(InterlockReason r, int index, double value, double limit) noexcept;
  void ramp() noexcept;

  LbcbPlantParams p_;
  lbcb::LbcbKinematics kin_;
  double dt_;
  int substeps_ = 1;
  double lambda_max_ = 0.0;
  Eigen::VectorXcd poles_;
  Eigen::Matrix<double, 6, 6> k_col_;
  Eigen::Matrix<double, 6, 6> c_col_;
  std::array<double, 6> rest_len_{};
  State x_ = State::Zero();
  lbcb::Vec6 applied_{};
  lbcb::Vec6 last_safe_{};
  InterlockStatus interlock_{};
  std::uint64_t steps_ = 0;
  double hold_left_ = 0.0;
  double ramp_pos_ = 0.0;   // remaining distance to rest, m (largest actuator)
  double ramp_vel_ = 0.0;   // m/s, ≥ 0 toward rest
  double ramp_span_ = 0.0;  // initial remaining distance
  lbcb::Vec6 ramp_from_{};
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
};

}  // namespace marths::plant
