// marths-instrument: a rig's reference instrument on the loop. It reads the
// instrument's log (instrument.log, instrument_log.hpp) before anything is
// matched, a bad row failing the start with its file, line and column, and
// once the test has started publishes each row on ReferencePose as the
// test's time reaches the row's (the log's time + instrument.time_offset),
// following the plant's DaqSample ticks (tick / rates.control) as an
// observer: in lockstep and in realtime alike, the record then holds the
// instrument's poses on the DAQ's time base, where `marths calibrate` matches
// them to the pattern's holds. It stops when the controller ends the test.
#include <cmath>

#include <fmt/format.h>

#include "common/clock.hpp"
#include "common/dds/node.hpp"
#include "services/instrument/instrument_log.hpp"

namespace marths::instrument {
namespace {

int run(Node& node) {
  const TestDefinition& t = node.test();
  if (t.instrument.log.empty()) {
    throw ConfigError(fmt::format("{}: instrument.log is not set: marths-instrument has no log to publish",
                                  t.file.string()));
  }
  if (std::isnan(t.instrument.time_offset_s)) {
    throw ConfigError(fmt::format("{}: instrument.time_offset: 'auto' is estimated offline from a pass's record "
                                  "(marths calibrate --refit); marths-instrument publishes as the test runs and needs "
                                  "the offset in seconds",
                                  t.file.string()));
  }
  const InstrumentLog log = read_log(t.instrument.log);
  const double offset = t.instrument.time_offset_s;
  std::size_t next = 0;
  while (next < log.time.size() && log.time[next] + offset < 0.0) ++next;  // before the test's start
  node.log(fmt::format("{}: {} poses from {:.6g} to {:.6g} s ({}), time offset {:g} s{}", t.instrument.log.string(),
                       log.time.size(), log.time.front(), log.time.back(), log.units, offset,
                       next > 0 ? fmt::format(", {} rows before the test's start left out", next) : ""));

  dds::Topic<marths_ReferencePose> topic(node.participant(), topic::kReferencePose);
  qos::LoopTopic q;
  q.period_s = log.time.size() > 1 ? (log.time.back() - log.time.front()) / static_cast<double>(log.time.size() - 1) : 0.01;
  q.deadline_factor = 0.0;  // an observer's topic: nothing waits on it
  q.depth = 1024;
  q.lease_s = t.qos.lease_s;
  q.partition = t.name;
  dds::Writer<marths_ReferencePose> writer(node.participant(), topic, qos::loop_topic(q));
  dds::Reader<marths_DaqSample> daq_reader(node.participant(), node.daq_topic, node.loop_qos(t.control_rate_hz));
  dds::Reader<marths_TestState> state_reader(node.participant(), node.state_topic, qos::state(t.name));
  dds::WaitSet ws(node.participant());
  ws.attach(daq_reader);
  EndpointStats writer_stats, daq_stats;
  node.watch(writer, writer_stats);
  node.watch(daq_reader, daq_stats);
  node.set_progress(0, log.time.size());
  node.set_progress_unit("poses published");
  struct StopStatus {
    Node& n;
    ~StopStatus() { n.stop_status(); }
  } stop_status{node};
  node.start_status();
  if (!node.wait_for_start({&writer}, {&daq_reader})) {
    node.finish(marths_SERVICE_FAILED, {});
    return 2;
  }

  marths_ReferencePose s{};
  s.site = t.site;
  copy_bounded(s.instrument, t.instrument.id);
  s.test_hash = t.hash;
  s.accuracy_translation = t.instrument.translation_accuracy;
  s.accuracy_rotation = t.instrument.rotation_accuracy;
  std::uint64_t seq = 0, foreign = 0;
  marths_DaqSample d{};
  int status = 0;
  bool done = false;
  const auto timeout = static_cast<std::int64_t>(t.qos.step_timeout_s * 1e9);
  std::int64_t last_daq = monotonic_ns();
  // A row goes out at the scan nearest to its time (the log's times,
  // shifted by the offset, fall between ticks and carry rounding).
  auto tick_of = [&](double time) { return static_cast<std::int64_t>(std::llround(time * t.control_rate_hz)); };
  std::int64_t now = -1;
  for (int last_round = 0; last_round < 2;) {
    while (daq_reader.take(d)) {
      if (d.site != t.site) continue;
      if (d.test_hash != t.hash) {
        ++foreign;  // never followed
        continue;
      }
      daq_stats.samples.fetch_add(1, std::memory_order_relaxed);
      now = std::max(now, static_cast<std::int64_t>(d.tick));
      last_daq = monotonic_ns();
    }
    for (; now >= 0 && next < log.time.size() && tick_of(log.time[next] + offset) <= now; ++next) {
      s.seq = seq++;
      s.time = log.time[next] + offset;
      s.tick = static_cast<std::uint64_t>(tick_of(s.time));
      for (int i = 0; i < 6; ++i) s.pose[i] = log.pose[next][i];
      s.send_time_ns = wall_ns();
      if (writer.write(s)) writer_stats.samples.fetch_add(1, std::memory_order_relaxed);
    }
    node.set_progress(seq, log.time.size());
    marths_TestState ts;
    while (state_reader.take(ts)) {
      if (ts.test_hash != t.hash || ts.site != t.site) continue;
      if (ts.phase == marths_PHASE_DONE || ts.phase == marths_PHASE_ABORTED) done = true;
      if (ts.phase == marths_PHASE_HELD || ts.phase == marths_PHASE_RAMP_DOWN) last_daq = monotonic_ns();
    }
    if (done) {
      // The plant's last scans may come after the controller's DONE: one
      // more round once the topic has had time to deliver them.
      if (++last_round < 2) ws.wait(DDS_MSECS(200));
      continue;
    }
    if (monotonic_ns() - last_daq > timeout) {
      node.event(marths_SEVERITY_ERROR, "peer_lost",
                 fmt::format("no DaqSample for {:g} s: the plant is gone; stopping", t.qos.step_timeout_s));
      status = 4;
      break;
    }
    ws.wait(DDS_MSECS(50));
  }
  if (foreign > 0) {
    node.event(marths_SEVERITY_WARNING, "foreign_sample",
               fmt::format("{} DaqSample(s) of another test definition refused (this test is {:016x})", foreign, t.hash));
  }
  if (next < log.time.size()) {
    node.event(marths_SEVERITY_INFO, "instrument_log",
               fmt::format("{} of {} poses published: the test ended at the log's {:.6g} s", seq,
                           log.time.size(), log.time[next] + offset));
  }
  node.finish(status == 0 ? marths_SERVICE_DONE : marths_SERVICE_FAILED, {&writer});
  writer.unregister(s);
  return status;
}

}  // namespace
}  // namespace marths::instrument

int main(int argc, char** argv) {
  return marths::service_main(argc, argv, "instrument",
                              "marths-instrument: a reference instrument's log (csv) on ReferencePose, on the test's "
                              "time base",
                              marths::instrument::run);
}
