// netdelay: holds every packet of an NFQUEUE queue for a delay with jitter,
// keeping FIFO order, then lets it through. The kernel here has no netem; an
// iptables rule `-j NFQUEUE --queue-num N` inside a test's network namespace
// sends a link's packets through this program.
//
// Order is kept on purpose: independent per-packet jitter reorders heavily,
// and best-effort readers then lose a large share of samples, which is not
// what a real wide-area link does.
//
// Usage: netdelay --queue N --delay-ms D [--jitter-ms J] [--seed S] [--duration-s T]
// glibc's netinet headers must come before the kernel's linux/in.h.
#include <arpa/inet.h>
#include <poll.h>
#include <sys/socket.h>

#include <libnetfilter_queue/libnetfilter_queue.h>
#include <linux/netfilter.h>
#include <signal.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <random>
#include <string>
#include <ctime>

namespace {

volatile sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

std::int64_t now_ns() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

struct Held {
  std::uint32_t id;
  std::int64_t release_ns;
};

struct State {
  std::deque<Held> held;
  std::int64_t delay_ns = 0, jitter_ns = 0, last_release_ns = 0;
  std::mt19937_64 rng{1};
  std::uint64_t packets = 0;
};

int on_packet(nfq_q_handle*, nfgenmsg*, nfq_data* nfa, void* data) {
  auto* st = static_cast<State*>(data);
  const nfqnl_msg_packet_hdr* ph = nfq_get_msg_packet_hdr(nfa);
  if (!ph) return 0;
  std::uniform_int_distribution<std::int64_t> jit(-st->jitter_ns, st->jitter_ns);
  const std::int64_t wanted = now_ns() + st->delay_ns + (st->jitter_ns > 0 ? jit(st->rng) : 0);
  const std::int64_t release = std::max(wanted, st->last_release_ns);  // FIFO
  st->last_release_ns = release;
  st->held.push_back({ntohl(ph->packet_id), release});
  ++st->packets;
  return 0;
}

double arg(int argc, char** argv, const char* name, double def) {
  for (int i = 1; i + 1 < argc; ++i)
    if (std::strcmp(argv[i], name) == 0) {
      char* end = nullptr;
      const double v = std::strtod(argv[i + 1], &end);
      if (!end || *end != '\0') {
        std::fprintf(stderr, "netdelay: %s '%s' is not a number\n", name, argv[i + 1]);
        std::exit(2);
      }
      return v;
    }
  return def;
}

}  // namespace

int main(int argc, char** argv) {
  const int queue = static_cast<int>(arg(argc, argv, "--queue", 0));
  State st;
  st.delay_ns = static_cast<std::int64_t>(arg(argc, argv, "--delay-ms", 20) * 1e6);
  st.jitter_ns = static_cast<std::int64_t>(arg(argc, argv, "--jitter-ms", 0) * 1e6);
  st.rng.seed(static_cast<std::uint64_t>(arg(argc, argv, "--seed", 1)));
  const double duration_s = arg(argc, argv, "--duration-s", 3600);
  if (st.delay_ns < 0 || st.jitter_ns < 0 || st.jitter_ns > st.delay_ns) {
    std::fprintf(stderr, "netdelay: need 0 <= jitter <= delay\n");
    return 2;
  }
  signal(SIGINT, on_signal);
  signal(SIGTERM, on_signal);

  nfq_handle* h = nfq_open();
  if (!h) {
    std::fprintf(stderr, "netdelay: nfq_open failed: %s (root and nfnetlink_queue needed)\n", std::strerror(errno));
    return 1;
  }
  nfq_q_handle* qh = nfq_create_queue(h, static_cast<std::uint16_t>(queue), &on_packet, &st);
  if (!qh) {
    std::fprintf(stderr, "netdelay: nfq_create_queue(%d) failed: %s\n", queue, std::strerror(errno));
    nfq_close(h);
    return 1;
  }
  if (nfq_set_mode(qh, NFQNL_COPY_META, 0) < 0) {
    std::fprintf(stderr, "netdelay: nfq_set_mode failed: %s\n", std::strerror(errno));
    return 1;
  }
  nfq_set_queue_maxlen(qh, 65536);
  const int fd = nfq_fd(h);
  char buf[65536];
  const std::int64_t end_ns = now_ns() + static_cast<std::int64_t>(duration_s * 1e9);
  std::fprintf(stderr, "netdelay: queue %d, delay %.1f ms, jitter %.1f ms\n", queue, static_cast<double>(st.delay_ns) / 1e6,
               static_cast<double>(st.jitter_ns) / 1e6);
  while (!g_stop && now_ns() < end_ns) {
    std::int64_t wait_ns = 50'000'000;
    if (!st.held.empty()) wait_ns = std::max<std::int64_t>(0, st.held.front().release_ns - now_ns());
    pollfd p{fd, POLLIN, 0};
    const timespec timeout{static_cast<time_t>(wait_ns / 1'000'000'000), static_cast<long>(wait_ns % 1'000'000'000)};
    const int r = ppoll(&p, 1, &timeout, nullptr);
    if (r > 0 && (p.revents & POLLIN)) {
      const ssize_t n = recv(fd, buf, sizeof buf, MSG_DONTWAIT);
      if (n > 0) nfq_handle_packet(h, buf, static_cast<int>(n));
    }
    const std::int64_t t = now_ns();
    while (!st.held.empty() && st.held.front().release_ns <= t) {
      nfq_set_verdict(qh, st.held.front().id, NF_ACCEPT, 0, nullptr);
      st.held.pop_front();
    }
  }
  // Let what is held through rather than drop it on exit.
  for (const Held& x : st.held) nfq_set_verdict(qh, x.id, NF_ACCEPT, 0, nullptr);
  std::fprintf(stderr, "netdelay: %llu packets delayed\n", static_cast<unsigned long long>(st.packets));
  nfq_destroy_queue(qh);
  nfq_close(h);
  return 0;
}
