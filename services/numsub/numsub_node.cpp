// numsub: owns the numerical substructure, the ground motion and the
// integrator. It is driven by Restoring samples: publish Target(k), wait for
// Restoring(k), integrate to k+1 with the measured force, publish Target(k+1).
// The same loop serves lockstep and realtime; in realtime the controller's
// clock sets the pace and late targets are the controller's to handle.
#include <atomic>
#include <cmath>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "common/clock.hpp"
#include "common/ground_motion.hpp"
#include "common/node.hpp"
#include "services/numsub/numsub_model.hpp"

namespace marths::numsub {
namespace {

std::array<double, 3> ground(const GroundMotion& gm, int direction, double t) {
  std::array<double, 3> ag{0.0, 0.0, 0.0};
  ag[direction] = gm.at(t);
  return ag;
}

bool all_finite(const double (&v)[6]) {
  for (double x : v)
    if (!std::isfinite(x)) return false;
  return true;
}

int run(Node& node) {
  const TestDefinition& t = node.test();
  const GroundMotion gm = load_ground_motion(t.ground_motion.file, t.ground_motion.scale);
  const auto& s = t.structure;
  const LinearModel model = make_sdof(s.stiffness, s.physical_stiffness, s.frequency_hz,
                                      s.damping_ratio, t.ground_motion.direction);
  const double dt = 1.0 / t.sim_rate_hz;
  const double duration = t.duration_s > 0.0 ? std::min(t.duration_s, gm.duration()) : gm.duration();
  const auto n_steps = static_cast<std::uint64_t>(std::floor(duration / dt + 1e-9));
  Integrator integ(model, dt);
  node.log(fmt::format("SDOF m = {:.2f} kg, c = {:.2f} N s/m, k_num = {:.1f} N/m; {} steps of {:.6f} s; "
                       "ground motion {} x {:g}, {} points at {:g} s",
                       model.M(0, 0), model.C(0, 0), model.K(0, 0), n_steps, dt,
                       gm.source, t.ground_motion.scale, gm.accel.size(), gm.dt));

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
  target.site = t.site;
  target.test_hash = t.hash;
  marths_Restoring rest{};
  Vec6 r_e{};
  auto publish = [&](std::uint64_t k) {
    const double tk = static_cast<double>(k) * dt;
    Vec6 x, v, a;
    integ.boundary(ground(gm, t.ground_motion.direction, tk), r_e, x, v, a);
    target.step = k;
    target.last_step = n_steps;
    target.t = tk;
    for (int i = 0; i < 6; ++i) {
      target.x[i] = x[i];
      target.v[i] = v[i];
      target.a[i] = a[i];
    }
    target.send_time_ns = wall_ns();
    if (target_writer.write(target)) target_stats.samples.fetch_add(1, std::memory_order_relaxed);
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
  marths_TestPhase controller_phase = marths_PHASE_RUNNING;
  while (true) {
    // Wait for Restoring(k); older ones (duplicates) are skipped.
    bool got = false;
    std::int64_t waited_from = monotonic_ns();
    while (!got) {
      while (restoring_reader.take(rest)) {
        if (rest.site != t.site) continue;
        if (rest.test_hash != t.hash) {
          node.event(marths_SEVERITY_FATAL, "foreign_sample",
                     fmt::format("Restoring({}) of definition {:016x}, this test is {:016x}: refused; stopping",
                                 rest.step, rest.test_hash, t.hash),
                     k);
          status = 6;
          break;
        }
        if (rest.step < k) continue;
        restoring_stats.samples.fetch_add(1, std::memory_order_relaxed);
        if (rest.step > k) restoring_stats.index_gaps.fetch_add(static_cast<std::uint32_t>(rest.step - k));
        restoring_stats.latency.add(wall_ns() - rest.send_time_ns);
        got = true;
        break;
      }
      if (got || status != 0) break;
      marths_TestState ts;
      while (state_reader.take(ts)) {
        if (ts.test_hash != t.hash) continue;
        controller_phase = ts.phase;
        if (ts.phase == marths_PHASE_ABORTED || ts.phase == marths_PHASE_DONE) {
          node.event(marths_SEVERITY_WARNING, "aborted", fmt::format("the controller stopped the test: {}", ts.reason), k);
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
      const bool paused = controller_phase == marths_PHASE_HELD || controller_phase == marths_PHASE_RAMP_DOWN;
      if (paused) {
        node.set_state(marths_SERVICE_HELD);
        waited_from = monotonic_ns();
      } else if (node.state() == marths_SERVICE_HELD) {
        node.set_state(marths_SERVICE_RUNNING);
      }
      if (monotonic_ns() - waited_from > timeout) {
        node.event(marths_SEVERITY_ERROR, "peer_lost",
                   fmt::format("no Restoring for step {} within {:g} s: controller gone?", k,
                               t.qos.step_timeout_s),
                   k);
        status = 4;
        break;
      }
      ws.wait(DDS_MSECS(20));
    }
    if (status != 0) break;
    if (!all_finite(rest.r_meas) || !all_finite(rest.x_meas)) {
      node.event(marths_SEVERITY_ERROR, "non_finite",
                 fmt::format("Restoring({}) has a non-finite value; stopping before integrating it", k), k);
      status = 5;
      break;
    }
    for (int i = 0; i < 6; ++i) r_e[i] = rest.r_meas[i];
    node.set_progress(k + 1, n_steps + 1);
    if (k == n_steps) break;
    const double tk = static_cast<double>(k) * dt;
    const std::int64_t t0 = monotonic_ns();
    integ.step(ground(gm, t.ground_motion.direction, tk), ground(gm, t.ground_motion.direction, tk + dt), r_e);
    const std::int64_t spent = monotonic_ns() - t0;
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
  target_writer.unregister(target);
  return status;
}

}  // namespace
}  // namespace marths::numsub

int main(int argc, char** argv) {
  CLI::App app{"marths-numsub: the numerical substructure of a hybrid test"};
  marths::NodeOptions options;
  marths::add_node_options(app, options);
  CLI11_PARSE(app, argc, argv);
  try {
    marths::Node node("numsub", options);
    return marths::numsub::run(node);
  } catch (const std::exception& e) {
    fmt::print(stderr, "[marths-numsub] error: {}\n", e.what());
    return 1;
  }
}
