// The cost of the UDP hop to a real-time target: command -> scan round trips
// at a fixed rate, either against a bare echo (the machine's own limit, in
// the same invocation) or through marths-rig speaking the protocol of
// plant.model udp. scripts/bench_udp.sh runs both at 2048 and 4096 Hz.
//   bench_udp echo --port P
//   bench_udp ping --target HOST:PORT --local-port P --rate HZ --count N [--rig [--stream]]
// Prints one line: p50/p99/max of the round trip in microseconds, and the
// number of commands without an answer within 100 ms. Against a target on
// its own clock (--stream, marths-rig in realtime) nothing waits, as in the
// plant: each tick, half a period after the target's, takes the scans that
// came and sends the next command; a command's round trip ends at the first
// scan that echoes it.
#include <signal.h>

#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "common/clock.hpp"
#include "common/rt_loop.hpp"
#include "common/udp/layout.hpp"
#include "common/udp/socket.hpp"

namespace {

volatile sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

int echo(int port) {
  marths::udp::Socket s("0.0.0.0", port);
  std::uint8_t buf[2048], reply[160] = {};
  while (!g_stop) {
    if (!s.wait(100'000'000)) continue;
    marths::udp::Endpoint from;
    while (s.receive(buf, sizeof buf, from) >= 0) {
      std::copy(buf, buf + 8, reply);  // the tick back, as a scan's command_tick
      (void)s.send(from, reply, sizeof reply);
    }
  }
  return 0;
}

int ping(const std::string& target, int local_port, double rate, long count, bool rig, bool stream) {
  using namespace marths;
  const udp::Layout layout = udp::default_layout();
  const udp::Endpoint to = udp::parse_endpoint(target);
  udp::Socket s("0.0.0.0", local_port);
  std::uint8_t tx[64], rx[2048];
  udp::Command c;
  udp::Scan scan;
  std::uint64_t last_tick = 0;
  if (rig) {
    // The plant's start: the rig's first scan, then tick 0 where it is.
    udp::Endpoint from;
    bool have = false;
    for (int i = 0; i < 100 && !have; ++i) {
      if (!s.wait(100'000'000)) continue;
      long n;
      while ((n = s.receive(rx, sizeof rx, from)) >= 0)
        have = have || udp::decode_scan(layout, rx, static_cast<std::size_t>(n), 0, 0, scan).refusal ==
                           udp::Refusal::none;
    }
    if (!have) {
      fmt::print(stderr, "bench_udp: no scan from marths-rig at {} in 10 s\n", target);
      return 2;
    }
    c.tick = 0;
    c.stroke_cmd = scan.stroke;
    const std::size_t n = udp::encode_command(layout, c, tx, sizeof tx);
    (void)s.send(to, tx, n);
  }
  std::vector<std::int64_t> rtt;
  rtt.reserve(static_cast<std::size_t>(count));
  long lost = 0;
  const auto period = static_cast<std::int64_t>(1e9 / rate);
  std::vector<std::int64_t> sent(static_cast<std::size_t>(count) + 2, 0);
  std::uint64_t answered_up_to = 0;
  rt::PeriodicLoop loop(period, stream ? period / 2 : 0);
  loop.run([&](std::uint64_t cycle) noexcept {
    if (g_stop || static_cast<long>(cycle) >= count) return false;
    if (stream) {
      udp::Endpoint from;
      long m;
      const std::int64_t now = monotonic_ns();
      while ((m = s.receive(rx, sizeof rx, from)) >= 0) {
        if (udp::decode_scan(layout, rx, static_cast<std::size_t>(m), last_tick, c.tick, scan).refusal !=
            udp::Refusal::none)
          continue;
        last_tick = scan.command_tick;
        for (; answered_up_to < scan.command_tick; ++answered_up_to) rtt.push_back(now - sent[answered_up_to + 1]);
      }
      c.tick = cycle + 1;
      const std::size_t n = udp::encode_command(layout, c, tx, sizeof tx);
      sent[c.tick] = monotonic_ns();
      (void)s.send(to, tx, n);
      return true;
    }
    c.tick = cycle + 1;
    const std::size_t n = udp::encode_command(layout, c, tx, sizeof tx);
    const std::int64_t t0 = monotonic_ns();
    (void)s.send(to, tx, n);
    for (;;) {
      const std::int64_t left = t0 + 100'000'000 - monotonic_ns();
      if (left <= 0 || !s.wait(left)) {
        ++lost;
        break;
      }
      udp::Endpoint from;
      long m;
      bool answered = false;
      while ((m = s.receive(rx, sizeof rx, from)) >= 0) {
        if (!rig) {
          answered = answered || m == 160;
          continue;
        }
        if (udp::decode_scan(layout, rx, static_cast<std::size_t>(m), last_tick, c.tick, scan).refusal ==
            udp::Refusal::none) {
          last_tick = scan.command_tick;
          answered = answered || scan.command_tick == c.tick;
        }
      }
      if (answered) {
        rtt.push_back(monotonic_ns() - t0);
        break;
      }
    }
    return true;
  });
  if (stream) lost = count - static_cast<long>(rtt.size());
  std::sort(rtt.begin(), rtt.end());
  auto q = [&](double p) {
    return rtt.empty() ? 0.0 : static_cast<double>(rtt[std::min(rtt.size() - 1, static_cast<std::size_t>(p * static_cast<double>(rtt.size())))]) / 1e3;
  };
  fmt::print("{} {:g} Hz: {} round trips, p50 {:.1f} us, p99 {:.1f} us, max {:.1f} us, {} unanswered, {} overruns\n",
             rig ? "marths-rig" : "bare echo", rate, rtt.size(), q(0.5), q(0.99), rtt.empty() ? 0.0 : static_cast<double>(rtt.back()) / 1e3,
             lost, loop.overruns());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"bench_udp: UDP round trips, bare or through marths-rig"};
  app.require_subcommand(1);
  int port = 0, local_port = 0;
  std::string target;
  double rate = 4096;
  long count = 20000;
  bool rig = false, stream = false;
  auto* e = app.add_subcommand("echo", "answer every datagram with 160 bytes");
  e->add_option("--port", port)->required();
  auto* p = app.add_subcommand("ping", "send commands at a rate and time the answers");
  p->add_option("--target", target)->required();
  p->add_option("--local-port", local_port)->required();
  p->add_option("--rate", rate);
  p->add_option("--count", count);
  p->add_flag("--rig", rig, "speak the plant's protocol (marths-rig)");
  p->add_flag("--stream", stream, "with --rig: the target keeps its own clock; never wait for a scan");
  CLI11_PARSE(app, argc, argv);
  signal(SIGINT, on_signal);
  signal(SIGTERM, on_signal);
  try {
    for (const std::string& w : marths::rt::configure_current_thread({80, 1, true})) fmt::print("bench_udp: {}\n", w);
    if (*e) return echo(port);
    return ping(target, local_port, rate, count, rig || stream, stream);
  } catch (const std::exception& ex) {
    fmt::print(stderr, "bench_udp: {}\n", ex.what());
    return 2;
  }
}
