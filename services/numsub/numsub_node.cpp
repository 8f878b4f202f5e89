// numsub: the node of the numerical substructure. SubstructureModel
// (numsub_model.hpp) holds the structure, the ground motion and the
// integrator; the node owns DDS, timing and the lifecycle, and turns the
// model's step codes into Events. It is driven by Restoring samples: publish
// Target(k), wait for Restoring(k), integrate to k+1 with the measured force,
// publish Target(k+1).
// The same loop serves lockstep and realtime; in realtime the controller's
// clock sets the pace and late targets are the controller's to handle.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <stdexcept>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "common/clock.hpp"
#include "common/ground_motion.hpp"
#include "common/dds/node.hpp"
#include "services/numsub/numsub_model.hpp"
#include "services/numsub/restoring_check.hpp"

namespace marths::numsub {
namespace {

int run(Node& node) {
  const TestDefinition& t = node.test();
  std::vector<GroundMotion> records;
  for (const auto& g : t.ground_motions) records.push_back(load_ground_motion(g.file, g.scale));
  if (t.structure.type != "sdof") check_mode_allowed(t, node.mode());
  SubstructureModel model(t, records);
  const std::vector<int>& sites = model.sites();
  const double dt = model.dt();
  const std::uint64_t n_steps = model.last_step();
  node.log(model.description());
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
  // The model step's own cost (integration and the next targets) against its
  // budget: one simulation step of wall time (less in practice: the
  // controller needs the Target within a tick).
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

  const auto& s = t.structure;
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
  std::vector<BoundaryState> boundary(n_if);
  // One Target instance (key: site) per interface, all for the same step.
  auto publish = [&](std::uint64_t k) {
    const double tk = static_cast<double>(k) * dt;
    for (std::size_t i = 0; i < n_if; ++i) {
      target.site = sites[i];
      target.step = k;
      target.last_step = n_steps;
      target.t = tk;
      for (std::size_t c = 0; c < 6; ++c) {
        target.x[c] = boundary[i].x[c];
        target.v[c] = boundary[i].v[c];
        target.a[c] = boundary[i].a[c];
      }
      target.send_time_ns = wall_ns();
      if (target_writer.write(target)) target_stats.samples.fetch_add(1, std::memory_order_relaxed);
    }
  };
  // A model failure that is no test outcome (a SUNDIALS flag): the service
  // fails as on any other exception of the node.
  auto model_failed = [&] { throw std::runtime_error(model.failure()); };

  if (node.mode() == Mode::realtime) {
    // Below the controller and plant: they must never wait for numsub.
    for (const std::string& w : rt::configure_current_thread(
             {std::max(0, t.realtime.priority - 10), t.realtime.numsub_cpu, t.realtime.lock_memory})) {
      node.event(marths_SEVERITY_WARNING, "realtime", w);
    }
  }
  if (model.targets(boundary) != StepCode::ok) model_failed();
  publish(0);
  const auto timeout = static_cast<dds_duration_t>(t.qos.step_timeout_s * 1e9);
  std::uint64_t k = 0;
  int status = 0;
  StepCode stopped = StepCode::ok;  // the model's code that ended the loop, if any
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
        const RestoringVerdict verdict =
            check_restoring({i, rest.step, rest.test_hash, rest.x_meas, rest.r_meas}, t.hash, k,
                            i >= 0 && got[static_cast<std::size_t>(i)]);
        if (verdict == RestoringVerdict::other_site || verdict == RestoringVerdict::stale) continue;
        if (verdict == RestoringVerdict::foreign) {
          node.event(marths_SEVERITY_FATAL, "foreign_sample",
                     fmt::format("Restoring({}) of site {}, definition {:016x}, this test is {:016x}: refused; stopping",
                                 rest.step, rest.site, rest.test_hash, t.hash),
                     k);
          status = 6;
          break;
        }
        restoring_stats.samples.fetch_add(1, std::memory_order_relaxed);
        if (rest.step > k) restoring_stats.index_gaps.fetch_add(static_cast<std::uint32_t>(rest.step - k));
        restoring_stats.latency.add(wall_ns() - rest.send_time_ns);
        if (verdict == RestoringVerdict::non_finite) {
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
    const std::int64_t t0 = monotonic_ns();
    const StepCode code = model.step(r_e, boundary);
    const std::int64_t spent = monotonic_ns() - t0;
    if (code != StepCode::ok) {
      stopped = code;
      break;
    }
    step_time.add(spent);
    if (spent > budget_ns) over_budget.fetch_add(1, std::memory_order_relaxed);
    k = model.step_index();
    publish(k);
  }
  // The model's step formats no text: the code it stopped with becomes the
  // Event here, off the loop.
  switch (stopped) {
    case StepCode::ok:
    case StepCode::end_of_record:
      break;
    case StepCode::non_finite_restoring:
      node.event(marths_SEVERITY_ERROR, "non_finite",
                 fmt::format("Restoring({}) of site {} has a non-finite value; stopping before integrating it", k,
                             sites[model.refused_interface()]),
                 k);
      status = 5;
      break;
    case StepCode::not_converged:
      node.event(marths_SEVERITY_ERROR, "not_converged",
                 s.integrator.method == "cvode"
                     ? fmt::format("step {}: CVODE failed: {}", k, model.failure())
                     : fmt::format("step {} did not converge within {} Newton iterations: {}", k,
                                   s.integrator.newton_iterations, model.failure()),
                 k);
      status = 6;
      break;
    case StepCode::failed:
      model_failed();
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
