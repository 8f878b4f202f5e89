// Step time of the numerical substructure vs model size, per integrator and
// linear solver, for a linear 2D frame and the same frame with hysteretic
// braces (one Bouc-Wen and one bilinear element per story). Every step is timed
// on its own, so the counters give p50/p99/max per step, not only the mean;
// the real-time budget at 1024 Hz is 976 us.
//
//   bench_numsub --benchmark_counters_tabular=true
#include "services/numsub/integrators.hpp"
#include "services/numsub/structure_models.hpp"

#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <cmath>
#include <numbers>
#include <vector>

namespace {

using namespace marths::numsub;
using marths::Vec6;

constexpr double kDt = 1.0 / 1024.0;
constexpr int kSizes[][2] = {{2, 1}, {5, 5}, {18, 18}, {40, 40}, {57, 57}, {81, 81}};  // stories, bays
// Newmark's extra sizes between 1k and 20k DOF (indices 6..): where the
// real-time limit falls.
constexpr int kMoreSizes[][2] = {{25, 25}, {32, 32}, {46, 46}, {50, 50}};

Structure frame(int size_index, Frame2dSpec& p) {
  const int* sz = size_index < 6 ? kSizes[size_index] : kMoreSizes[size_index - 6];
  p.stories = sz[0];
  p.bays = sz[1];
  Structure s = make_frame2d(p);
  apply_rayleigh(s, 1.0, 0.05, 20.0, 0.05);
  // The interface: the roof's first node, in x, z and rotation about y.
  Interface itf{"roof", {frame2d_dof(p, p.stories, 0, 0), frame2d_dof(p, p.stories, 0, 1),
                         frame2d_dof(p, p.stories, 0, 2)},
                Eigen::MatrixXd::Zero(6, 3)};
  itf.T(0, 0) = 1.0;
  itf.T(2, 1) = 1.0;
  itf.T(4, 2) = 1.0;
  s.interfaces.push_back(itf);
  return s;
}

NonlinearElements braces(const Frame2dSpec& p) {
  NonlinearElements el;
  for (int st = 1; st <= p.stories; ++st) {
    const Eigen::Index below = st == 1 ? -1 : frame2d_dof(p, st - 1, 0, 0);
    el.bouc_wen.emplace_back(DofPair{frame2d_dof(p, st, 0, 0), below},
                             BoucWenParams{2e7, 0.1, 1.0, 0.6e4, 0.4e4, 2.0});
    const Eigen::Index below_b = st == 1 ? -1 : frame2d_dof(p, st - 1, p.bays, 0);
    el.bilinear.emplace_back(DofPair{frame2d_dof(p, st, p.bays, 0), below_b},
                             BilinearParams{2e7, 5e4, 0.05});
  }
  return el;
}

void run(benchmark::State& state, Method method, LinearSolverKind ls, bool nonlinear) {
  const int size = static_cast<int>(state.range(0));
  Frame2dSpec p;
  const Structure s = frame(size, p);
  const NonlinearElements el = nonlinear ? braces(p) : NonlinearElements{};
  IntegratorOptions o;
  o.method = method;
  o.linear_solver = ls;
  o.newton_iterations = 3;
  std::unique_ptr<StructuralIntegrator> integ;
  try {
    integ = std::make_unique<StructuralIntegrator>(s, el, kDt, o);
  } catch (const std::exception& e) {
    state.SkipWithError(e.what());
    for (auto _ : state) {
    }
    return;
  }
  const std::array<Vec6, 1> r{Vec6{1e3, 0, 0, 0, 0, 0}};
  auto ag = [](long k) {
    const double t = static_cast<double>(k) * kDt;
    return 3.0 * std::sin(2 * std::numbers::pi * 1.7 * t) + 1.5 * std::sin(2 * std::numbers::pi * 4.1 * t);
  };
  long k = 0;
  // Warm-up outside the timing: KLU's symbolic analysis and first factorisation.
  for (; k < 3; ++k) integ->step({ag(k), 0, 0}, {ag(k + 1), 0, 0}, r);
  std::vector<double> us, cpu;
  us.reserve(static_cast<std::size_t>(state.max_iterations));
  cpu.reserve(static_cast<std::size_t>(state.max_iterations));
  // The thread's CPU time as well as wall time: on a loaded machine the wall
  // time of a step includes the time other processes held the core.
  auto thread_us = [] {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) * 1e6 + static_cast<double>(ts.tv_nsec) * 1e-3;
  };
  long failed = 0;
  for (auto _ : state) {
    const double c0 = thread_us();
    const auto t0 = std::chrono::steady_clock::now();
    const StepStatus st = integ->step({ag(k), 0, 0}, {ag(k + 1), 0, 0}, r);
    const auto t1 = std::chrono::steady_clock::now();
    cpu.push_back(thread_us() - c0);
    if (st != StepStatus::ok) ++failed;
    ++k;
    us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
  }
  std::sort(us.begin(), us.end());
  std::sort(cpu.begin(), cpu.end());
  auto pct_of = [](const std::vector<double>& v, double q) {
    return v[std::min(v.size() - 1, static_cast<std::size_t>(q * static_cast<double>(v.size())))];
  };
  auto pct = [&](double q) { return pct_of(us, q); };
  const IntegratorStats stt = integ->stats();
  state.counters["dofs"] = static_cast<double>(s.dofs());
  state.counters["p50_us"] = pct(0.50);
  state.counters["p99_us"] = pct(0.99);
  state.counters["max_us"] = us.back();
  state.counters["cpu_p50_us"] = pct_of(cpu, 0.50);
  state.counters["cpu_p99_us"] = pct_of(cpu, 0.99);
  state.counters["rt1024"] = us.back() < 976.0 ? 1 : 0;
  state.counters["not_conv"] = static_cast<double>(failed);
  // Where a step's time goes: Newton iterations (one linear solve each) and
  // right-hand-side evaluations per step.
  state.counters["newton/step"] = static_cast<double>(stt.newton_iters) / static_cast<double>(stt.steps);
  state.counters["solves/step"] = static_cast<double>(stt.linear_solves) / static_cast<double>(stt.steps);
  state.counters["rhs/step"] = static_cast<double>(stt.rhs_evals) / static_cast<double>(stt.steps);
  state.counters["factor/step"] =
      static_cast<double>(stt.factorisations) / static_cast<double>(stt.steps);
}

long iterations(int size) { return size <= 1 ? 3000 : size == 2 ? 500 : 100; }

void register_all() {
  struct Cfg {
    const char* name;
    Method m;
    LinearSolverKind ls;
    int max_size;
  };
  const Cfg cfgs[] = {{"erk4", Method::erk4, LinearSolverKind::dense, 5},
                      {"sdirk2_dense", Method::sdirk2, LinearSolverKind::dense, 1},
                      {"sdirk2_klu", Method::sdirk2, LinearSolverKind::klu, 5},
                      {"esdirk3_klu", Method::esdirk3, LinearSolverKind::klu, 5},
                      {"sdirk2_schur", Method::sdirk2, LinearSolverKind::schur, 5},
                      {"esdirk3_schur", Method::esdirk3, LinearSolverKind::schur, 5},
                      {"newmark", Method::newmark, LinearSolverKind::klu, 5}};
  for (bool nl : {false, true}) {
    for (const Cfg& c : cfgs) {
      if (nl && c.ls == LinearSolverKind::schur) continue;  // linear structures only
      const bool nm = c.m == Method::newmark;
      for (int size = 0; size <= (nm ? 9 : c.max_size); ++size) {
        const std::string name =
            std::string(nl ? "frame_hysteretic/" : "frame_linear/") + c.name + "/" +
            std::to_string(size);
        benchmark::RegisterBenchmark(name.c_str(),
                                     [c, nl](benchmark::State& st) { run(st, c.m, c.ls, nl); })
            ->Arg(size)
            ->Iterations(nm ? 1000 : iterations(size))
            ->Unit(benchmark::kMicrosecond);
      }
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  register_all();
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
