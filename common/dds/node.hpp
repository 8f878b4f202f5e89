// What every marths service shares: the command line, the DDS participant and
// topics of one test, status publication, events, and the start handshake.
//
// Lifecycle (as in ros2_control): configure (load the test, create every DDS
// entity; anything that can fail fails here) -> wait_for_start (all endpoints
// matched, READY published, TestControl START received) -> run (the service's
// own loop) -> finish (final status, acknowledged, then exit).
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "common/config.hpp"
#include "common/dds/dds.hpp"
#include "common/mode.hpp"
#include "common/histogram.hpp"
#include "common/dds/qos.hpp"
#include "common/rt_loop.hpp"
#include "common/tick_breakdown.hpp"
#include "common/dds/topics.hpp"

namespace CLI {
class App;
}

namespace marths {

struct NodeOptions {
  std::string test;                  // TEST.yaml
  std::vector<std::string> sets;     // --set key=value
  std::string mode = "lockstep";
  std::string dds_config = "auto";   // auto | loopback | env | PATH.xml
  std::string security;              // DIR of scripts/make_security.sh; empty: off
};

// Adds --test, --set, --mode, --dds-config, --security to a service's command line.
void add_node_options(CLI::App& app, NodeOptions& o);

class Node;
// A service's main(): its command line (the node options), its Node, then
// `run`; what any of it throws ends the process with code 1 and the message,
// prefixed with the service's name.
int service_main(int argc, char** argv, const char* service, const char* description,
                 const std::function<int(Node&)>& run);

// Resolves --dds-config to Cyclone XML: "auto" means CYCLONEDDS_URI if set,
// else the built-in loopback configuration (a test never touches the network
// unless told to); "env" means CYCLONEDDS_URI or Cyclone's defaults.
// In realtime mode the built-in loopback configuration is the realtime one
// (qos::loopback_config), its receive thread SCHED_FIFO at `recv_priority`
// (0: normal scheduling).
std::string resolve_dds_config(const std::string& choice, bool realtime = false, int recv_priority = 0);

// The DDS receive thread's SCHED_FIFO priority of a service: 0 (none) but in
// realtime where FIFO is allowed, and only for the services a tick waits on
// (controller, plant, numsub, openfresco, excite).
int dds_recv_priority(Mode mode, const TestDefinition& t, std::string_view service);

// In realtime mode, moves the calling thread, and every thread it starts
// afterwards, off the loops' CPUs (realtime.controller_cpu, plant_cpu) when
// the machine has others; the loop threads pin themselves back onto theirs.
// Returns where the threads now run (empty in lockstep, or with
// realtime.keep_off_loop_cpus false: nothing moved).
std::string keep_off_loop_cpus(Mode mode, const TestDefinition& t);

// Counters of one endpoint that the service updates itself (real-time safe:
// relaxed atomics), besides the DDS statuses read by the status thread.
struct EndpointStats {
  std::atomic<std::uint64_t> samples{0};
  std::atomic<std::uint32_t> index_gaps{0};
  Histogram latency;  // from sample timestamps, where the sample carries one
};

class Node {
  // Declared first: the topics below are created on this participant.
  std::string service_;
  TestDefinition test_;
  Mode mode_;
  std::string placement_;  // keep_off_loop_cpus: before the domain, whose threads inherit it
  dds::Domain domain_;
  dds::Participant participant_;

 public:
  Node(std::string service, const NodeOptions& options);
  ~Node();
  Node(const Node&) = delete;
  Node& operator=(const Node&) = delete;

  const TestDefinition& test() const noexcept { return test_; }
  Mode mode() const noexcept { return mode_; }
  const std::string& service() const noexcept { return service_; }
  const dds::Participant& participant() const noexcept { return participant_; }

  // The QoS of a periodic loop topic at the given rate. The writer keeps one
  // second of samples (depth 0) so that a reader that falls behind for less
  // than that, the recorder above all, still gets every sample; a keep-last
  // writer never blocks the loop.
  dds::Qos loop_qos(double rate_hz, int depth = 0) const;

  // Topics of the test (created once, shared by this node's endpoints).
  dds::Topic<marths_Target> target_topic;
  dds::Topic<marths_Restoring> restoring_topic;
  dds::Topic<marths_ActuatorCommand> command_topic;
  dds::Topic<marths_DaqSample> daq_topic;
  dds::Topic<marths_TestState> state_topic;

  // Registers an endpoint for ServiceStatus (counters read from DDS plus the
  // node's own). The endpoint and stats must outlive the status thread.
  void watch(const dds::WriterBase& w, const EndpointStats& s);
  void watch(const dds::ReaderBase& r, const EndpointStats& s);
  void watch_loop(const rt::PeriodicLoop& loop);
  // With watch_loop: the loop's per-tick breakdown, published on the
  // LoopBreakdown topic with each ServiceStatus; `delivery_topics` name the
  // breakdown's delivery histograms ("" when unused). Not real-time: creates
  // the topic's writer.
  void watch_breakdown(const rt::TickBreakdown& breakdown,
                       const std::array<std::string, rt::TickBreakdown::kDeliveryTopics>& delivery_topics);
  // For an event-driven service (numsub): its per-step execution time and
  // the steps that exceeded their budget, reported as the loop's exec time
  // and overruns.
  void watch_exec(const Histogram& exec, const std::atomic<std::uint64_t>& over_budget);

  void set_state(marths_ServiceState s) noexcept { state_.store(s, std::memory_order_relaxed); }
  marths_ServiceState state() const noexcept { return state_.load(std::memory_order_relaxed); }
  void set_progress(std::uint64_t done, std::uint64_t total) noexcept {
    progress_.store(done, std::memory_order_relaxed);
    total_.store(total, std::memory_order_relaxed);
  }
  void set_detail(const std::string& d);
  // What an open-ended progress counts (total 0), for the last log line:
  // "done after 110673 commands applied" rather than "... of 0".
  void set_progress_unit(const char* unit) noexcept { progress_unit_ = unit; }

  // Publishes an Event and logs it. Not real-time safe.
  void event(marths_EventSeverity severity, const std::string& code, const std::string& message,
             std::uint64_t step = 0);

  // Called by the status thread before each ServiceStatus (not real-time):
  // where a service publishes what its real-time loop flagged. Set before
  // start_status().
  void set_status_hook(std::function<void()> hook) { status_hook_ = std::move(hook); }

  // Starts the status thread (publishes ServiceStatus every `period_s`).
  void start_status(double period_s = 0.2);
  // Stops it (idempotent). Call before the watched endpoints go away; a
  // service does so from its destructor, so an exception cannot leave the
  // thread reading deleted endpoints.
  void stop_status();

  // Waits until every listed endpoint has matched at least one peer, then
  // publishes READY and waits for TestControl START. Returns false, with an
  // Event, if the test is aborted or the start timeout passes; the Event says
  // which endpoint had no peer.
  bool wait_for_start(const std::vector<const dds::WriterBase*>& writers,
                      const std::vector<const dds::ReaderBase*>& readers);

  // True once TestControl ABORT was received (polled, not real-time safe).
  bool abort_requested();

  // The next TestControl of this test after START (hold, resume, abort),
  // for the service that runs the test's state machine. A command for
  // another definition is refused: counted here, and the Event naming both
  // hashes is published by the status thread. ABORT also sets
  // abort_requested(). Real-time safe.
  bool next_command(marths_TestControl& out) noexcept;

  // Publishes the final status and waits (bounded) until the given writers'
  // samples are acknowledged, so that nothing sent is lost at exit.
  void finish(marths_ServiceState final_state, const std::vector<const dds::WriterBase*>& flush);

  // Logging to stderr with the service name; not for the real-time loop.
  void log(const std::string& message) const;

 private:
  void publish_status();
  void publish_breakdown();  // with the mutex held
  // Publishes the Events the real-time side only counted (status thread).
  void report_deferred();

  dds::Topic<marths_ServiceStatus> status_topic_;
  dds::Topic<marths_TestControl> control_topic_;
  dds::Topic<marths_Event> event_topic_;
  dds::Writer<marths_ServiceStatus> status_writer_;
  dds::Writer<marths_Event> event_writer_;
  dds::Reader<marths_TestControl> control_reader_;

  struct Watched {
    const dds::WriterBase* writer = nullptr;
    const dds::ReaderBase* reader = nullptr;
    const EndpointStats* stats = nullptr;
  };
  std::vector<Watched> watched_;
  const rt::PeriodicLoop* loop_ = nullptr;
  const rt::TickBreakdown* breakdown_ = nullptr;
  std::array<std::string, rt::TickBreakdown::kDeliveryTopics> delivery_topics_;
  std::optional<dds::Topic<marths_LoopBreakdown>> breakdown_topic_;
  std::optional<dds::Writer<marths_LoopBreakdown>> breakdown_writer_;
  const Histogram* exec_ = nullptr;
  const std::atomic<std::uint64_t>* over_budget_ = nullptr;
  std::atomic<marths_ServiceState> state_{marths_SERVICE_STARTING};
  std::atomic<std::uint64_t> progress_{0}, total_{0};
  const char* progress_unit_ = "samples";
  std::atomic<bool> aborted_{false};
  // A foreign TestControl seen by next_command(): how many, and the last one.
  std::atomic<std::uint64_t> foreign_commands_{0};
  std::uint64_t foreign_reported_ = 0;  // status thread only
  std::atomic<std::uint64_t> foreign_hash_{0};
  std::atomic<int> foreign_command_{0};
  std::mutex mutex_;  // status publication and detail text
  std::string detail_;
  std::atomic<bool> stop_status_{false};
  std::thread status_thread_;
  std::function<void()> status_hook_;
};

// Copies a std::string into a bounded IDL string (char[N+1]), truncating.
template <std::size_t N>
void copy_bounded(char (&dst)[N], const std::string& src) noexcept {
  const std::size_t n = std::min(src.size(), N - 1);
  std::copy_n(src.data(), n, dst);
  dst[n] = '\0';
}

}  // namespace marths
