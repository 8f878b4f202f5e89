// excite: the open-loop Target source of `marths sysid` and `marths
// calibrate`. In place of the numerical substructure it publishes, step by
// step, the band-limited random excitation of the test's sysid section, or
// with calibration.pass fit or validation the quasi-static calibration
// pattern (common/calibration_pattern.hpp): Target(k), wait for
// Restoring(k), Target(k+1), as numsub does, so lockstep and realtime both
// work. The measured response is not fed back: the command is open loop.
#include <atomic>
#include <cmath>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "common/clock.hpp"
#include "common/dds/node.hpp"
#include "common/calibration_pattern.hpp"
#include "common/excitation.hpp"

namespace marths::sysid {
namespace {

// The calibration pass's poses, each ramped to and held (marths calibrate
// finds the holds in the record by the same schedule).
Excitation calibration_path(Node& node) {
  const TestDefinition& t = node.test();
  const calibrate::PassPoses p = calibrate::pass_poses(t, t.calibration.pass);
  calibrate::QuasiStaticPath path = calibrate::quasi_static_path(p.poses, t);
  node.log(fmt::format("quasi-static calibration pattern ({} pass): {} poses, ramp {:g} s, hold {:g} s, {} steps "
                       "of {:.6f} s, peak [{:.4g} {:.4g} {:.4g}] mm [{:.4g} {:.4g} {:.4g}] deg",
                       t.calibration.pass, p.poses.size(), t.calibration.ramp_s, t.calibration.settle_s,
                       path.path.x.size() - 1, path.path.dt, path.path.peak[0] * 1e3, path.path.peak[1] * 1e3,
                       path.path.peak[2] * 1e3, path.path.peak[3] * 180 / M_PI, path.path.peak[4] * 180 / M_PI,
                       path.path.peak[5] * 180 / M_PI));
  return std::move(path.path);
}

int play(Node& node, const Excitation& ex);

int run(Node& node) {
  const TestDefinition& t = node.test();
  if (t.calibration.pass != "none") return play(node, calibration_path(node));
  const Excitation ex = make_excitation(excitation_params(t));
  check_limits(ex, t);
  const std::uint64_t n_steps = ex.x.size() - 1;
  node.log(fmt::format("band-limited random excitation {:g}-{:g} Hz, {} steps of {:.6f} s, rms [{:.4g} {:.4g} {:.4g}] "
                       "mm [{:.4g} {:.4g} {:.4g}] deg, peak [{:.4g} {:.4g} {:.4g}] mm [{:.4g} {:.4g} {:.4g}] deg",
                       t.sysid.band_low_hz, t.sysid.band_high_hz, n_steps, ex.dt, t.sysid.rms[0] * 1e3,
                       t.sysid.rms[1] * 1e3, t.sysid.rms[2] * 1e3, t.sysid.rms[3] * 180 / M_PI,
                       t.sysid.rms[4] * 180 / M_PI, t.sysid.rms[5] * 180 / M_PI, ex.peak[0] * 1e3, ex.peak[1] * 1e3,
                       ex.peak[2] * 1e3, ex.peak[3] * 180 / M_PI, ex.peak[4] * 180 / M_PI, ex.peak[5] * 180 / M_PI));

  return play(node, ex);
}

int play(Node& node, const Excitation& ex) {
  const TestDefinition& t = node.test();
  const std::uint64_t n_steps = ex.x.size() - 1;
  EndpointStats target_stats, restoring_stats;
  dds::Writer<marths_Target> target_writer(node.participant(), node.target_topic,
                                           node.loop_qos(t.step_rate_hz(), 1024));
  dds::Reader<marths_Restoring> restoring_reader(node.participant(), node.restoring_topic,
                                                 node.loop_qos(t.step_rate_hz(), 1024));
  dds::Reader<marths_TestState> state_reader(node.participant(), node.state_topic, qos::state(t.name));
  dds::WaitSet ws(node.participant());
  ws.attach(restoring_reader);
  node.watch(target_writer, target_stats);
  node.watch(restoring_reader, restoring_stats);
  node.set_progress(0, n_steps + 1);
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
  auto publish = [&](std::uint64_t k) {
    const Vec6& x = ex.x[k];
    const Vec6& v = ex.v[k];
    const Vec6& a = ex.a[k];
    target.step = k;
    target.last_step = n_steps;
    target.t = static_cast<double>(k) * ex.dt;
    for (int i = 0; i < 6; ++i) {
      target.x[i] = x[i];
      target.v[i] = v[i];
      target.a[i] = a[i];
    }
    target.send_time_ns = wall_ns();
    if (target_writer.write(target)) target_stats.samples.fetch_add(1, std::memory_order_relaxed);
  };

  publish(0);
  const auto timeout = static_cast<std::int64_t>(t.qos.step_timeout_s * 1e9);
  std::uint64_t k = 0;
  int status = 0;
  marths_Restoring rest{};
  while (status == 0) {
    bool got = false;
    std::int64_t waited_from = monotonic_ns();
    while (!got && status == 0) {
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
      if (got) break;
      // As numsub: the test ends when the controller says so (DONE,
      // ABORTED); while it holds or ramps to rest it still needs targets
      // and Restoring may be long in coming.
      marths_TestState ts;
      while (state_reader.take(ts)) {
        if (ts.test_hash != t.hash || ts.site != t.site) continue;
        if (ts.phase == marths_PHASE_ABORTED || ts.phase == marths_PHASE_DONE) {
          node.event(marths_SEVERITY_WARNING, "aborted", fmt::format("the controller stopped the test: {}", ts.reason), k);
          status = 3;
        } else if (ts.phase == marths_PHASE_HELD || ts.phase == marths_PHASE_RAMP_DOWN) {
          waited_from = monotonic_ns();
        }
      }
      if (status != 0) break;
      if (monotonic_ns() - waited_from > timeout) {
        node.event(marths_SEVERITY_ERROR, "peer_lost",
                   fmt::format("no Restoring for step {} within {:g} s: controller gone?", k, t.qos.step_timeout_s), k);
        status = 4;
        break;
      }
      ws.wait(DDS_MSECS(100));
    }
    if (status != 0) break;
    node.set_progress(k + 1, n_steps + 1);
    if (k == n_steps) break;
    ++k;
    publish(k);
  }
  node.finish(status == 0 ? marths_SERVICE_DONE : marths_SERVICE_FAILED, {&target_writer});
  target_writer.unregister(target);
  return status;
}

}  // namespace
}  // namespace marths::sysid

int main(int argc, char** argv) {
  return marths::service_main(argc, argv, "excite",
                              "marths-excite: band-limited random excitation (marths sysid) or the quasi-static calibration pattern "
                              "(marths calibrate) in place of numsub",
                              marths::sysid::run);
}
