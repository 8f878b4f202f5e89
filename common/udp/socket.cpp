#include "common/udp/socket.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>

namespace marths::udp {

std::string Endpoint::text() const {
  char buf[INET_ADDRSTRLEN] = {};
  inet_ntop(AF_INET, &addr.sin_addr, buf, sizeof buf);
  return std::string(buf) + ":" + std::to_string(ntohs(addr.sin_port));
}

Endpoint make_endpoint(const std::string& host, int port) {
  if (port < 1 || port > 65535) throw std::invalid_argument("port " + std::to_string(port) + " is not in 1..65535");
  Endpoint e;
  e.addr.sin_family = AF_INET;
  e.addr.sin_port = htons(static_cast<std::uint16_t>(port));
  if (inet_pton(AF_INET, host.c_str(), &e.addr.sin_addr) == 1) return e;
  addrinfo hints{};
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_DGRAM;
  addrinfo* res = nullptr;
  const int rc = getaddrinfo(host.c_str(), nullptr, &hints, &res);
  if (rc != 0 || res == nullptr) throw std::invalid_argument("host '" + host + "': " + gai_strerror(rc));
  e.addr.sin_addr = reinterpret_cast<sockaddr_in*>(res->ai_addr)->sin_addr;
  freeaddrinfo(res);
  return e;
}

Endpoint parse_endpoint(const std::string& host_port) {
  const auto colon = host_port.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == host_port.size())
    throw std::invalid_argument("'" + host_port + "' is not HOST:PORT");
  const std::string port = host_port.substr(colon + 1);
  if (port.find_first_not_of("0123456789") != std::string::npos || port.size() > 5)
    throw std::invalid_argument("'" + host_port + "': port '" + port + "' is not a number");
  return make_endpoint(host_port.substr(0, colon), std::stoi(port));
}

Socket::Socket(const std::string& bind_host, int port) {
  if (port < 0 || port > 65535) throw std::invalid_argument("port " + std::to_string(port) + " is not in 0..65535");
  fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd_ < 0) throw std::runtime_error(std::string("socket(AF_INET, SOCK_DGRAM): ") + std::strerror(errno));
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  if (bind_host.empty() || bind_host == "0.0.0.0") {
    a.sin_addr.s_addr = htonl(INADDR_ANY);
  } else {
    a.sin_addr = make_endpoint(bind_host, port == 0 ? 1 : port).addr.sin_addr;
  }
  if (::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    const std::string why = std::strerror(errno);
    ::close(fd_);
    throw std::runtime_error("bind to " + (bind_host.empty() ? std::string("0.0.0.0") : bind_host) + ":" +
                             std::to_string(port) + ": " + why);
  }
  socklen_t len = sizeof a;
  ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
  port_ = ntohs(a.sin_port);
}

Socket::~Socket() {
  if (fd_ >= 0) ::close(fd_);
}

bool Socket::send(const Endpoint& to, const std::uint8_t* data, std::size_t n) noexcept {
  const ssize_t r = ::sendto(fd_, data, n, 0, reinterpret_cast<const sockaddr*>(&to.addr), sizeof to.addr);
  return r == static_cast<ssize_t>(n);
}

long Socket::receive(std::uint8_t* buf, std::size_t capacity, Endpoint& from) noexcept {
  socklen_t len = sizeof from.addr;
  const ssize_t r =
      ::recvfrom(fd_, buf, capacity, MSG_TRUNC | MSG_DONTWAIT, reinterpret_cast<sockaddr*>(&from.addr), &len);
  return r < 0 ? -1 : static_cast<long>(r);
}

bool Socket::wait(std::int64_t timeout_ns) noexcept {
  pollfd p{fd_, POLLIN, 0};
  timespec ts{static_cast<time_t>(timeout_ns / 1'000'000'000), static_cast<long>(timeout_ns % 1'000'000'000)};
  return ::ppoll(&p, 1, timeout_ns < 0 ? nullptr : &ts, nullptr) > 0;
}

}  // namespace marths::udp
