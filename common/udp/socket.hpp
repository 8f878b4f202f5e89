// A UDP socket (IPv4) for the datagrams of common/udp/layout.hpp: bound to a
// local port, sending to one peer, receiving with the sender's address so
// that datagrams from anyone but the peer can be refused and counted. The
// kernel-level filter of connect() is not used on purpose: an intruder must
// be seen to be reported. send, receive and wait are real-time safe.
#pragma once

#include <netinet/in.h>

#include <cstddef>
#include <cstdint>
#include <string>

namespace marths::udp {

struct Endpoint {
  sockaddr_in addr{};
  bool operator==(const Endpoint& o) const noexcept {
    return addr.sin_addr.s_addr == o.addr.sin_addr.s_addr && addr.sin_port == o.addr.sin_port;
  }
  std::string text() const;  // "a.b.c.d:port"
};

// "HOST:PORT" (a name or a dotted address). Throws std::invalid_argument
// naming the text: no port, a port outside 1..65535, an unknown host.
Endpoint parse_endpoint(const std::string& host_port);
// HOST with a port.
Endpoint make_endpoint(const std::string& host, int port);

class Socket {
 public:
  // Binds to bind_host:port (port 0: any). Throws std::runtime_error naming
  // the address and errno's text.
  Socket(const std::string& bind_host, int port);
  ~Socket();
  Socket(const Socket&) = delete;
  Socket& operator=(const Socket&) = delete;

  int port() const noexcept { return port_; }
  // Real-time safe: false when the kernel refused (errno kept).
  bool send(const Endpoint& to, const std::uint8_t* data, std::size_t n) noexcept;
  // Real-time safe, non-blocking: the datagram's size, or -1 when none is
  // waiting. A datagram longer than capacity is reported with its full size
  // (MSG_TRUNC), so a wrong size is seen as such.
  long receive(std::uint8_t* buf, std::size_t capacity, Endpoint& from) noexcept;
  // Real-time safe: waits up to timeout_ns for a datagram; true if one is there.
  bool wait(std::int64_t timeout_ns) noexcept;

 private:
  int fd_ = -1;
  int port_ = 0;
};

}  // namespace marths::udp
