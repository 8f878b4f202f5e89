// openfresco: an OpenFresco experimental site in numsub's place. An OpenFresco
// client (OpenSees `element genericClient` or `expSite ShadowSite`, or one of
// OpenFresco's generic clients) connects over TCP and steps the test: each
// setTrialResponse becomes Target(k), and getForce / getDisp /
// getDaqResponse are answered from Restoring(k), as numsub would integrate
// with it. Lockstep comes naturally: the client waits for each answer.
//
// Unlike OpenFresco's own sites, every read is bounded (numerical.timeout),
// a closed connection ends the test cleanly, and nothing a client sends is
// commanded before it is checked (protocol.hpp): a bad message is an Event
// naming it, the test stops at the pose it holds and ramps to rest.
//
// Exit codes: 0 the client ended the test (shutdown, die or a closed
// connection); 2 not started; 3 the controller stopped it; 4 the client
// went silent, or never came; 5 a bad message or a trial past the limits;
// 6 a foreign sample.
#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <optional>
#include <stdexcept>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "common/clock.hpp"
#include "common/dds/node.hpp"
#include "services/openfresco/protocol.hpp"
#include "services/openfresco/site_mapping.hpp"

namespace marths::openfresco {
namespace {

// One file descriptor, closed once.
class Fd {
 public:
  Fd() = default;
  explicit Fd(int fd) : fd_(fd) {}
  ~Fd() { reset(); }
  Fd(Fd&& o) noexcept : fd_(std::exchange(o.fd_, -1)) {}
  Fd& operator=(Fd&& o) noexcept {
    if (this != &o) {
      reset();
      fd_ = std::exchange(o.fd_, -1);
    }
    return *this;
  }
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  int get() const noexcept { return fd_; }
  explicit operator bool() const noexcept { return fd_ >= 0; }
  void reset() noexcept {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }

 private:
  int fd_ = -1;
};

std::string peer_of(const sockaddr_in& a) {
  char buf[INET_ADDRSTRLEN] = {};
  inet_ntop(AF_INET, &a.sin_addr, buf, sizeof buf);
  return fmt::format("{}:{}", buf, ntohs(a.sin_port));
}

std::string address_of(const sockaddr_in& a) {
  char buf[INET_ADDRSTRLEN] = {};
  inet_ntop(AF_INET, &a.sin_addr, buf, sizeof buf);
  return buf;
}

Fd listen_on(const std::string& bind_addr, int port) {
  Fd s(::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0));
  if (!s) throw std::runtime_error(fmt::format("socket: {}", std::strerror(errno)));
  const int one = 1;
  (void)setsockopt(s.get(), SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  if (inet_pton(AF_INET, bind_addr.c_str(), &a.sin_addr) != 1) {
    throw std::runtime_error(fmt::format("numerical.bind '{}' is not an IPv4 address", bind_addr));
  }
  if (::bind(s.get(), reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    throw std::runtime_error(fmt::format("cannot listen on {}:{} (numerical.bind, numerical.port): {}", bind_addr, port,
                                         std::strerror(errno)));
  }
  if (::listen(s.get(), 4) != 0) throw std::runtime_error(fmt::format("listen on {}:{}: {}", bind_addr, port, std::strerror(errno)));
  return s;
}

enum class Read { ok, timeout, closed, error, stop };

// Reads exactly n bytes within timeout_s (the whole message). `idle` is
// called between polls (every 50 ms at most) and returns false to stop.
// `got` is how many bytes came before a timeout or a close.
template <typename Idle>
Read read_exact(int fd, std::uint8_t* buf, std::size_t n, double timeout_s, Idle&& idle, std::size_t& got) {
  got = 0;
  const std::int64_t deadline = monotonic_ns() + static_cast<std::int64_t>(timeout_s * 1e9);
  while (got < n) {
    const std::int64_t left = deadline - monotonic_ns();
    if (left <= 0) return Read::timeout;
    pollfd p{fd, POLLIN, 0};
    const int rc = ::poll(&p, 1, static_cast<int>(std::min<std::int64_t>(left / 1000000 + 1, 50)));
    if (rc < 0 && errno != EINTR) return Read::error;
    if (rc > 0) {
      const ssize_t r = ::recv(fd, buf + got, n - got, 0);
      if (r == 0) return Read::closed;
      if (r < 0) {
        if (errno == EINTR || errno == EAGAIN) continue;
        return errno == ECONNRESET ? Read::closed : Read::error;
      }
      got += static_cast<std::size_t>(r);
      continue;
    }
    if (!idle()) return Read::stop;
  }
  return Read::ok;
}

bool write_all(int fd, const std::vector<std::uint8_t>& b) {
  std::size_t done = 0;
  while (done < b.size()) {
    const ssize_t w = ::send(fd, b.data() + done, b.size() - done, MSG_NOSIGNAL);
    if (w < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    done += static_cast<std::size_t>(w);
  }
  return true;
}

const char* read_text(Read r) {
  switch (r) {
    case Read::ok: return "ok";
    case Read::timeout: return "timed out";
    case Read::closed: return "connection closed";
    case Read::error: return "socket error";
    case Read::stop: return "stopped";
  }
  return "?";
}

int run(Node& node) {
  const TestDefinition& t = node.test();
  const auto& nc = t.numerical;
  if (nc.source != "openfresco") {
    throw ConfigError(fmt::format("{}: numerical.source is '{}': marths-openfresco serves numerical.source openfresco",
                                  t.file.string(), nc.source));
  }
  const Protocol proto = nc.protocol == "actor" ? Protocol::actor : Protocol::simapp;
  const SiteMapping map = SiteMapping::from(nc);
  const double dt = 1.0 / t.sim_rate_hz;
  const std::uint64_t max_steps = nc.max_steps;
  const int n = map.n_dofs();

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
  node.set_progress_unit("steps");
  node.set_progress(0, 0);

  // Configure: the port is taken here, before anything else waits on it.
  Fd listener = listen_on(nc.bind, nc.port);
  const std::string where = fmt::format("{}:{}", nc.bind, nc.port);
  node.log(fmt::format("OpenFresco {} site listening on {} (units {}, {}; {} client DOF(s); read timeout {:g} s)",
                       nc.protocol, where, nc.length_unit, nc.force_unit, n, nc.timeout_s));
  node.set_detail(fmt::format("waiting for an OpenFresco {} client on {}", nc.protocol, where));

  struct StopStatus {
    Node& nd;
    ~StopStatus() { nd.stop_status(); }
  } stop_status{node};
  node.start_status();

  auto allowed = [&](const std::string& addr) {
    return nc.allow.empty() || std::find(nc.allow.begin(), nc.allow.end(), addr) != nc.allow.end();
  };
  // A connection that is not the site's client: closed at once, with an Event.
  auto refuse = [&](const char* why) {
    sockaddr_in a{};
    socklen_t len = sizeof a;
    Fd c(::accept4(listener.get(), reinterpret_cast<sockaddr*>(&a), &len, SOCK_CLOEXEC));
    if (!c) return;
    node.event(marths_SEVERITY_WARNING, "client_refused", fmt::format("connection from {} refused: {}", peer_of(a), why));
  };
  auto poll_listener = [&](int ms) {
    pollfd p{listener.get(), POLLIN, 0};
    return ::poll(&p, 1, ms) > 0;
  };

  // ---- the client: connect and set up, within numerical.connect_timeout ----
  Fd client;
  std::string client_name;
  Sizes sizes;
  double peer_tag = 0.0;
  int status = 0;
  const std::int64_t connect_deadline = monotonic_ns() + static_cast<std::int64_t>(nc.connect_timeout_s * 1e9);
  auto no_stop = [&] { return !node.abort_requested(); };
  while (!client && status == 0) {
    if (node.abort_requested()) {
      status = 2;
      break;
    }
    if (monotonic_ns() > connect_deadline) {
      node.event(marths_SEVERITY_ERROR, "client_lost",
                 fmt::format("no OpenFresco client connected to {} within {:g} s (numerical.connect_timeout)", where,
                             nc.connect_timeout_s));
      status = 4;
      break;
    }
    if (!poll_listener(50)) continue;
    sockaddr_in a{};
    socklen_t len = sizeof a;
    Fd c(::accept4(listener.get(), reinterpret_cast<sockaddr*>(&a), &len, SOCK_CLOEXEC));
    if (!c) continue;
    const std::string addr = address_of(a);
    if (!allowed(addr)) {
      node.event(marths_SEVERITY_WARNING, "client_refused",
                 fmt::format("connection from {} refused: not in numerical.allow ({})", peer_of(a), fmt::join(nc.allow, ", ")));
      continue;
    }
    const int one = 1;
    (void)setsockopt(c.get(), IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    client_name = peer_of(a);
    // The setup, every read bounded; a bad one is refused with its Event and
    // the site waits for another client until the connect timeout.
    try {
      std::size_t got = 0;
      auto need = [&](std::size_t bytes, const char* what) {
        std::vector<std::uint8_t> b(bytes);
        const Read r = read_exact(c.get(), b.data(), bytes, nc.timeout_s, no_stop, got);
        if (r != Read::ok) {
          throw ProtocolError(r == Read::timeout ? "client_lost" : "client_closed",
                              fmt::format("{} from {}: {} after {} of {} bytes", what, client_name, read_text(r), got, bytes));
        }
        return b;
      };
      if (proto == Protocol::simapp) {
        sizes = decode_simapp_sizes(need(44, "SimApp setup (11 int32)"));
      } else {
        decode_handshake(need(4, "endianness handshake"));
        if (!write_all(c.get(), encode_handshake())) throw ProtocolError("client_closed", "handshake: the client went away");
        const std::vector<std::uint8_t> open_bytes = need(8 * kActorOpenSize, "actor open (256 float64)");
        // The answer names this site's version whatever the client's, so an
        // OpenFresco ShadowSite prints the mismatch rather than hanging.
        double version = 2.8;
        std::optional<ProtocolError> version_error;
        try {
          const Message m = decode_actor_open(open_bytes);
          version = m.version;
          peer_tag = m.tag;
        } catch (const ProtocolError& e) {
          if (e.code() != kVersion) throw;
          version_error = e;
        }
        const double reply[3] = {0.0, static_cast<double>(t.site), version};
        (void)write_all(c.get(), encode_doubles(reply, kActorOpenSize));
        if (version_error) throw *version_error;
        const int data_size = decode_actor_setup(need(8 * kActorOpenSize, "actor setup (256 float64)"));
        sizes = decode_actor_sizes(need(40, "actor setup sizes (10 int32)"), data_size);
      }
      check_sizes_for_mapping(sizes, n, proto);
      client = std::move(c);
    } catch (const ProtocolError& e) {
      node.event(marths_SEVERITY_ERROR, e.code(), fmt::format("client {}: {}; connection closed, nothing moved", client_name, e.what()));
    }
  }
  if (status != 0) {
    node.finish(marths_SERVICE_FAILED, {});
    return status;
  }
  node.log(fmt::format("client {} connected: trial disp {} vel {} accel {} time {}; response disp {} vel {} accel {} "
                       "force {} time {}; {} float64 per message{}",
                       client_name, sizes.ctrl[0], sizes.ctrl[1], sizes.ctrl[2], sizes.ctrl[4], sizes.daq[0], sizes.daq[1],
                       sizes.daq[2], sizes.daq[3], sizes.daq[4], sizes.data_size,
                       proto == Protocol::actor ? fmt::format(", ShadowSite tag {:g}", peer_tag) : std::string()));
  node.set_detail(fmt::format("OpenFresco client {}", client_name));

  if (!node.wait_for_start({&target_writer}, {&restoring_reader})) {
    node.finish(marths_SERVICE_FAILED, {});
    return 2;
  }

  marths_Target target{};
  target.site = t.site;
  target.test_hash = t.hash;
  Vec6 x_prev{}, x_now{};
  std::uint64_t k = 0;
  std::uint64_t last_step = max_steps;
  auto publish = [&](std::uint64_t step, const Vec6& x, const Vec6& v, const Vec6& a) {
    target.step = step;
    target.last_step = last_step;
    target.t = static_cast<double>(step) * dt;
    for (int i = 0; i < 6; ++i) {
      target.x[i] = x[i];
      target.v[i] = v[i];
      target.a[i] = a[i];
    }
    target.send_time_ns = wall_ns();
    if (target_writer.write(target)) target_stats.samples.fetch_add(1, std::memory_order_relaxed);
  };

  // Waits for Restoring(step), as numsub does: while the controller holds or
  // ramps, waiting is no fault; it is one when the controller goes away.
  marths_Restoring last_rest{};
  bool controller_stopped = false, controller_lost = false;
  auto wait_restoring = [&](std::uint64_t step) -> int {
    const auto timeout = static_cast<std::int64_t>(t.qos.step_timeout_s * 1e9);
    std::int64_t waited_from = monotonic_ns();
    marths_Restoring rest{};
    for (;;) {
      while (restoring_reader.take(rest)) {
        if (rest.site != t.site) continue;
        if (rest.test_hash != t.hash) {
          node.event(marths_SEVERITY_FATAL, "foreign_sample",
                     fmt::format("Restoring({}) of definition {:016x}, this test is {:016x}: refused; stopping",
                                 rest.step, rest.test_hash, t.hash),
                     step);
          return 6;
        }
        if (rest.step < step) continue;
        restoring_stats.samples.fetch_add(1, std::memory_order_relaxed);
        restoring_stats.latency.add(wall_ns() - rest.send_time_ns);
        bool finite = true;
        for (int i = 0; i < 6; ++i) finite = finite && std::isfinite(rest.r_meas[i]) && std::isfinite(rest.x_meas[i]);
        if (!finite) {
          node.event(marths_SEVERITY_ERROR, "non_finite",
                     fmt::format("Restoring({}) has a non-finite value; not passed to the client; stopping", rest.step), step);
          return 5;
        }
        last_rest = rest;
        return 0;
      }
      marths_TestState ts;
      while (state_reader.take(ts)) {
        if (ts.test_hash != t.hash || ts.site != t.site) continue;
        if (ts.phase == marths_PHASE_ABORTED || ts.phase == marths_PHASE_DONE) {
          node.event(marths_SEVERITY_WARNING, "aborted", fmt::format("the controller stopped the test: {}", ts.reason), step);
          controller_stopped = true;
          return 3;
        }
        if (ts.phase == marths_PHASE_HELD || ts.phase == marths_PHASE_RAMP_DOWN) waited_from = monotonic_ns();
      }
      if (restoring_reader.alive_writers() == 0) {
        node.event(marths_SEVERITY_ERROR, "peer_lost",
                   fmt::format("the controller is gone (its Restoring writer lost its liveliness) at step {}", step), step);
        controller_lost = true;
        return 4;
      }
      if (monotonic_ns() - waited_from > timeout) {
        node.event(marths_SEVERITY_ERROR, "peer_lost",
                   fmt::format("no Restoring for step {} within {:g} s: controller gone?", step, t.qos.step_timeout_s), step);
        controller_lost = true;
        return 4;
      }
      ws.wait(DDS_MSECS(20));
    }
  };
  // The end the client chose or a fault: one last Target at the pose the
  // box holds, at rest, and the record ends there; the controller then ramps
  // to rest as at the end of any record.
  auto end_at_rest = [&] {
    if (controller_stopped || controller_lost) return;
    last_step = k + 1;
    publish(k + 1, x_now, Vec6{}, Vec6{});
    if (wait_restoring(k + 1) == 0) {
      k = k + 1;
      node.set_progress(k + 1, 0);
    }
  };

  // Step 0: the structure at rest, as numsub starts.
  publish(0, Vec6{}, Vec6{}, Vec6{});
  status = wait_restoring(0);
  node.set_progress(1, 0);

  std::vector<std::uint8_t> buf(static_cast<std::size_t>(sizes.data_size) * 8);
  std::vector<double> trial_vel(static_cast<std::size_t>(n), 0.0), trial_accel(static_cast<std::size_t>(n), 0.0);
  double trial_time = 0.0;
  bool have_trial_time = false;
  std::uint64_t commits = 0;
  bool ignored_logged = false;
  // While the site waits for the client: a second client is refused, the
  // controller's end is noticed.
  auto idle = [&] {
    if (poll_listener(0)) refuse(fmt::format("the site is busy with client {}", client_name).c_str());
    marths_TestState ts;
    while (state_reader.take(ts)) {
      if (ts.test_hash != t.hash || ts.site != t.site) continue;
      if (ts.phase == marths_PHASE_ABORTED || ts.phase == marths_PHASE_DONE) {
        node.event(marths_SEVERITY_WARNING, "aborted", fmt::format("the controller stopped the test: {}", ts.reason), k);
        controller_stopped = true;
        return false;
      }
    }
    return true;
  };
  auto reply = [&](const std::vector<double>& values) {
    if (!write_all(client.get(), encode_doubles(values, static_cast<std::size_t>(sizes.data_size)))) {
      node.event(marths_SEVERITY_WARNING, "client_closed", fmt::format("client {} went away before its answer", client_name), k);
      return false;
    }
    return true;
  };
  auto measured = [&](bool disp) {
    Vec6 v{};
    for (int i = 0; i < 6; ++i) v[i] = disp ? last_rest.x_meas[i] : last_rest.r_meas[i];
    return disp ? map.displacement_to_client(v) : map.force_to_client(v);
  };

  while (status == 0) {
    std::size_t got = 0;
    const Read r = read_exact(client.get(), buf.data(), buf.size(), nc.timeout_s, idle, got);
    if (r == Read::stop) {
      status = 3;
      break;
    }
    if (r == Read::timeout && got == 0) {
      node.event(marths_SEVERITY_ERROR, "client_lost",
                 fmt::format("client {} silent for {:g} s (numerical.timeout) after step {}: holding, then to rest",
                             client_name, nc.timeout_s, k),
                 k);
      status = 4;
      break;
    }
    if (r != Read::ok && got > 0) {
      node.event(marths_SEVERITY_ERROR, kWrongSize,
                 fmt::format("client {}: a message of {} bytes, expected {} ({} float64), then {}: refused, nothing "
                             "moved; stopping",
                             client_name, got, buf.size(), sizes.data_size, read_text(r)),
                 k);
      status = 5;
      break;
    }
    if (r == Read::closed) {
      node.event(marths_SEVERITY_INFO, "client_closed",
                 fmt::format("client {} closed the connection after step {}: the test ends", client_name, k), k);
      break;
    }
    if (r != Read::ok) {
      node.event(marths_SEVERITY_ERROR, "client_lost", fmt::format("client {}: {}: stopping", client_name, read_text(r)), k);
      status = 4;
      break;
    }
    Message m;
    try {
      m = decode_message(buf, sizes, proto);
    } catch (const ProtocolError& e) {
      node.event(marths_SEVERITY_ERROR, e.code(),
                 fmt::format("client {}: {}: refused, nothing moved; stopping", client_name, e.what()), k);
      status = 5;
      break;
    }
    bool done = false;
    switch (m.action) {
      case Action::open:
      case Action::setup:
        if (!ignored_logged) node.log(fmt::format("client {} sent {} while stepping: ignored", client_name, action_name(m.action)));
        ignored_logged = true;
        break;
      case Action::set_trial: {
        if (k + 1 > max_steps) {
          node.event(marths_SEVERITY_ERROR, "max_steps",
                     fmt::format("trial {} is past numerical.max_steps ({}): refused; stopping", k + 1, max_steps), k);
          status = 5;
          break;
        }
        const Vec6 x = map.to_cartesian(m.disp);
        for (int i = 0; i < 6; ++i) {
          if (std::abs(x[i]) > t.controller.pose_limit[i]) {
            static const char* kDof[6] = {"x", "y", "z", "rx", "ry", "rz"};
            node.event(marths_SEVERITY_ERROR, "limit",
                       fmt::format("client {}: trial {} puts {} at {:.6g} {}, beyond controller.pose_limit {:.6g} {}: "
                                   "refused, nothing moved; stopping",
                                   client_name, k + 1, kDof[i], i < 3 ? x[i] * 1e3 : x[i] * 180 / M_PI, i < 3 ? "mm" : "deg",
                                   i < 3 ? t.controller.pose_limit[i] * 1e3 : t.controller.pose_limit[i] * 180 / M_PI,
                                   i < 3 ? "mm" : "deg"),
                       k);
            status = 5;
            break;
          }
        }
        if (status != 0) break;
        // Velocity and acceleration: the client's, or differences of the
        // trials when it sends none.
        Vec6 v{}, a{};
        if (!m.vel.empty()) {
          v = map.to_cartesian(m.vel);
          trial_vel = m.vel;
        } else {
          for (int i = 0; i < 6; ++i) v[i] = (x[i] - x_now[i]) / dt;
        }
        if (!m.accel.empty()) {
          a = map.to_cartesian(m.accel);
          trial_accel = m.accel;
        } else {
          for (int i = 0; i < 6; ++i) a[i] = (x[i] - 2 * x_now[i] + x_prev[i]) / (dt * dt);
        }
        if (!m.time.empty()) {
          trial_time = m.time[0];
          have_trial_time = true;
        }
        x_prev = x_now;
        x_now = x;
        ++k;
        publish(k, x, v, a);
        status = wait_restoring(k);
        node.set_progress(k + 1, 0);
        break;
      }
      case Action::commit:
        ++commits;
        break;
      case Action::execute:
        break;
      case Action::get_force:
        done = !reply(measured(false));
        break;
      case Action::get_disp:
        done = !reply(measured(true));
        break;
      case Action::get_vel:
        done = !reply(trial_vel);
        break;
      case Action::get_accel:
        done = !reply(trial_accel);
        break;
      case Action::get_time:
        done = !reply({have_trial_time ? trial_time : static_cast<double>(k) * dt});
        break;
      case Action::get_daq: {
        std::vector<double> out;
        auto add = [&](std::size_t i, const std::vector<double>& v) {
          if (sizes.daq[i] > 0) out.insert(out.end(), v.begin(), v.end());
        };
        add(Resp::disp, measured(true));
        add(Resp::vel, trial_vel);
        add(Resp::accel, trial_accel);
        add(Resp::force, measured(false));
        if (sizes.daq[Resp::time] > 0) out.push_back(have_trial_time ? trial_time : static_cast<double>(k) * dt);
        done = !reply(out);
        break;
      }
      case Action::get_initial_stiff:
        done = !reply(map.column_major(nc.initial_stiffness));
        break;
      case Action::get_tangent_stiff:
        done = !reply(map.column_major(nc.tangent_stiffness));
        break;
      case Action::get_damp:
        done = !reply(map.column_major(nc.damping));
        break;
      case Action::get_mass:
        done = !reply(map.column_major(nc.mass));
        break;
      case Action::die:
        if (proto == Protocol::actor) {
          const double bye[2] = {4.0, static_cast<double>(t.site)};
          (void)write_all(client.get(), encode_doubles(bye, static_cast<std::size_t>(sizes.data_size)));
        }
        node.event(marths_SEVERITY_INFO, "client_done",
                   fmt::format("client {} sent {} after step {} ({} commits): the test ends", client_name,
                               proto == Protocol::actor ? "die" : "shutdown", k, commits),
                   k);
        done = true;
        break;
    }
    if (done) break;
  }
  client.reset();
  if (status != 3 && status != 6) end_at_rest();
  node.log(fmt::format("{} steps from client {}, {} commits", k, client_name, commits));
  node.finish(status == 0 ? marths_SERVICE_DONE : marths_SERVICE_FAILED, {&target_writer});
  target_writer.unregister(target);
  return status;
}

}  // namespace
}  // namespace marths::openfresco

int main(int argc, char** argv) {
  return marths::service_main(argc, argv, "openfresco",
                              "marths-openfresco: an OpenFresco experimental site in place of numsub",
                              marths::openfresco::run);
}
