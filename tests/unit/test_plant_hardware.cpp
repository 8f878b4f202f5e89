// The plant's hardware interface without DDS: the emulator backend step for
// step against the models it wraps, and the udp backend against a target
// played by this test on loopback (real sockets): the start without a jump,
// lockstep echoes, every refusal and its Event, the intruder, the target's
// status and the watchdog with their hold and ramp, and no allocation in
// read or write.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <mutex>
#include <numbers>
#include <thread>
#include <vector>

#include <fmt/format.h>

#include "common/clock.hpp"
#include "common/config.hpp"
#include "common/udp/layout.hpp"
#include "common/udp/socket.hpp"
#include "services/plant/emulator_hardware.hpp"
#include "services/plant/lbcb_config.hpp"
#include "services/plant/lbcb_plant.hpp"
#include "services/plant/udp_hardware.hpp"
#include "tests/unit/alloc_counter.hpp"

using marths_test::t_allocations;
using marths_test::t_counting;

namespace marths::plant {
namespace {

const std::filesystem::path kSrc(MARTHS_SOURCE_DIR);

Vec6 command_at(int k) {
  const double s = 2e-3 * std::sin(2.0 * std::numbers::pi * 2.0 * k / 4096.0);
  return {s, 0.5 * s, 0.2 * s, 0.1 * s, -0.1 * s, 0.3 * s};
}

TEST(PlantHardware, EmulatorIsTheLbcbModelStepForStep) {
  const TestDefinition t = load_test(kSrc / "deploy/examples/paper-sdof.yaml");
  std::unique_ptr<HardwareInterface> hw = make_emulator(t);
  LbcbPlant box(lbcb_params_from(t), 1.0 / t.control_rate_hz);
  hw->configure();
  hw->activate();
  HardwareScan s;
  DaqReading r;
  ASSERT_EQ(hw->read(s), HardwareResult::ok);
  box.measure(r);
  EXPECT_EQ(s.stroke, r.stroke);
  for (int k = 1; k <= 3000; ++k) {
    const Vec6 c = command_at(k);
    ASSERT_EQ(hw->write({static_cast<std::uint64_t>(k), c}), HardwareResult::ok);
    box.step(c);
    ASSERT_EQ(hw->read(s), HardwareResult::ok);
    box.measure(r);
    ASSERT_EQ(s.command_tick, static_cast<std::uint64_t>(k));
    ASSERT_EQ(s.stroke, r.stroke) << k;
    ASSERT_EQ(s.force, r.force) << k;
    ASSERT_EQ(s.ext, r.ext) << k;
  }
  EXPECT_FALSE(hw->faulted());
}

TEST(PlantHardware, EmulatorIsTheAxisModelStepForStep) {
  const TestDefinition t = load_test(kSrc / "deploy/examples/paper-sdof-axis.yaml");
  std::unique_ptr<HardwareInterface> hw = make_emulator(t);
  AxisPlant box(axis_params_from(t), 1.0 / t.control_rate_hz);
  HardwareScan s;
  DaqReading r;
  for (int k = 1; k <= 2000; ++k) {
    const Vec6 c = command_at(k);
    (void)hw->write({static_cast<std::uint64_t>(k), c});
    box.step(c);
    (void)hw->read(s);
    box.measure(r);
    ASSERT_EQ(s.stroke, r.stroke) << k;
    ASSERT_EQ(s.force, r.force) << k;
  }
}

// A target played by a thread: it sends a start scan, then answers each
// command from the plant's port as `answer` says.
class FakeTarget {
 public:
  // How to answer command c: fill the scan and return the bytes to send (0: none).
  using Answer = std::function<std::size_t(const udp::Command& c, std::uint8_t* out)>;

  FakeTarget(int port, int plant_port, Vec6 start)
      : sock_("127.0.0.1", port), plant_(udp::make_endpoint("127.0.0.1", plant_port)), start_(start) {}
  ~FakeTarget() { stop(); }

  void run(Answer answer) {
    answer_ = std::move(answer);
    thread_ = std::thread([this] { loop(); });
  }
  void stop() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }
  std::vector<udp::Command> commands() {
    std::lock_guard l(m_);
    return got_;
  }
  void send_raw(const std::uint8_t* d, std::size_t n) { (void)sock_.send(plant_, d, n); }

 private:
  void loop() {
    const udp::Layout l = udp::default_layout();
    udp::Scan s;
    s.stroke = start_;
    std::uint8_t start[512], tx[512], rx[512];
    const std::size_t start_bytes = udp::encode_scan(l, s, start, sizeof start);
    bool commanded = false;
    while (!stop_) {
      // Like a real target, the start scan is announced until the first
      // command comes: the plant may bind its port after this thread starts,
      // and a datagram sent to an unbound port is lost.
      if (!commanded) (void)sock_.send(plant_, start, start_bytes);
      if (!sock_.wait(2'000'000)) continue;
      udp::Endpoint from;
      long m;
      while ((m = sock_.receive(rx, sizeof rx, from)) >= 0) {
        udp::Command c;
        if (udp::decode_command(l, rx, static_cast<std::size_t>(m), 0, c).refusal != udp::Refusal::none) continue;
        commanded = true;
        {
          std::lock_guard lock(m_);
          got_.push_back(c);
        }
        const std::size_t n = answer_(c, tx);
        if (n > 0) (void)sock_.send(plant_, tx, n);
      }
    }
  }

  udp::Socket sock_;
  udp::Endpoint plant_;
  Vec6 start_;
  Answer answer_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::mutex m_;
  std::vector<udp::Command> got_;
};

// An echo: strokes = the command, command_tick = its tick, status 0.
std::size_t echo(const udp::Command& c, std::uint8_t* out) {
  udp::Scan s;
  s.command_tick = c.tick;
  s.stroke = c.stroke_cmd;
  s.ext = c.stroke_cmd;
  s.force.fill(1.0);
  return udp::encode_scan(udp::default_layout(), s, out, 512);
}

TestDefinition udp_test(int port, const std::string& timeout = "50 ms") {
  return load_test(kSrc / "deploy/examples/paper-sdof-udp.yaml",
                   {fmt::format("plant.udp.target=127.0.0.1:{}", port), fmt::format("plant.udp.local_port={}", port + 1),
                    "plant.udp.timeout=" + timeout, "plant.udp.start_timeout=5 s"});
}

struct Events {
  std::vector<std::pair<std::string, std::string>> list;
  EventSink sink() {
    return [this](int, const std::string& code, const std::string& msg) { list.emplace_back(code, msg); };
  }
  const std::string* find(const std::string& code) const {
    for (const auto& e : list)
      if (e.first == code) return &e.second;
    return nullptr;
  }
};

TEST(PlantHardware, UdpStartsWhereTheTargetIsAndEchoesInLockstep) {
  const TestDefinition t = udp_test(25450);
  const Vec6 start{2e-4, -1e-4, 0.0, 5e-5, 0.0, 0.0};
  FakeTarget target(25450, 25451, start);
  target.run(echo);
  UdpHardware hw(t, true);
  hw.configure();
  hw.activate();
  HardwareScan s;
  ASSERT_EQ(hw.read(s), HardwareResult::ok);
  EXPECT_EQ(s.stroke, start);
  // Before the controller's first command: the start position, tick 0.
  ASSERT_EQ(hw.write({0, Vec6{}}), HardwareResult::ok);
  ASSERT_EQ(hw.read(s), HardwareResult::ok);
  EXPECT_EQ(s.stroke, start);
  for (int k = 1; k <= 50; ++k) {
    ASSERT_EQ(hw.write({static_cast<std::uint64_t>(k), command_at(k)}), HardwareResult::ok);
    ASSERT_EQ(hw.read(s), HardwareResult::ok);
    ASSERT_EQ(s.command_tick, static_cast<std::uint64_t>(k));
    ASSERT_EQ(s.stroke, command_at(k));
  }
  // read and write allocate nothing.
  t_allocations = 0;
  t_counting = true;
  for (int k = 51; k <= 300; ++k) {
    (void)hw.write({static_cast<std::uint64_t>(k), command_at(k)});
    (void)hw.read(s);
  }
  t_counting = false;
  EXPECT_EQ(t_allocations, 0);
  EXPECT_EQ(s.command_tick, 300u);
  target.stop();
  const std::vector<udp::Command> got = target.commands();
  ASSERT_GE(got.size(), 2u);
  EXPECT_EQ(got[0].tick, 0u);
  EXPECT_EQ(got[0].stroke_cmd, start) << "the first command is where the target reported it was";
  EXPECT_EQ(got[1].tick, 0u);
  EXPECT_EQ(got[1].stroke_cmd, start) << "no jump to zero before the controller's first command";
  Events ev;
  hw.report(ev.sink());
  EXPECT_TRUE(ev.list.empty());
  EXPECT_FALSE(hw.faulted());
}

TEST(PlantHardware, UdpRefusesAStartAwayFromRest) {
  const TestDefinition t = udp_test(25452);
  FakeTarget target(25452, 25453, Vec6{0.0, 0.0, 4.2e-3, 0.0, 0.0, 0.0});
  target.run(echo);
  UdpHardware hw(t, true);
  hw.configure();
  try {
    hw.activate();
    FAIL() << "started 4.2 mm from rest";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("stroke_2 = 0.0042 m"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("plant.udp.start_tolerance"), std::string::npos) << e.what();
  }
  target.stop();
  EXPECT_TRUE(target.commands().empty()) << "nothing was commanded";
}

// The udp backend in lockstep, started against a target on `port` that
// echoes each command (the plant on port + 1).
struct EchoingTarget {
  explicit EchoingTarget(int port) : t(udp_test(port)), target(port, port + 1, Vec6{}), hw(t, true) {
    target.run([](const udp::Command& c, std::uint8_t* out) { return echo(c, out); });
    hw.configure();
    hw.activate();
  }
  const TestDefinition t;
  FakeTarget target;
  UdpHardware hw;
};

TEST(PlantHardware, UdpRefusesBadScansAndIntrudersAndNamesThem) {
  EchoingTarget rig(25454);
  FakeTarget& target = rig.target;
  UdpHardware& hw = rig.hw;
  HardwareScan s;
  ASSERT_EQ(hw.read(s), HardwareResult::ok);
  // Bad scans, sent by the target before it answers tick 1.
  const udp::Layout l = udp::default_layout();
  std::uint8_t b[512];
  udp::Scan bad;
  bad.command_tick = 0;
  std::size_t n = udp::encode_scan(l, bad, b, sizeof b);
  target.send_raw(b, n - 8);  // wrong size
  bad.force[2] = std::nan("");
  n = udp::encode_scan(l, bad, b, sizeof b);
  target.send_raw(b, n);  // non-finite
  bad.force[2] = 0.0;
  bad.command_tick = 9;
  n = udp::encode_scan(l, bad, b, sizeof b);
  target.send_raw(b, n);  // a command never sent
  // And an intruder with a well-formed scan far away.
  udp::Socket intruder("127.0.0.1", 0);
  udp::Scan far;
  far.stroke.fill(0.04);
  n = udp::encode_scan(l, far, b, sizeof b);
  (void)intruder.send(udp::make_endpoint("127.0.0.1", 25455), b, n);
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  ASSERT_EQ(hw.write({1, command_at(1)}), HardwareResult::ok);
  ASSERT_EQ(hw.read(s), HardwareResult::ok);
  EXPECT_EQ(s.command_tick, 1u);
  EXPECT_EQ(s.stroke, command_at(1)) << "only the target's good scan is applied";
  EXPECT_EQ(hw.refused(), 3u);
  EXPECT_EQ(hw.intruders(), 1u);
  Events ev;
  hw.report(ev.sink());
  ASSERT_TRUE(ev.find("intruder"));
  EXPECT_NE(ev.find("intruder")->find(fmt::format("127.0.0.1:{}", intruder.port())), std::string::npos)
      << *ev.find("intruder");
  std::string refused;
  for (const auto& e : ev.list)
    if (e.first == "scan_refused") refused += e.second + "\n";
  EXPECT_NE(refused.find("wrong size"), std::string::npos) << refused;
  EXPECT_NE(refused.find("152 bytes, the layout's scan is 160"), std::string::npos) << refused;
  EXPECT_NE(refused.find("non-finite value"), std::string::npos) << refused;
  EXPECT_NE(refused.find("force_2"), std::string::npos) << refused;
  EXPECT_NE(refused.find("tick of a command never sent"), std::string::npos) << refused;
  EXPECT_FALSE(hw.faulted());
  // Reported once: nothing new, nothing again.
  Events again;
  hw.report(again.sink());
  EXPECT_TRUE(again.list.empty());
}

TEST(PlantHardware, UdpCountsEveryIntruderDatagramAndRateLimitsItsEventsPerSender) {
  // report() runs every lockstep tick: a sender flooding the plant's port
  // gets one Event at once, then at most one a second with the count since.
  EchoingTarget rig(25462);
  UdpHardware& hw = rig.hw;
  HardwareScan s;
  ASSERT_EQ(hw.read(s), HardwareResult::ok);
  udp::Scan far;
  far.stroke.fill(0.04);
  std::uint8_t b[512];
  const std::size_t n = udp::encode_scan(udp::default_layout(), far, b, sizeof b);
  udp::Socket a("127.0.0.1", 0), c("127.0.0.1", 0);
  const std::string a_text = fmt::format("127.0.0.1:{}", a.port()), c_text = fmt::format("127.0.0.1:{}", c.port());
  const udp::Endpoint plant = udp::make_endpoint("127.0.0.1", 25463);
  auto send = [&](udp::Socket& from, int count) {
    for (int k = 0; k < count; ++k) ASSERT_TRUE(from.send(plant, b, n));
    std::this_thread::sleep_for(std::chrono::milliseconds(20));  // queued before the next tick's echo
  };
  std::uint64_t tick = 0;
  auto step = [&] {  // one lockstep tick: its read drains what came before the echo
    ++tick;
    ASSERT_EQ(hw.write({tick, command_at(static_cast<int>(tick))}), HardwareResult::ok);
    ASSERT_EQ(hw.read(s), HardwareResult::ok);
    EXPECT_EQ(s.stroke, command_at(static_cast<int>(tick))) << "only the target's scans are applied";
  };
  auto intruder_events = [&](std::int64_t at_ns, bool final = false) {
    Events ev;
    hw.report(ev.sink(), at_ns, final);
    std::vector<std::string> out;
    for (const auto& e : ev.list)
      if (e.first == "intruder") out.push_back(e.second);
    return out;
  };
  const std::int64_t t0 = 1'000'000'000'000;
  constexpr std::int64_t ms = 1'000'000;

  send(a, 1);
  step();
  auto e = intruder_events(t0);
  ASSERT_EQ(e.size(), 1u);
  EXPECT_NE(e[0].find("1 datagram(s) refused from " + a_text), std::string::npos) << e[0];
  EXPECT_NE(e[0].find("none was applied"), std::string::npos) << e[0];

  // A flood from the same sender over half a second of ticks: counted, no Event.
  send(a, 40);
  for (int k = 1; k <= 10; ++k) {
    step();
    EXPECT_TRUE(intruder_events(t0 + 50 * k * ms).empty()) << k;
  }
  EXPECT_EQ(hw.intruders(), 41u);

  // Another sender is named at once, whatever the first one's limit.
  send(c, 3);
  step();
  e = intruder_events(t0 + 600 * ms);
  ASSERT_EQ(e.size(), 1u);
  EXPECT_NE(e[0].find("3 datagram(s) refused from " + c_text), std::string::npos) << e[0];

  // A second after its first Event, the first sender's count since then.
  step();
  e = intruder_events(t0 + 1000 * ms);
  ASSERT_EQ(e.size(), 1u);
  EXPECT_NE(e[0].find("40 more datagram(s) refused from " + a_text + " in the last 1 s (41 from it in all)"),
            std::string::npos)
      << e[0];
  EXPECT_TRUE(intruder_events(t0 + 1500 * ms).empty());

  // The last report holds nothing back.
  send(a, 2);
  step();
  EXPECT_TRUE(intruder_events(t0 + 1600 * ms).empty());
  e = intruder_events(t0 + 1700 * ms, true);
  ASSERT_EQ(e.size(), 1u);
  EXPECT_NE(e[0].find("2 more datagram(s) refused from " + a_text), std::string::npos) << e[0];
  EXPECT_NE(e[0].find("(43 from it in all)"), std::string::npos) << e[0];
  EXPECT_TRUE(intruder_events(t0 + 9000 * ms, true).empty());
  EXPECT_EQ(hw.intruders(), 46u);
  EXPECT_EQ(hw.refused(), 0u);
  EXPECT_FALSE(hw.faulted());
}

// After a fault: the hold of the last command, then a ramp to rest within
// the bounds, ticks going on.
void expect_hold_then_ramp(const TestDefinition& t, const std::vector<udp::Command>& after, const Vec6& last) {
  ASSERT_GT(after.size(), 10u);
  const double dt = 1.0 / t.control_rate_hz;
  const auto hold = static_cast<std::size_t>(std::ceil(t.controller.ramp_hold_s / dt - 1e-9));
  for (std::size_t i = 0; i < std::min(hold, after.size()); ++i) EXPECT_EQ(after[i].stroke_cmd, last) << i;
  double vmax = 0.0, amax = 0.0;
  for (std::size_t i = 1; i < after.size(); ++i) {
    EXPECT_EQ(after[i].tick, after[i - 1].tick + 1);
    for (int j = 0; j < 6; ++j) {
      const double v = (after[i].stroke_cmd[j] - after[i - 1].stroke_cmd[j]) / dt;
      vmax = std::max(vmax, std::abs(v));
      if (i >= 2) {
        const double a = (after[i].stroke_cmd[j] - 2 * after[i - 1].stroke_cmd[j] + after[i - 2].stroke_cmd[j]) / (dt * dt);
        amax = std::max(amax, std::abs(a));
      }
    }
  }
  EXPECT_LE(vmax, t.controller.ramp_velocity * (1 + 1e-9));
  EXPECT_LE(amax, t.controller.ramp_acceleration * (1 + 1e-6) + 1e-9);
  for (double v : after.back().stroke_cmd) EXPECT_EQ(v, 0.0);
}

// Paced (as the node paces it, at the control rate, but faster), so that the
// target's socket keeps every command for the checks.
void drive_to_rest(UdpHardware& hw) {
  for (int i = 0; i < 200000 && !hw.at_rest(); ++i) {
    (void)hw.write({0, Vec6{}});
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  ASSERT_TRUE(hw.at_rest());
}

TEST(PlantHardware, UdpStatusIsTheTargetsInterlockAndStops) {
  const TestDefinition t = udp_test(25456);
  FakeTarget target(25456, 25457, Vec6{});
  target.run([](const udp::Command& c, std::uint8_t* out) {
    udp::Scan s;
    s.command_tick = c.tick;
    s.stroke = c.stroke_cmd;
    s.status = c.tick >= 20 ? 3.0 : 0.0;
    return udp::encode_scan(udp::default_layout(), s, out, 512);
  });
  UdpHardware hw(t, true);
  hw.configure();
  hw.activate();
  HardwareScan s;
  Vec6 last{};
  int k = 1;
  for (; k < 40; ++k) {
    last = Vec6{1e-3, 0, 0, 0, 0, 0};
    ASSERT_EQ(hw.write({static_cast<std::uint64_t>(k), last}), HardwareResult::ok);
    if (hw.read(s) != HardwareResult::ok) break;
    EXPECT_EQ(s.command_tick, static_cast<std::uint64_t>(k));
  }
  EXPECT_EQ(k, 20) << "the scan with the status is refused, and stops";
  EXPECT_TRUE(hw.faulted());
  EXPECT_EQ(hw.read(s), HardwareResult::error);
  drive_to_rest(hw);
  target.stop();
  std::vector<udp::Command> got = target.commands();
  std::vector<udp::Command> after;
  for (const auto& c : got)
    if (c.tick > 20) after.push_back(c);
  expect_hold_then_ramp(t, after, last);
  Events ev;
  hw.report(ev.sink());
  ASSERT_TRUE(ev.find("target_interlock"));
  EXPECT_NE(ev.find("target_interlock")->find("status 3"), std::string::npos) << *ev.find("target_interlock");
  EXPECT_TRUE(ev.find("rig_at_rest"));
}

TEST(PlantHardware, UdpWatchdogHoldsAndRamps) {
  const TestDefinition t = udp_test(25458, "30 ms");
  FakeTarget target(25458, 25459, Vec6{});
  target.run([](const udp::Command& c, std::uint8_t* out) { return c.tick >= 10 ? std::size_t{0} : echo(c, out); });
  UdpHardware hw(t, true);
  hw.configure();
  hw.activate();
  HardwareScan s;
  const Vec6 last{-2e-3, 1e-3, 0, 0, 0, 1e-3};
  int k = 1;
  for (; k < 20; ++k) {
    ASSERT_EQ(hw.write({static_cast<std::uint64_t>(k), last}), HardwareResult::ok);
    if (hw.read(s) != HardwareResult::ok) break;
  }
  EXPECT_EQ(k, 10);
  EXPECT_TRUE(hw.faulted());
  drive_to_rest(hw);
  target.stop();
  std::vector<udp::Command> after;
  for (const auto& c : target.commands())
    if (c.tick > 10) after.push_back(c);
  expect_hold_then_ramp(t, after, last);
  Events ev;
  hw.report(ev.sink());
  ASSERT_TRUE(ev.find("watchdog"));
  EXPECT_NE(ev.find("watchdog")->find("plant.udp.timeout 0.03 s"), std::string::npos) << *ev.find("watchdog");
  EXPECT_NE(ev.find("watchdog")->find("after command 10"), std::string::npos) << *ev.find("watchdog");
}

TEST(PlantHardware, UdpWithoutATargetFailsToStartNamingThePort) {
  const TestDefinition t = load_test(kSrc / "deploy/examples/paper-sdof-udp.yaml",
                                     {"plant.udp.target=127.0.0.1:25460", "plant.udp.local_port=25461",
                                      "plant.udp.start_timeout=0.2 s"});
  UdpHardware hw(t, true);
  hw.configure();
  try {
    hw.activate();
    FAIL() << "started without a target";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("no scan from the target 127.0.0.1:25460 within 0.2 s"), std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("port 25461"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace marths::plant
