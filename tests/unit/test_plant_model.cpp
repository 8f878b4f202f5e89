#include "services/plant/plant_model.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <complex>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <new>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

// Counts heap allocations so the real-time calls can be shown to make none.
namespace {
std::atomic<long> g_allocations{0};
}  // namespace

void* operator new(std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

namespace marths::plant {
namespace {

constexpr double kDt = 1.0 / 4096.0;
constexpr double kTwoPi = 2.0 * std::numbers::pi;

// The closed-loop transfer function written out as polynomials, independent
// of the state-space matrices used by the model.
std::complex<double> analytic_tf(const ActuatorParams& a, const SpecimenParams& sp, double f_hz) {
  const std::complex<double> s(0.0, kTwoPi * f_hz);
  const std::complex<double> spec = sp.mass * s * s + sp.damping * s + sp.stiffness;
  const std::complex<double> valve = s * s + a.beta1 * s + a.beta2;
  const double g = a.a1b0 * a.kp;
  return g / (spec * (s + a.a3) * valve + a.a2 * s * valve + g);
}

double dc_gain(const ActuatorParams& a, const SpecimenParams& sp) {
  const double g = a.a1b0 * a.kp;
  return g / (sp.stiffness * a.a3 * a.beta2 + g);
}

Vec6 all(double v) { return {v, v, v, v, v, v}; }

// The continuous equations integrated directly, for comparison with the
// exact discretisation.
using State = std::array<double, 5>;  // q, q', f, x, x'

State rhs(const ActuatorParams& a, const SpecimenParams& sp, const State& s, double u) {
  return {s[1],
          -a.beta1 * s[1] - a.beta2 * s[0] + a.a1b0 * a.kp * (u - s[3]),
          s[0] - a.a3 * s[2] - a.a2 * s[4],
          s[4],
          (s[2] - sp.damping * s[4] - sp.stiffness * s[3]) / sp.mass};
}

State axpy(const State& s, double h, const State& k) {
  State r{};
  for (std::size_t j = 0; j < r.size(); ++j) r[j] = s[j] + h * k[j];
  return r;
}

void rk4(const ActuatorParams& a, const SpecimenParams& sp, State& s, double u, double h) {
  const State k1 = rhs(a, sp, s, u);
  const State k2 = rhs(a, sp, axpy(s, h / 2, k1), u);
  const State k3 = rhs(a, sp, axpy(s, h / 2, k2), u);
  const State k4 = rhs(a, sp, axpy(s, h, k3), u);
  for (std::size_t j = 0; j < s.size(); ++j) s[j] += h / 6 * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]);
}

TEST(PlantModel, FrequencyResponseMatchesAnalyticTransferFunction) {
  PlantParams p;
  // A different specimen on one axis shows the axes are modelled separately.
  p.specimen[4] = {20.0, 50.0, 1.0e4};
  const AxisPlant plant(p, kDt);
  for (int i : {0, 4}) {
    for (double f : {0.1, 1.0, 10.0, 25.0}) {
      const std::complex<double> expected = analytic_tf(p.actuator[i], p.specimen[i], f);
      const std::complex<double> got = plant.frequency_response(i, f);
      EXPECT_LT(std::abs(got - expected) / std::abs(expected), 1e-9) << "axis " << i << " f " << f;
    }
  }
  // Reference values computed independently (numpy) for the defaults.
  const std::complex<double> h1 = plant.frequency_response(0, 1.0);
  EXPECT_NEAR(std::abs(h1), 0.99819, 5e-5);
  EXPECT_NEAR(-std::arg(h1) / kTwoPi * 1e3, 14.244, 0.005);  // ms
  EXPECT_NEAR(std::abs(plant.frequency_response(0, 0.0)), dc_gain(p.actuator[0], p.specimen[0]),
              1e-12);
  EXPECT_THROW((void)plant.frequency_response(6, 1.0), std::out_of_range);
  EXPECT_THROW((void)plant.frequency_response(-1, 1.0), std::out_of_range);
}

// The RTHS benchmark's transfer system as distributed: G_plant = gain G_s G0
// / (1 + G_s G0), G0 = G_a G_e / (1 + G_a G_e G_csi), written here from its
// blocks (data/rths_benchmark/README.distributed.md); the model with kp 1
// and gain 1.0261 must be it. Reference values (numpy, the same formula):
// |H| 0.91591 and 23.741 ms at 3.6 Hz, DC gain 1.00751.
TEST(PlantModel, BenchmarkTransferSystemWithItsGain) {
  PlantParams p;
  p.actuator[0].kp = 1.0;
  p.actuator[0].gain = 1.0261;
  const double me = 29.13, ke = 1190e3, ce = 2 * 0.0097 * std::sqrt(ke * me);
  p.specimen[0] = {me, ce, ke};
  const AxisPlant plant(p, kDt);
  const ActuatorParams& a = p.actuator[0];
  for (double f : {0.01, 1.0, 3.6, 16.0, 38.0}) {
    const std::complex<double> s(0.0, kTwoPi * f);
    const std::complex<double> gs = a.a1b0 / (s * s + a.beta1 * s + a.beta2), ga = 1.0 / (s + a.a3),
                               ge = 1.0 / (me * s * s + ce * s + ke), gcsi = a.a2 * s;
    const std::complex<double> g0 = ga * ge / (1.0 + ga * ge * gcsi);
    const std::complex<double> expected = a.gain * gs * g0 / (1.0 + gs * g0);
    EXPECT_LT(std::abs(plant.frequency_response(0, f) - expected) / std::abs(expected), 1e-9) << f;
  }
  const std::complex<double> h = plant.frequency_response(0, 3.6);
  EXPECT_NEAR(std::abs(h), 0.91591, 5e-5);
  EXPECT_NEAR(-std::arg(h) / (kTwoPi * 3.6) * 1e3, 23.741, 0.005);
  EXPECT_NEAR(std::abs(plant.frequency_response(0, 0.0)), 1.00751, 5e-5);
  p.actuator[0].gain = 0.0;
  EXPECT_THROW(AxisPlant(p, kDt), std::invalid_argument);
}

TEST(PlantModel, StepSettlesAtDcGain) {
  const PlantParams p;
  AxisPlant plant(p, kDt);
  const double cmd = 1e-3;
  for (int k = 0; k < 2 * 4096; ++k) plant.step(all(cmd));
  const double expected = cmd * dc_gain(p.actuator[0], p.specimen[0]);
  for (int i = 0; i < 6; ++i) {
    EXPECT_NEAR(plant.displacement(i), expected, 1e-6 * expected) << "axis " << i;
    EXPECT_NEAR(plant.velocity(i), 0.0, 1e-9);
    EXPECT_NEAR(plant.force(i), p.specimen[i].stiffness * expected, 1e-6 * 20.0);
  }
}

TEST(PlantModel, ExactDiscretisationMatchesFineRk4) {
  PlantParams p;
  p.specimen[1] = {10.0, 0.0, 0.0};  // free mass, undamped: the loop alone holds it
  constexpr int kSub = 64;
  const double cmd = 1e-3;
  for (int i : {0, 1}) {
    State ref{};
    AxisPlant fresh(p, kDt);
    double max_err = 0.0;
    double max_force_err = 0.0;
    for (int k = 0; k < 2048; ++k) {  // 0.5 s
      fresh.step(all(cmd));
      for (int j = 0; j < kSub; ++j) rk4(p.actuator[i], p.specimen[i], ref, cmd, kDt / kSub);
      max_err = std::max(max_err, std::abs(fresh.displacement(i) - ref[3]));
      max_force_err = std::max(max_force_err, std::abs(fresh.force(i) - ref[2]));
    }
    EXPECT_LT(max_err, 1e-9) << "axis " << i;
    EXPECT_LT(max_force_err, 1e-6) << "axis " << i;
    std::printf("axis %d: max |x - x_rk4| = %.3e m, max |f - f_rk4| = %.3e N\n", i, max_err,
                max_force_err);
  }
}

TEST(PlantModel, AxesAreIndependent) {
  const PlantParams p;
  AxisPlant plant(p, kDt);
  Vec6 cmd{};
  cmd[2] = 2e-3;
  for (int k = 0; k < 1000; ++k) plant.step(cmd);
  for (int i = 0; i < 6; ++i) {
    if (i == 2) {
      EXPECT_GT(plant.displacement(i), 1e-3);
    } else {
      EXPECT_EQ(plant.displacement(i), 0.0);
      EXPECT_EQ(plant.force(i), 0.0);
    }
  }
}

TEST(PlantModel, SineTrackingDelayMatchesTransferFunctionPhase) {
  const PlantParams p;
  AxisPlant plant(p, kDt);
  const double f = 1.0;
  const double w = kTwoPi * f;
  const double amp = 5e-3;
  const int n = 5 * 4096;
  const int skip = 2 * 4096;  // slowest pole ~ -8.8 1/s: transient < 1e-7 after 2 s
  double ss = 0.0;
  double sc = 0.0;
  for (int k = 0; k < n; ++k) {
    const double t = k * kDt;
    if (k >= skip) {
      ss += plant.displacement(0) * std::sin(w * t);
      sc += plant.displacement(0) * std::cos(w * t);
    }
    plant.step(all(amp * std::sin(w * t)));
  }
  // Whole periods at an integer number of samples per period: sin and cos
  // are exactly orthogonal, so this is the least-squares fit.
  const double m = n - skip;
  const double a = 2.0 * ss / m;
  const double b = 2.0 * sc / m;
  const double delay = -std::atan2(b, a) / w;
  const double gain = std::hypot(a, b) / amp;

  const std::complex<double> h = plant.frequency_response(0, f);
  // A zero-order hold delays the command by half a step on average, on top
  // of the continuous plant's own phase.
  const double expected = -std::arg(h) / w + kDt / 2;
  EXPECT_NEAR(delay, expected, 0.05e-3);
  EXPECT_NEAR(gain, std::abs(h), 1e-4);
  std::printf("1 Hz: measured delay %.4f ms, TF phase delay %.4f ms (+ dt/2 = %.4f ms), "
              "gain %.6f vs %.6f\n",
              delay * 1e3, -std::arg(h) / w * 1e3, expected * 1e3, gain, std::abs(h));
}

TEST(PlantModel, Quantize) {
  const double range = 0.0508;
  const int bits = 16;
  const double lsb = 2.0 * range / 65536.0;
  EXPECT_EQ(quantize(0.0, range, bits), 0.0);
  EXPECT_DOUBLE_EQ(quantize(0.4 * lsb, range, bits), 0.0);
  EXPECT_DOUBLE_EQ(quantize(0.6 * lsb, range, bits), lsb);
  EXPECT_DOUBLE_EQ(quantize(-0.6 * lsb, range, bits), -lsb);
  EXPECT_DOUBLE_EQ(quantize(1.49 * lsb, range, bits), lsb);
  EXPECT_DOUBLE_EQ(quantize(1.51 * lsb, range, bits), 2.0 * lsb);
  EXPECT_DOUBLE_EQ(quantize(1000.3 * lsb, range, bits), 1000.0 * lsb);
  EXPECT_DOUBLE_EQ(quantize(1e-2, range, bits), std::round(1e-2 / lsb) * lsb);
  // Mid-tread codes -32768..32767: the ends are -range and range - 1 LSB.
  EXPECT_DOUBLE_EQ(quantize(range - 0.2 * lsb, range, bits), range - lsb);
  EXPECT_DOUBLE_EQ(quantize(range, range, bits), range - lsb);
  EXPECT_DOUBLE_EQ(quantize(1.0, range, bits), range - lsb);
  EXPECT_DOUBLE_EQ(quantize(std::numeric_limits<double>::infinity(), range, bits), range - lsb);
  EXPECT_DOUBLE_EQ(quantize(-range, range, bits), -range);
  EXPECT_DOUBLE_EQ(quantize(-1.0, range, bits), -range);
  EXPECT_LE(quantize(1e300, range, bits), range);
  EXPECT_TRUE(std::isnan(quantize(std::numeric_limits<double>::quiet_NaN(), range, bits)));
  // Every output is a whole number of LSBs.
  for (double v = -0.06; v < 0.06; v += 1.2345e-4) {
    const double q = quantize(v, range, bits);
    EXPECT_DOUBLE_EQ(q / lsb, std::round(q / lsb));
    EXPECT_LE(std::abs(q - std::clamp(v, -range, range - lsb)), lsb / 2 + 1e-18);
  }
}

TEST(PlantModel, MeasureReadsQuantisedState) {
  PlantParams p;
  for (auto& f : p.force) f.range = 5e4;
  AxisPlant plant(p, kDt);
  for (int k = 0; k < 500; ++k) plant.step(all(3e-3));
  DaqReading r;
  plant.measure(r);
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(r.stroke[i], quantize(plant.displacement(i), p.stroke[i].range, p.stroke[i].bits));
    EXPECT_EQ(r.ext[i], r.stroke[i]);
    EXPECT_EQ(r.force[i], quantize(plant.force(i), p.force[i].range, p.force[i].bits));
    EXPECT_NE(r.force[i], 0.0);
  }
}

TEST(PlantModel, NoiseStatisticsAndDeterminism) {
  PlantParams p;
  const double lsb = 2.0 * p.stroke[0].range / 65536.0;
  for (auto& s : p.stroke) s.noise_std = 5e-6;
  for (auto& s : p.ext) s.noise_std = 2e-6;
  for (auto& f : p.force) {
    f.range = 5e4;
    f.noise_std = 1.0;
  }
  p.seed = 42;
  AxisPlant a(p, kDt);
  AxisPlant b(p, kDt);
  const int n = 20000;
  std::vector<double> xs;
  xs.reserve(n);
  DaqReading ra;
  DaqReading rb;
  bool identical = true;
  for (int k = 0; k < n; ++k) {
    a.measure(ra);
    b.measure(rb);
    identical = identical && ra.stroke == rb.stroke && ra.force == rb.force && ra.ext == rb.ext;
    xs.push_back(ra.stroke[3]);
  }
  EXPECT_TRUE(identical);
  double mean = 0.0;
  for (double x : xs) mean += x;
  mean /= n;
  double var = 0.0;
  for (double x : xs) var += (x - mean) * (x - mean);
  const double sd = std::sqrt(var / (n - 1));
  const double expected = std::sqrt(5e-6 * 5e-6 + lsb * lsb / 12.0);
  EXPECT_NEAR(sd, expected, 0.1 * expected);
  EXPECT_NEAR(mean, 0.0, 5.0 * expected / std::sqrt(n));

  p.seed = 43;
  AxisPlant c(p, kDt);
  DaqReading rc;
  c.measure(rc);
  a.measure(ra);
  EXPECT_NE(rc.stroke, ra.stroke);
}

TEST(PlantModel, StepAndMeasureDoNotAllocate) {
  PlantParams p;
  for (auto& s : p.stroke) s.noise_std = 1e-6;
  AxisPlant plant(p, kDt);
  DaqReading r;
  const long before = g_allocations.load();
  for (int k = 0; k < 1000; ++k) {
    plant.step(all(1e-3));
    plant.measure(r);
  }
  EXPECT_EQ(g_allocations.load(), before);
}

std::string invalid_message(const PlantParams& p, double dt = kDt) {
  try {
    AxisPlant plant(p, dt);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

TEST(PlantModel, ValidateNamesTheField) {
  {
    PlantParams p;
    p.specimen[0].mass = -1.0;
    EXPECT_EQ(invalid_message(p), "plant.specimen[0].mass = -1: must be > 0");
    EXPECT_THROW(p.validate(), std::invalid_argument);
  }
  struct Case {
    void (*edit)(PlantParams&);
    const char* needle;
  };
  const Case cases[] = {
      {[](PlantParams& p) { p.specimen[2].mass = 0.0; }, "specimen[2].mass = 0"},
      {[](PlantParams& p) { p.specimen[2].mass = std::nan(""); }, "specimen[2].mass = nan"},
      {[](PlantParams& p) { p.specimen[1].stiffness = -5.0; }, "specimen[1].stiffness = -5"},
      {[](PlantParams& p) { p.specimen[3].damping = -0.5; }, "specimen[3].damping = -0.5"},
      {[](PlantParams& p) { p.specimen[5].damping = HUGE_VAL; }, "specimen[5].damping = inf"},
      {[](PlantParams& p) { p.stroke[1].range = 0.0; }, "stroke[1].range = 0"},
      {[](PlantParams& p) { p.force[3].bits = 1; }, "force[3].bits = 1"},
      {[](PlantParams& p) { p.force[3].bits = 25; }, "force[3].bits = 25"},
      {[](PlantParams& p) { p.ext[4].noise_std = -1e-6; }, "ext[4].noise_std = -1e-06"},
      {[](PlantParams& p) { p.actuator[5].a2 = std::nan(""); }, "actuator[5].a2 = nan"},
      {[](PlantParams& p) { p.actuator[0].kp = 0.0; }, "actuator[0].kp = 0"},
      {[](PlantParams& p) { p.actuator[4].a1b0 = -1.0; }, "actuator[4].a1b0 = -1"},
      // Loop gain far beyond the stability margin.
      {[](PlantParams& p) { p.actuator[1].kp = 1e3; }, "actuator[1] with plant.specimen[1]"},
      {[](PlantParams& p) { p.actuator[2].beta1 = -425.0; }, "actuator[2] with plant.specimen[2]"},
      // Physically plausible but unstable with the default kp: a heavier,
      // stiffer specimen (checked independently with numpy, Re = +5.16).
      {[](PlantParams& p) { p.specimen[3] = {45.0, 120.0, 5.0e4}; },
       "actuator[3] with plant.specimen[3]: closed loop is not stable (eigenvalue 5.16"},
  };
  for (const Case& c : cases) {
    PlantParams p;
    c.edit(p);
    const std::string msg = invalid_message(p);
    EXPECT_NE(msg.find(c.needle), std::string::npos) << "got: '" << msg << "' want " << c.needle;
  }
  EXPECT_NE(invalid_message(PlantParams{}, 0.0).find("plant.dt = 0"), std::string::npos);
  EXPECT_NE(invalid_message(PlantParams{}, std::nan("")).find("plant.dt"), std::string::npos);
  EXPECT_NE(invalid_message(PlantParams{}, -1e-3).find("plant.dt"), std::string::npos);

  // Boundary values that are valid.
  PlantParams ok;
  ok.specimen[0].stiffness = 0.0;
  ok.specimen[0].damping = 0.0;
  ok.stroke[0].bits = 2;
  ok.force[0].bits = 24;
  EXPECT_NO_THROW(ok.validate());
  EXPECT_NO_THROW(AxisPlant(ok, kDt));
  EXPECT_NO_THROW(PlantParams{}.validate());
}

}  // namespace
}  // namespace marths::plant
