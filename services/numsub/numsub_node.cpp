// numsub: owns the numerical substructure, the ground motion and the
// integrator. It is driven by Restoring samples: publish Target(k), wait for
// Restoring(k), integrate to k+1 with the measured force, publish Target(k+1).
// The same loop serves lockstep and realtime; in realtime the controller's
// clock sets the pace and late targets are the controller's to handle.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <memory>
#include <span>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "common/clock.hpp"
#include "common/ground_motion.hpp"
#include "common/dds/node.hpp"
#include "services/numsub/numsub_model.hpp"
#include "services/numsub/structure_config.hpp"

namespace marths::numsub {
namespace {

bool all_finite(const double (&v)[6]) {
  for (double x : v)
    if (!std::isfinite(x)) return false;
  return true;
}

// The two model families behind one face: the paper's SDOF (numsub_model)
// and the general structure (integrators.hpp), each with its interfaces.
class Model {
 public:
  virtual ~Model() = default;
  virtual std::size_t interfaces() const = 0;
  // Cartesian x, v, a of interface i at the current state.
  virtual void boundary(std::size_t i, const Vec3& ag, std::span<const Vec6> r_e, Vec6& x, Vec6& v, Vec6& a) = 0;
  // false: the step did not converge (the state is left at its start).
  virtual bool step(const Vec3& ag0, const Vec3& ag1, std::span<const Vec6> r_e) = 0;
  virtual std::string failure() const { return {}; }
};

class SdofModel final : public Model {
 public:
  SdofModel(const LinearModel& m, double dt) : integ_(m, dt) {}
  std::size_t interfaces() const override { return 1; }
  void boundary(std::size_t, const Vec3& ag, std::span<const Vec6> r_e, Vec6& x, Vec6& v, Vec6& a) override {
    integ_.boundary(ag, r_e[0], x, v, a);
  }
  bool step(const Vec3& ag0, const Vec3& ag1, std::span<const Vec6> r_e) override {
    integ_.step(ag0, ag1, r_e[0]);
    return true;
  }

 private:
  Integrator integ_;
};

class GeneralModel final : public Model {
 public:
  GeneralModel(const ModelFromDefinition& m, double dt) : integ_(m.structure, m.elements, dt, m.options) {}
  std::size_t interfaces() const override { return integ_interfaces_; }
  void boundary(std::size_t i, const Vec3& ag, std::span<const Vec6> r_e, Vec6& x, Vec6& v, Vec6& a) override {
    integ_.boundary(i, ag, r_e, x, v, a);
  }
  bool step(const Vec3& ag0, const Vec3& ag1, std::span<const Vec6> r_e) override {
    return integ_.step(ag0, ag1, r_e) == StepStatus::ok;
  }
  std::string failure() const override { return integ_.last_error(); }
  void set_interfaces(std::size_t n) { integ_interfaces_ = n; }

 private:
  StructuralIntegrator integ_;
  std::size_t integ_interfaces_ = 0;
};

// The offline reference (integrator.method cvode, lockstep only).
class CvodeModel final : public Model {
 public:
  CvodeModel(const ModelFromDefinition& m, double dt, std::size_t n_interfaces)
      : integ_(m.structure, m.elements, dt, m.cvode_options), n_(n_interfaces) {}
  std::size_t interfaces() const override { return n_; }
  void boundary(std::size_t i, const Vec3& ag, std::span<const Vec6> r_e, Vec6& x, Vec6& v, Vec6& a) override {
    integ_.boundary(i, ag, r_e, x, v, a);
  }
  bool step(const Vec3& ag0, const Vec3& ag1, std::span<const Vec6> r_e) override {
    try {
      integ_.step(ag0, ag1, r_e);
    } catch (const std::exception& e) {  // CVODE's flag, named; offline, so no RT concern
      failure_ = e.what();
      return false;
    }
    return true;
  }
  std::string failure() const override { return failure_; }

 private:
  CvodeReference integ_;
  std::size_t n_;
  std::string failure_;
};

int run(Node& node) {
  const TestDefinition& t = node.test();
  std::vector<GroundMotion> records;
  double duration = t.duration_s;
  for (const auto& g : t.ground_motions) {
    records.push_back(load_ground_motion(g.file, g.scale));
    // Several components: the test ends with the shortest record.
    duration = duration > 0.0 ? std::min(duration, records.back().duration()) : records.back().duration();
  }
  auto ground = [&](double tk) {
    Vec3 ag{0.0, 0.0, 0.0};
    for (std::size_t c = 0; c < records.size(); ++c)
      ag[static_cast<std::size_t>(t.ground_motions[c].direction)] = records[c].at(tk);
    return ag;
  };
  const auto& s = t.structure;
  const double dt = 1.0 / t.sim_rate_hz;
  const auto n_steps = static_cast<std::uint64_t>(std::floor(duration / dt + 1e-9));
  std::unique_ptr<Model> model;
  std::vector<int> sites;
  if (s.type == "sdof") {
    const LinearModel m = make_sdof(s.stiffness, s.physical_stiffness, s.frequency_hz, s.damping_ratio,
                                    t.ground_motion.direction);
    model = std::make_unique<SdofModel>(m, dt);
    sites = {t.site};
    node.log(fmt::format("SDOF m = {:.2f} kg, c = {:.2f} N s/m, k_num = {:.1f} N/m", m.M(0, 0), m.C(0, 0), m.K(0, 0)));
  } else {
    check_mode_allowed(t, node.mode());
    const ModelFromDefinition m = model_from_definition(t);
    if (m.cvode) {
      model = std::make_unique<CvodeModel>(m, dt, m.sites.size());
    } else {
      auto g = std::make_unique<GeneralModel>(m, dt);
      g->set_interfaces(m.sites.size());
      model = std::move(g);
    }
    sites = m.sites;
    node.log(m.description);
  }
  for (std::size_t c = 0; c < records.size(); ++c) {
    node.log(fmt::format("ground motion {} x {:g} in {}, {} points at {:g} s", records[c].source,
                         t.ground_motions[c].scale, "xyz"[t.ground_motions[c].direction], records[c].accel.size(),
                         records[c].dt));
  }
  node.log(fmt::format("{} steps of {:.6f} s; serving site(s) {}", n_steps, dt, fmt::join(sites, ", ")));
  const std::size_t n_if = sites.size();

  EndpointStats target_stats, restoring_stats;
  dds::Writer<marths_Target> target_writer(node.participant(), node.target_topic,
                                           node.loop_qos(t.step_rate_hz(), 1024));
  dds::Reader<marths_Restoring> restoring_reader(node.participant(), node.restoring_topic,
                                                 node.loop_qos(t.step_rate_hz(), 1024));
  // The controller's TestState tells numsub when the test stopped early.
  dds::Reader<marths_TestState> state_reader(node.participant(), node.state_topic, qos::state(t.name));
  dds::WaitSet ws(node.participant());
  ws.attach(restoring_reader);
  // The step's own cost against its budget: one simulation step of wall time
  // (less in practice: the controller needs the Target within a tick).
  Histogram step_time;
  std::atomic<std::uint64_t> over_budget{0};
  const auto budget_ns = static_cast<std::int64_t>(1e9 / t.step_rate_hz());
  node.watch_exec(step_time, over_budget);
  node.watch(target_writer, target_stats);
  node.watch(restoring_reader, restoring_stats);
  node.set_progress(0, n_steps + 1);
  // Declared after the endpoints, so destroyed before them: the status thread
  // stops before anything it reads goes away, also on an exception.
  struct StopStatus {
    Node& n;
    ~StopStatus() { n.stop_status(); }
  } stop_status{node};
  node.start_status();

  if (!node.wait_for_start({&target_writer}, {&restoring_reader})) {
    node.finish(marths_SERVICE_FAILED, {});
    return 2;
  }

  marths_Target target{};
  target.test_hash = t.hash;
  marths_Restoring rest{};
  std::vector<Vec6> r_e(n_if, Vec6{});
  std::vector<char> got(n_if, 0);
  auto site_index = [&](int site) {
    for (std::size_t i = 0; i < n_if; ++i)
      if (sites[i] == site) return static_cast<long>(i);
    return -1L;
  };
  // One Target instance (key: site) per interface, all for the same step.
  auto publish = [&](std::uint64_t k) {
    const double tk = static_cast<double>(k) * dt;
    const Vec3 ag = ground(tk);
    for (std::size_t i = 0; i < n_if; ++i) {
      Vec6 x, v, a;
      model->boundary(i, ag, r_e, x, v, a);
      target.site = sites[i];
      target.step = k;
      target.last_step = n_steps;
      target.t = tk;
      for (int c = 0; c < 6; ++c) {
        target.x[c] = x[c];
        target.v[c] = v[c];
        target.a[c] = a[c];
      }
      target.send_time_ns = wall_ns();
      if (target_writer.write(target)) target_stats.samples.fetch_add(1, std::memory_order_relaxed);
    }
  };

  if (node.mode() == Mode::realtime) {
    // Below the controller and plant: they must never wait for numsub.
    for (const std::string& w : rt::configure_current_thread(
             {std::max(0, t.realtime.priority - 10), t.realtime.numsub_cpu, t.realtime.lock_memory})) {
      node.event(marths_SEVERITY_WARNING, "realtime", w);
    }
  }
  publish(0);
  const auto timeout = static_cast<dds_duration_t>(t.qos.step_timeout_s * 1e9);
  std::uint64_t k = 0;
  int status = 0;
  // The controller's phase (fault handling): while it holds or ramps to
  // rest, Restoring(k) may be long in coming and that is no fault; it is
  // one when the controller's liveliness lease expires. numsub stops when
  // the controller says the test is over (DONE, ABORTED); an ABORT from the
  // operator alone does not stop it, since the controller slows the test
  // down along the path first and needs the targets for that.
  // One controller per site: numsub pauses while any of them holds.
  std::vector<marths_TestPhase> controller_phase(n_if, marths_PHASE_RUNNING);
  while (true) {
    // Wait for Restoring(k) of every site; older ones (duplicates) are skipped.
    std::fill(got.begin(), got.end(), 0);
    std::size_t n_got = 0;
    std::int64_t waited_from = monotonic_ns();
    while (n_got < n_if) {
      while (n_got < n_if && restoring_reader.take(rest)) {
        const long i = site_index(rest.site);
        if (i < 0) continue;
        if (rest.test_hash != t.hash) {
          node.event(marths_SEVERITY_FATAL, "foreign_sample",
                     fmt::format("Restoring({}) of site {}, definition {:016x}, this test is {:016x}: refused; stopping",
                                 rest.step, rest.site, rest.test_hash, t.hash),
                     k);
          status = 6;
          break;
        }
        if (rest.step < k || got[static_cast<std::size_t>(i)]) continue;
        restoring_stats.samples.fetch_add(1, std::memory_order_relaxed);
        if (rest.step > k) restoring_stats.index_gaps.fetch_add(static_cast<std::uint32_t>(rest.step - k));
        restoring_stats.latency.add(wall_ns() - rest.send_time_ns);
        if (!all_finite(rest.r_meas) || !all_finite(rest.x_meas)) {
          node.event(marths_SEVERITY_ERROR, "non_finite",
                     fmt::format("Restoring({}) of site {} has a non-finite value; stopping before integrating it", k,
                                 rest.site),
                     k);
          status = 5;
          break;
        }
        for (int c = 0; c < 6; ++c) r_e[static_cast<std::size_t>(i)][c] = rest.r_meas[c];
        got[static_cast<std::size_t>(i)] = 1;
        ++n_got;
      }
      if (status != 0 || n_got == n_if) break;
      marths_TestState ts;
      while (state_reader.take(ts)) {
        if (ts.test_hash != t.hash) continue;
        const long i = site_index(ts.site);
        if (i < 0) continue;
        controller_phase[static_cast<std::size_t>(i)] = ts.phase;
        if (ts.phase == marths_PHASE_ABORTED || ts.phase == marths_PHASE_DONE) {
          node.event(marths_SEVERITY_WARNING, "aborted",
                     fmt::format("the controller of site {} stopped the test: {}", ts.site, ts.reason), k);
          status = 3;
        }
      }
      if (status != 0) break;
      if (restoring_reader.alive_writers() == 0) {
        node.event(marths_SEVERITY_ERROR, "peer_lost",
                   fmt::format("the controller is gone: its Restoring writer lost its liveliness (lease {:g} s) "
                               "while numsub waited for step {}",
                               t.qos.lease_s, k),
                   k);
        status = 4;
        break;
      }
      const bool paused = std::any_of(controller_phase.begin(), controller_phase.end(), [](marths_TestPhase p) {
        return p == marths_PHASE_HELD || p == marths_PHASE_RAMP_DOWN;
      });
      if (paused) {
        node.set_state(marths_SERVICE_HELD);
        waited_from = monotonic_ns();
      } else if (node.state() == marths_SERVICE_HELD) {
        node.set_state(marths_SERVICE_RUNNING);
      }
      if (monotonic_ns() - waited_from > timeout) {
        std::vector<int> missing;
        for (std::size_t i = 0; i < n_if; ++i)
          if (!got[i]) missing.push_back(sites[i]);
        node.event(marths_SEVERITY_ERROR, "peer_lost",
                   fmt::format("no Restoring for step {} from site(s) {} within {:g} s: controller gone?", k,
                               fmt::join(missing, ", "), t.qos.step_timeout_s),
                   k);
        status = 4;
        break;
      }
      ws.wait(DDS_MSECS(20));
    }
    if (status != 0) break;
    node.set_progress(k + 1, n_steps + 1);
    if (k == n_steps) break;
    const double tk = static_cast<double>(k) * dt;
    const std::int64_t t0 = monotonic_ns();
    const bool converged = model->step(ground(tk), ground(tk + dt), r_e);
    const std::int64_t spent = monotonic_ns() - t0;
    if (!converged) {
      node.event(marths_SEVERITY_ERROR, "not_converged",
                 s.integrator.method == "cvode"
                     ? fmt::format("step {}: CVODE failed: {}", k, model->failure())
                     : fmt::format("step {} did not converge within {} Newton iterations: {}", k,
                                   s.integrator.newton_iterations, model->failure()),
                 k);
      status = 6;
      break;
    }
    step_time.add(spent);
    if (spent > budget_ns) over_budget.fetch_add(1, std::memory_order_relaxed);
    ++k;
    publish(k);
  }
  node.log(fmt::format("integration step: p50 {:.1f} us, p99 {:.1f} us, max {:.1f} us; {} of {} steps over the "
                       "{:.1f} us budget",
                       static_cast<double>(step_time.quantile(0.5)) / 1e3,
                       static_cast<double>(step_time.quantile(0.99)) / 1e3, static_cast<double>(step_time.max()) / 1e3,
                       over_budget.load(), step_time.count(), static_cast<double>(budget_ns) / 1e3));
  if (over_budget.load() > 0) {
    node.event(marths_SEVERITY_WARNING, "step_budget",
               fmt::format("{} integration steps took longer than one step of wall time ({:.1f} us)",
                           over_budget.load(), static_cast<double>(budget_ns) / 1e3),
               k);
  }
  node.finish(status == 0 ? marths_SERVICE_DONE : marths_SERVICE_FAILED, {&target_writer});
  for (int site : sites) {
    target.site = site;
    target_writer.unregister(target);
  }
  return status;
}

}  // namespace
}  // namespace marths::numsub

int main(int argc, char** argv) {
  return marths::service_main(argc, argv, "numsub", "marths-numsub: the numerical substructure of a hybrid test",
                              marths::numsub::run);
}
