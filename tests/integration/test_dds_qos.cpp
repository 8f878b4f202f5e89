// The DDS layer on loopback, each test in its own domain: deadline-missed
// counters on both sides, sample delivery, partitions, and error messages.
#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "common/clock.hpp"
#include "common/rt_loop.hpp"
#include "common/dds/dds.hpp"
#include "common/dds/node.hpp"
#include "common/dds/qos.hpp"
#include "common/dds/topics.hpp"

namespace marths {
namespace {

using namespace std::chrono_literals;

// One loopback domain per test: ids 40.. are not used by the examples.
struct LoopbackDomain {
  explicit LoopbackDomain(int id) : domain(id, qos::loopback_config()), pp(id) {}
  dds::Domain domain;
  dds::Participant pp;
};

dds::Qos loop(double period_s, double factor, const std::string& partition = "t") {
  qos::LoopTopic p;
  p.period_s = period_s;
  p.deadline_factor = factor;
  p.partition = partition;
  return qos::loop_topic(p);
}

bool wait_matched(const dds::WriterBase& w, const dds::ReaderBase& r) {
  for (int i = 0; i < 400; ++i) {
    if (w.matched() > 0 && r.matched() > 0) return true;
    std::this_thread::sleep_for(5ms);
  }
  return false;
}

int drain(dds::Reader<marths_Target>& r) {
  int n = 0;
  marths_Target s;
  while (r.take(s)) ++n;
  return n;
}

// Publishes every 1 ms for `d`; a reader, if given, is drained as it goes
// (its keep-last history is shorter than the run).
int publish_for(dds::Writer<marths_Target>& w, std::chrono::milliseconds d, std::uint64_t& step,
                dds::Reader<marths_Target>* r = nullptr) {
  const auto end = std::chrono::steady_clock::now() + d;
  marths_Target s{};
  int received = 0;
  while (std::chrono::steady_clock::now() < end) {
    s.step = step++;
    s.send_time_ns = wall_ns();
    EXPECT_TRUE(w.write(s));
    std::this_thread::sleep_for(1ms);
    if (r) received += drain(*r);
  }
  return received;
}

TEST(DdsQos, NoDeadlineMissesAtSteadyStateWithAGenerousDeadline) {
  LoopbackDomain d(41);
  dds::Topic<marths_Target> topic(d.pp, topic::kTarget);
  // 1 ms samples, 100 ms deadline: only a stall of 100 ms could miss it.
  dds::Writer<marths_Target> w(d.pp, topic, loop(1e-3, 100.0));
  dds::Reader<marths_Target> r(d.pp, topic, loop(1e-3, 100.0));
  ASSERT_TRUE(wait_matched(w, r));
  std::uint64_t step = 0;
  int received = 0;
  received += publish_for(w, 500ms, step, &r);
  std::this_thread::sleep_for(50ms);
  received += drain(r);
  EXPECT_EQ(received, static_cast<int>(step));
  EXPECT_EQ(w.status().deadline_missed, 0u);
  EXPECT_EQ(r.status().deadline_missed, 0u);
  EXPECT_EQ(r.status().samples_lost, 0u);
  w.unregister(marths_Target{});
}

TEST(DdsQos, DeadlineMissesRiseWhenTheWriterPauses) {
  LoopbackDomain d(42);
  dds::Topic<marths_Target> topic(d.pp, topic::kTarget);
  // 20 ms deadline; a 300 ms pause must miss it at least 300/20 - 1 times
  // on each side; we ask for a third of that.
  dds::Writer<marths_Target> w(d.pp, topic, loop(5e-3, 4.0));
  dds::Reader<marths_Target> r(d.pp, topic, loop(5e-3, 4.0));
  ASSERT_TRUE(wait_matched(w, r));
  std::uint64_t step = 0;
  publish_for(w, 100ms, step);
  const auto before_w = w.status().deadline_missed;
  const auto before_r = r.status().deadline_missed;
  std::this_thread::sleep_for(300ms);
  publish_for(w, 50ms, step);
  const auto offered = w.status().deadline_missed - before_w;
  const auto requested = r.status().deadline_missed - before_r;
  EXPECT_GE(offered, 5u) << "offered deadline missed during the pause";
  EXPECT_GE(requested, 5u) << "requested deadline missed during the pause";
  // And they stop rising once the writer is back at its rate: a pause would
  // have added 10 in these 200 ms; allow 2 for a stall of the VM itself
  // (cyclictest sees up to 20 ms here, see BENCHMARKS.md).
  const auto w1 = w.status().deadline_missed, r1 = r.status().deadline_missed;
  publish_for(w, 200ms, step);
  EXPECT_LE(w.status().deadline_missed - w1, 2u);
  EXPECT_LE(r.status().deadline_missed - r1, 2u);
  w.unregister(marths_Target{});
}

TEST(DdsQos, OfferedDeadlineLongerThanRequestedDoesNotMatch) {
  LoopbackDomain d(43);
  dds::Topic<marths_Target> topic(d.pp, topic::kTarget);
  dds::Writer<marths_Target> w(d.pp, topic, loop(1e-3, 50.0));
  dds::Reader<marths_Target> r(d.pp, topic, loop(1e-3, 10.0));
  std::this_thread::sleep_for(300ms);
  EXPECT_EQ(w.matched(), 0u);
  EXPECT_EQ(r.matched(), 0u);
}

TEST(DdsQos, PartitionsIsolateTests) {
  LoopbackDomain d(44);
  dds::Topic<marths_Target> topic(d.pp, topic::kTarget);
  dds::Writer<marths_Target> w(d.pp, topic, loop(1e-3, 0.0, "test-a"));
  dds::Reader<marths_Target> other(d.pp, topic, loop(1e-3, 0.0, "test-b"));
  dds::Reader<marths_Target> same(d.pp, topic, loop(1e-3, 0.0, "test-a"));
  ASSERT_TRUE(wait_matched(w, same));
  marths_Target s{};
  s.step = 7;
  ASSERT_TRUE(w.write(s));
  std::this_thread::sleep_for(100ms);
  marths_Target got{};
  EXPECT_TRUE(same.take(got));
  EXPECT_EQ(got.step, 7u);
  EXPECT_FALSE(other.take(got));
  EXPECT_EQ(other.matched(), 0u);
}

TEST(DdsQos, FailuresNameTheCallAndTheReturnCode) {
  LoopbackDomain d(45);
  dds::Topic<marths_Target> topic(d.pp, topic::kTarget);
  try {
    // A topic handle that does not exist.
    dds::ReaderBase bad(d.pp.handle(), 123456789, dds::Qos(), "NoSuchTopic");
    FAIL() << "expected DdsError";
  } catch (const dds::DdsError& e) {
    EXPECT_NE(std::string(e.what()).find("dds_create_reader(NoSuchTopic)"), std::string::npos) << e.what();
  }
  try {
    dds::check(DDS_RETCODE_BAD_PARAMETER, "dds_create_writer");
    FAIL() << "expected DdsError";
  } catch (const dds::DdsError& e) {
    EXPECT_NE(std::string(e.what()).find("dds_create_writer"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("Bad Parameter"), std::string::npos) << e.what();
  }
}

// Only the services a tick waits on get a SCHED_FIFO receive thread: one of
// the recorder's at the same priority would hold numsub's behind it.
TEST(DdsQos, RealtimeReceiveThreadOnlyOnTheLoopsPath) {
  TestDefinition t;
  const int expected = rt::fifo_allowed() ? t.realtime.priority - 5 : 0;
  for (const char* s : {"controller", "plant", "numsub", "openfresco", "excite"}) {
    EXPECT_EQ(dds_recv_priority(Mode::realtime, t, s), expected) << s;
    EXPECT_EQ(dds_recv_priority(Mode::lockstep, t, s), 0) << s;
  }
  for (const char* s : {"recorder", "monitor", "dashboard", "launcher", "instrument"})
    EXPECT_EQ(dds_recv_priority(Mode::realtime, t, s), 0) << s;
  // Its priority is in the configuration Cyclone gets, absent at 0; every
  // realtime participant keeps the larger socket buffer, the recorder's too.
  const std::string loop = resolve_dds_config("loopback", true, 75);
  const std::string off_loop = resolve_dds_config("loopback", true, 0);
  const std::string lockstep = resolve_dds_config("loopback");
  EXPECT_NE(loop.find("<Priority>75</Priority>"), std::string::npos);
  EXPECT_EQ(off_loop.find("<Threads>"), std::string::npos);
  EXPECT_NE(loop.find("<SocketReceiveBufferSize min=\"8MB\"/>"), std::string::npos);
  EXPECT_NE(off_loop.find("<SocketReceiveBufferSize min=\"8MB\"/>"), std::string::npos);
  EXPECT_EQ(lockstep.find("<Internal>"), std::string::npos);
}

}  // namespace
}  // namespace marths
