// marths-rig: the plant's emulator as a real-time target. It stands where a
// lab's Speedgoat or dSPACE target stands and speaks only the UDP protocol of
// plant.model udp (common/udp/layout.hpp): commands in from the plant, scans
// out to it, so that controller -> plant(udp) -> UDP -> rig is the chain of a
// lab. The physics is the plant's emulator (emulator_hardware.hpp) of
// plant.udp.kinematics, with the rest of the plant section, unchanged.
//   lockstep: one emulator step and one scan per command, in order, so the
//             run is deterministic; before the first command it announces
//             its rest scan (command_tick 0) every 100 ms, as a target that
//             streams would;
//   realtime: its own clock at the control rate; each tick applies the
//             newest command (a late one holds the previous, as a
//             servo-controller does) and sends one scan.
// Only the plant's address (plant.udp.rig_host : plant.udp.local_port) may
// command it; anything else is refused and counted, and so is a command of
// the wrong size, with a non-finite value or with a tick going backwards.
// Command tick 0 is the plant's start command (where the rig reported it
// was). The emulator's own interlock is reported as status 1; --drill-status
// makes the target report a status of its own from a command on, and
// --drill-die-at makes it die (SIGKILL) at a command, to rehearse what the
// operator sees. It stops on SIGTERM or SIGINT, or when no command
// has come for qos.step_timeout after the first (or qos.start_timeout x 3
// before it).
// --instrument-log adds the lab's reference instrument beside the target (an
// emulated K600): it reads the platform's true pose within
// instrument.translation_accuracy / rotation_accuracy every
// 1/--instrument-rate of the rig's own samples and logs it (csv, the format
// marths-instrument and `marths calibrate --refit` read) on its own clock,
// which reads --instrument-clock at the rig's first sample, whenever the
// plant's first command comes. The file is written as the rig moves (a
// thread drains the loop's rows), so it is complete when the rig stops.
#include <signal.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <optional>
#include <random>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "common/clock.hpp"
#include "common/config.hpp"
#include "common/mode.hpp"
#include "common/rt_loop.hpp"
#include "common/udp/layout.hpp"
#include "common/udp/socket.hpp"
#include "services/instrument/instrument_log.hpp"
#include "services/plant/emulated_instrument.hpp"
#include "services/plant/emulator_hardware.hpp"

namespace marths::rig {
namespace {

volatile sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

struct Options {
  std::string test, mode = "lockstep", bind, peer;
  std::vector<std::string> sets;
  double drill_status = 0.0;
  std::uint64_t drill_at = 0;
  std::uint64_t drill_die_at = 0;
  std::string instrument_log;
  double instrument_clock = 0.0, instrument_rate = 100.0;
  std::uint64_t instrument_seed = 7;
};

// The instrument's log file, written by a thread of its own: the loop puts
// each reading into a ring (real-time safe, no allocation), the thread
// formats and appends what has come every 20 ms.
class InstrumentLogger {
 public:
  explicit InstrumentLogger(const std::string& file) : file_(file), ring_(kCapacity) {
    out_ = std::fopen(file.c_str(), "w");
    if (out_ == nullptr) throw std::runtime_error(fmt::format("--instrument-log {}: cannot write it", file));
    std::fputs(("# emulated reference instrument (marths-rig): true pose within its accuracy, on its own clock\n" +
                instrument::log_header())
                   .c_str(),
               out_);
    std::fflush(out_);
    thread_ = std::thread([this] { drain_loop(); });
  }
  ~InstrumentLogger() { close(); }
  InstrumentLogger(const InstrumentLogger&) = delete;
  InstrumentLogger& operator=(const InstrumentLogger&) = delete;

  // Real-time safe: one reading; a full ring drops it and counts it.
  void add(double time, const Vec6& pose) noexcept {
    const std::uint64_t h = head_.load(std::memory_order_relaxed);
    if (h - tail_.load(std::memory_order_acquire) >= kCapacity) {
      lost_.fetch_add(1, std::memory_order_relaxed);
      return;
    }
    ring_[h % kCapacity] = Row{time, pose};
    head_.store(h + 1, std::memory_order_release);
  }
  void close() {
    if (out_ == nullptr) return;
    stop_.store(true);
    if (thread_.joinable()) thread_.join();
    std::fclose(out_);
    out_ = nullptr;
  }
  std::uint64_t rows() const noexcept { return tail_.load(); }
  std::uint64_t lost() const noexcept { return lost_.load(); }
  const std::string& file() const noexcept { return file_; }

 private:
  struct Row {
    double time;
    Vec6 pose;
  };
  static constexpr std::uint64_t kCapacity = 1 << 15;

  void drain() {
    const std::uint64_t h = head_.load(std::memory_order_acquire);
    std::uint64_t t = tail_.load(std::memory_order_relaxed);
    for (; t < h; ++t) {
      const Row& r = ring_[t % kCapacity];
      std::fputs(instrument::log_row(r.time, r.pose).c_str(), out_);
      tail_.store(t + 1, std::memory_order_release);
    }
    std::fflush(out_);
  }
  void drain_loop() {
    while (!stop_.load()) {
      drain();
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    drain();
  }

  std::string file_;
  std::vector<Row> ring_;
  std::FILE* out_ = nullptr;
  std::atomic<std::uint64_t> head_{0}, tail_{0}, lost_{0};
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

class Rig {
 public:
  Rig(const TestDefinition& t, const Options& o)
      : t_(t),
        lockstep_(parse_mode(o.mode) == Mode::lockstep),
        layout_(udp::make_layout(t.plant.udp.command_fields, t.plant.udp.scan_fields, t.plant.udp.value_type,
                                 t.plant.udp.byte_order)),
        self_(udp::parse_endpoint(t.plant.udp.target)),
        peer_(udp::make_endpoint(o.peer.empty() ? t.plant.udp.rig_host : o.peer, t.plant.udp.local_port)),
        hw_(plant::make_emulator(t)),
        drill_status_(o.drill_status),
        drill_at_(o.drill_at),
        drill_die_at_(o.drill_die_at) {
    const std::string host = o.bind.empty() ? t.plant.udp.target.substr(0, t.plant.udp.target.rfind(':')) : o.bind;
    socket_ = std::make_unique<udp::Socket>(host, ntohs(self_.addr.sin_port));
    hw_->configure();
    hw_->activate();
    period_ns_ = static_cast<std::int64_t>(std::llround(1e9 / t.control_rate_hz));
    if (!o.instrument_log.empty()) {
      Vec6 probe{};
      if (!hw_->true_pose(probe)) {
        throw std::runtime_error(fmt::format("--instrument-log: the {} emulator has no true pose to measure (the lbcb "
                                             "one has)",
                                             t.plant.model));
      }
      if (!(o.instrument_rate > 0.0) || o.instrument_rate > t.control_rate_hz) {
        throw std::runtime_error(fmt::format("--instrument-rate {:g}: must be > 0 and at most the rig's {:g} Hz",
                                             o.instrument_rate, t.control_rate_hz));
      }
      if (!std::isfinite(o.instrument_clock)) throw std::runtime_error("--instrument-clock: must be finite");
      instrument_ = std::make_unique<InstrumentLogger>(o.instrument_log);
      instrument_every_ = std::max<std::uint64_t>(1, static_cast<std::uint64_t>(std::llround(t.control_rate_hz / o.instrument_rate)));
      instrument_clock_ = o.instrument_clock;
      instrument_rng_.seed(o.instrument_seed);
    }
    first_wait_ns_ = static_cast<std::int64_t>(3.0 * t.qos.start_timeout_s * 1e9);
    idle_ns_ = static_cast<std::int64_t>(t.qos.step_timeout_s * 1e9);
  }

  int run() {
    fmt::print("marths-rig: {} mode, {} Hz, listening on {} for {}, scans of {} B to it; {}\n",
               lockstep_ ? "lockstep" : "realtime", t_.control_rate_hz, self_.text(), peer_.text(),
               layout_.scan_bytes(), hw_->describe());
    std::fflush(stdout);
    // The rest scan, measured once: announced unchanged until the first
    // command, so that a lockstep run does not depend on how long that took.
    (void)hw_->read(scan_);
    measure();
    if (lockstep_) {
      run_lockstep();
    } else {
      for (const std::string& w :
           rt::configure_current_thread({t_.realtime.priority, t_.realtime.plant_cpu, t_.realtime.lock_memory})) {
        fmt::print("marths-rig: realtime: {}\n", w);
      }
      rt::PeriodicLoop loop(period_ns_, 0);
      last_command_ns_ = monotonic_ns();
      loop.run([this](std::uint64_t) noexcept { return tick_realtime(); });
      fmt::print("marths-rig: realtime loop: {} cycles, {} overruns\n", loop.cycles(), loop.overruns());
    }
    if (instrument_) {
      instrument_->close();
      fmt::print("marths-rig: emulated instrument: {} rows to {} ({} lost); its clock read {:.9f} s at command tick "
                 "1: the test's time = its clock + {:.9f} s\n",
                 instrument_->rows(), instrument_->file(), instrument_->lost(), tick1_clock_,
                 1.0 / t_.control_rate_hz - tick1_clock_);
    }
    fmt::print("marths-rig: {} commands applied (last tick {}), {} refused{}, {} datagram(s) from other addresses{}\n",
               applied_, tick_, refused_,
               refused_ ? fmt::format(" (the last for {})", udp::to_string(last_refusal_)) : std::string(),
               intruders_, intruders_ ? fmt::format(" (the last from {})", intruder_.text()) : std::string());
    return 0;
  }

 private:
  void run_lockstep() {
    const std::int64_t begin = monotonic_ns();
    std::int64_t last_announce = 0;
    for (;;) {
      if (g_stop) return;
      const std::int64_t now = monotonic_ns();
      if (applied_ == 0) {
        if (now - begin > first_wait_ns_) {
          fmt::print("marths-rig: no command from {} in {:g} s: stopping\n", peer_.text(),
                     static_cast<double>(first_wait_ns_) / 1e9);
          return;
        }
        if (now - last_announce > 100'000'000) {
          send_scan();
          last_announce = now;
        }
      } else if (now - last_command_ns_ > idle_ns_) {
        return;
      }
      if (!socket_->wait(20'000'000)) continue;
      udp::Command c;
      while (receive(c)) {
        apply(c);
        hw_->read(scan_);
        measure();
        send_scan();
      }
    }
  }

  bool tick_realtime() noexcept {
    if (g_stop) return false;
    udp::Command c;
    bool fresh = false;
    while (receive(c)) {
      held_ = c;
      fresh = true;
    }
    if (fresh) {
      apply(held_);
    } else {
      (void)hw_->write(plant::HardwareCommand{tick_, strokes_});
      ++samples_;
    }
    (void)hw_->read(scan_);
    measure();
    send_scan();
    const std::int64_t wait = applied_ == 0 ? first_wait_ns_ : idle_ns_;
    return monotonic_ns() - last_command_ns_ <= wait;
  }

  // One command from the plant, checked; false when none is waiting.
  bool receive(udp::Command& out) noexcept {
    for (;;) {
      udp::Endpoint from;
      const long n = socket_->receive(rx_, sizeof rx_, from);
      if (n < 0) return false;
      if (!(from == peer_)) {
        ++intruders_;
        intruder_ = from;
        continue;
      }
      const udp::Decoded d = udp::decode_command(layout_, rx_, static_cast<std::size_t>(n), tick_, out);
      if (d.refusal != udp::Refusal::none) {
        ++refused_;
        last_refusal_ = d.refusal;
        continue;
      }
      return true;
    }
  }

  void apply(const udp::Command& c) noexcept {
    // A target that loses its power: gone at once, this command unanswered,
    // exactly as SIGKILL from outside, but at a tick a test can choose.
    if (drill_die_at_ > 0 && c.tick >= drill_die_at_) raise(SIGKILL);
    if (drill_at_ > 0 && c.tick >= drill_at_) drilling_ = true;
    // The target's own interlock (a drill, or the emulator's): it holds, and
    // says so in every scan.
    if (!drilling_) {
      for (int i = 0; i < 6; ++i) strokes_[i] = c.stroke_cmd[i];
      tick_ = c.tick;
    }
    (void)hw_->write(plant::HardwareCommand{tick_, strokes_});
    ++samples_;
    if (c.tick == 1 && !tick1_seen_) {
      tick1_seen_ = true;
      tick1_clock_ = instrument_clock_ + static_cast<double>(samples_) / t_.control_rate_hz;
    }
    ++applied_;
    last_command_ns_ = monotonic_ns();
  }

  // Real-time safe: the emulated instrument's reading after this sample, on
  // its own clock (the rig's samples since it started, plus its reading then).
  void measure() noexcept {
    if (!instrument_ || samples_ % instrument_every_ != 0) return;
    Vec6 q{};
    if (!hw_->true_pose(q)) return;
    instrument_->add(instrument_clock_ + static_cast<double>(samples_) / t_.control_rate_hz,
                     plant::instrument_reading(q, t_.instrument.translation_accuracy, t_.instrument.rotation_accuracy,
                                               instrument_rng_));
  }

  void send_scan() noexcept {
    udp::Scan s;
    s.command_tick = tick_;
    for (int i = 0; i < 6; ++i) {
      s.stroke[i] = scan_.stroke[i];
      s.force[i] = scan_.force[i];
      s.ext[i] = scan_.ext[i];
    }
    s.status = drilling_ ? drill_status_ : (hw_->faulted() ? 1.0 : 0.0);
    const std::size_t n = udp::encode_scan(layout_, s, tx_, sizeof tx_);
    if (n > 0) (void)socket_->send(peer_, tx_, n);
  }

  const TestDefinition& t_;
  bool lockstep_;
  udp::Layout layout_;
  udp::Endpoint self_, peer_;
  std::unique_ptr<plant::HardwareInterface> hw_;
  std::unique_ptr<udp::Socket> socket_;
  double drill_status_;
  std::uint64_t drill_at_;
  std::uint64_t drill_die_at_;
  bool drilling_ = false;
  std::int64_t period_ns_ = 0, first_wait_ns_ = 0, idle_ns_ = 0, last_command_ns_ = 0;
  plant::HardwareScan scan_{};
  udp::Command held_{};
  Vec6 strokes_{};
  std::uint64_t tick_ = 0, applied_ = 0, refused_ = 0, intruders_ = 0;
  std::uint64_t samples_ = 0;  // emulator steps since the start: the rig's own clock
  std::unique_ptr<InstrumentLogger> instrument_;
  std::uint64_t instrument_every_ = 1;
  double instrument_clock_ = 0.0, tick1_clock_ = 0.0;
  bool tick1_seen_ = false;
  std::mt19937_64 instrument_rng_;
  udp::Refusal last_refusal_ = udp::Refusal::none;
  udp::Endpoint intruder_{};
  std::uint8_t rx_[2048]{};
  std::uint8_t tx_[1024]{};
};

}  // namespace
}  // namespace marths::rig

int main(int argc, char** argv) {
  using namespace marths;
  rig::Options o;
  CLI::App app{"marths-rig: the plant's emulator as a real-time target behind the UDP protocol of plant.model udp"};
  app.add_option("--test", o.test, "test definition (YAML) with plant.model udp")->required();
  app.add_option("--mode", o.mode, "lockstep | realtime")->check(CLI::IsMember({"lockstep", "realtime"}));
  app.add_option("--set", o.sets, "KEY=VALUE, as for marths run");
  app.add_option("--bind", o.bind, "address to listen on (default: the host of plant.udp.target)");
  app.add_option("--peer", o.peer, "the plant's host (default: plant.udp.rig_host)");
  app.add_option("--drill-status", o.drill_status, "a drill: report this nonzero status (the target's own interlock)");
  app.add_option("--drill-at", o.drill_at, "a drill: from this command tick on (with --drill-status)");
  app.add_option("--drill-die-at", o.drill_die_at,
                 "a drill: the target dies (SIGKILL) when the command of this tick comes, unanswered");
  app.add_option("--instrument-log", o.instrument_log,
                 "an emulated reference instrument beside the rig, logging the true pose within instrument.*_accuracy "
                 "to this csv on its own clock");
  app.add_option("--instrument-clock", o.instrument_clock, "its clock's reading at the rig's first sample, s (0)");
  app.add_option("--instrument-rate", o.instrument_rate, "its rate, Hz (100)");
  app.add_option("--instrument-seed", o.instrument_seed, "the seed of its errors (7)");
  // marths run passes the services' common options; the rig has no DDS.
  std::string ignored;
  app.add_option("--dds-config", ignored, "ignored: the rig speaks only UDP");
  CLI11_PARSE(app, argc, argv);
  if ((o.drill_at > 0) != (o.drill_status != 0.0)) {
    fmt::print(stderr, "marths-rig: --drill-status and --drill-at go together (a nonzero status from a tick >= 1)\n");
    return 2;
  }
  signal(SIGINT, rig::on_signal);
  signal(SIGTERM, rig::on_signal);
  try {
    const TestDefinition t = load_test(o.test, o.sets);
    if (t.plant.backend != "udp") {
      fmt::print(stderr, "marths-rig: {}: plant.model is '{}', not udp: there is no target to be\n", t.file.string(),
                 t.plant.model);
      return 2;
    }
    return rig::Rig(t, o).run();
  } catch (const std::exception& e) {
    fmt::print(stderr, "marths-rig: {}\n", e.what());
    return 2;
  }
}
