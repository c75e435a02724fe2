#include "ioct/hal/udp_multicast_can_bus.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <stdexcept>

#include "ioct/hal/udp_can_codec.h"
#include "ioct/proto/check.h"

namespace ioct::hal {
namespace {

[[noreturn]] void ThrowErrno(const std::string& what) {
  throw std::runtime_error("UdpMulticastCanBus: " + what + ": " + std::strerror(errno));
}

void CloseQuietly(int fd) {
  if (fd >= 0) ::close(fd);
}

double WallTimeSeconds() {
  const auto now = std::chrono::system_clock::now().time_since_epoch();
  return std::chrono::duration<double>(now).count();
}

}  // namespace

UdpMulticastCanBus::UdpMulticastCanBus(const std::string& group, std::uint16_t port,
                                       const CanBusOptions& options)
    : options_(options), name_("udp_multicast:" + group + ":" + std::to_string(port)) {
  options_.Validate();
  sockaddr_storage destination{};
  socklen_t destination_length = 0;
  in_addr group_v4{};
  in6_addr group_v6{};
  if (inet_pton(AF_INET, group.c_str(), &group_v4) == 1) {
    if ((ntohl(group_v4.s_addr) >> 28) != 0xE) {
      throw std::invalid_argument("UdpMulticastCanBus: " + group +
                                  " is not an IPv4 multicast group (224.0.0.0/4)");
    }
    auto* address = reinterpret_cast<sockaddr_in*>(&destination);
    address->sin_family = AF_INET;
    address->sin_port = htons(port);
    address->sin_addr = group_v4;
    destination_length = sizeof(sockaddr_in);
  } else if (inet_pton(AF_INET6, group.c_str(), &group_v6) == 1) {
    if (group_v6.s6_addr[0] != 0xFF) {
      throw std::invalid_argument("UdpMulticastCanBus: " + group +
                                  " is not an IPv6 multicast group (ff00::/8)");
    }
    ipv6_ = true;
    auto* address = reinterpret_cast<sockaddr_in6*>(&destination);
    address->sin6_family = AF_INET6;
    address->sin6_port = htons(port);
    address->sin6_addr = group_v6;
    destination_length = sizeof(sockaddr_in6);
  } else {
    throw std::invalid_argument("UdpMulticastCanBus: '" + group + "' is not an IPv4 or IPv6 address");
  }
  const int family = ipv6_ ? AF_INET6 : AF_INET;

  // Receive socket, set up as python-can does: reuse, bind to the port on any address, join the group.
  receive_fd_ = ::socket(family, SOCK_DGRAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (receive_fd_ < 0) ThrowErrno("socket");
  try {
    const int one = 1;
    if (::setsockopt(receive_fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof(one)) != 0)
      ThrowErrno("SO_REUSEADDR");
    if (ipv6_) {
      sockaddr_in6 any{};
      any.sin6_family = AF_INET6;
      any.sin6_port = htons(port);
      any.sin6_addr = in6addr_any;
      if (::bind(receive_fd_, reinterpret_cast<sockaddr*>(&any), sizeof(any)) != 0) {
        ThrowErrno("bind [::]:" + std::to_string(port));
      }
      ipv6_mreq request{};
      request.ipv6mr_multiaddr = group_v6;
      request.ipv6mr_interface = 0;
      if (::setsockopt(receive_fd_, IPPROTO_IPV6, IPV6_JOIN_GROUP, &request, sizeof(request)) != 0) {
        ThrowErrno("IPV6_JOIN_GROUP " + group);
      }
    } else {
      sockaddr_in any{};
      any.sin_family = AF_INET;
      any.sin_port = htons(port);
      any.sin_addr.s_addr = htonl(INADDR_ANY);
      if (::bind(receive_fd_, reinterpret_cast<sockaddr*>(&any), sizeof(any)) != 0) {
        ThrowErrno("bind 0.0.0.0:" + std::to_string(port));
      }
      ip_mreq request{};
      request.imr_multiaddr = group_v4;
      request.imr_interface.s_addr = htonl(INADDR_ANY);
      if (::setsockopt(receive_fd_, IPPROTO_IP, IP_ADD_MEMBERSHIP, &request, sizeof(request)) != 0) {
        ThrowErrno("IP_ADD_MEMBERSHIP " + group);
      }
    }

    // Send socket: own ephemeral port, connected to the group, so its local address names our frames.
    send_fd_ = ::socket(family, SOCK_DGRAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
    if (send_fd_ < 0) ThrowErrno("socket (send)");
    const int hops = options_.hop_limit;
    const int loop = 1;  // peers on this host must see our frames
    if (ipv6_) {
      if (::setsockopt(send_fd_, IPPROTO_IPV6, IPV6_MULTICAST_HOPS, &hops, sizeof(hops)) != 0 ||
          ::setsockopt(send_fd_, IPPROTO_IPV6, IPV6_MULTICAST_LOOP, &loop, sizeof(loop)) != 0) {
        ThrowErrno("IPV6_MULTICAST_HOPS/LOOP");
      }
    } else {
      const unsigned char ttl = static_cast<unsigned char>(hops);
      const unsigned char loop_byte = 1;
      if (::setsockopt(send_fd_, IPPROTO_IP, IP_MULTICAST_TTL, &ttl, sizeof(ttl)) != 0 ||
          ::setsockopt(send_fd_, IPPROTO_IP, IP_MULTICAST_LOOP, &loop_byte, sizeof(loop_byte)) != 0) {
        ThrowErrno("IP_MULTICAST_TTL/LOOP");
      }
    }
    if (::connect(send_fd_, reinterpret_cast<sockaddr*>(&destination), destination_length) != 0) {
      ThrowErrno("connect to " + name_ + " (no multicast route?)");
    }
    sockaddr_storage local{};
    socklen_t local_length = sizeof(local);
    if (::getsockname(send_fd_, reinterpret_cast<sockaddr*>(&local), &local_length) != 0) {
      ThrowErrno("getsockname");
    }
    IOCT_CHECK(local_length <= own_address_.size(), "sockaddr larger than sockaddr_storage");
    std::memcpy(own_address_.data(), &local, local_length);
    own_address_length_ = local_length;
  } catch (...) {
    CloseQuietly(receive_fd_);
    CloseQuietly(send_fd_);
    throw;
  }
}

UdpMulticastCanBus::~UdpMulticastCanBus() {
  CloseQuietly(receive_fd_);
  CloseQuietly(send_fd_);
}

bool UdpMulticastCanBus::IsOwnDatagram(const void* source_address, unsigned source_length) const {
  // Compare family, port and address (not the whole sockaddr: flow info and scope may differ). Copies
  // into aligned storage: own_address_ is a byte array.
  sockaddr_storage source{};
  sockaddr_storage own{};
  std::memcpy(&source, source_address, std::min<std::size_t>(source_length, sizeof(source)));
  std::memcpy(&own, own_address_.data(), std::min<std::size_t>(own_address_length_, sizeof(own)));
  if (source_length < sizeof(sa_family_t) || source.ss_family != own.ss_family) return false;
  if (own.ss_family == AF_INET) {
    const auto& a = reinterpret_cast<const sockaddr_in&>(source);
    const auto& b = reinterpret_cast<const sockaddr_in&>(own);
    return a.sin_port == b.sin_port && a.sin_addr.s_addr == b.sin_addr.s_addr;
  }
  const auto& a = reinterpret_cast<const sockaddr_in6&>(source);
  const auto& b = reinterpret_cast<const sockaddr_in6&>(own);
  return a.sin6_port == b.sin6_port && std::memcmp(&a.sin6_addr, &b.sin6_addr, sizeof(in6_addr)) == 0;
}

HalStatus UdpMulticastCanBus::Send(const CanFrame& frame) {
  IOCT_CHECK(frame.Valid(), "UdpMulticastCanBus::Send: invalid frame id " + std::to_string(frame.id));
  if (state_ == CanBusState::kBusOff && !frame.error) {
    return HalStatus(HalCode::kBusOff, "controller is bus-off (simulated)");
  }
  const std::size_t size = EncodeUdpCanFrame(frame, WallTimeSeconds(), send_buffer_);
  IOCT_CHECK(size > 0, "send buffer too small for one frame");
  const ssize_t sent = ::send(send_fd_, send_buffer_.data(), size, MSG_DONTWAIT);
  if (sent < 0) {
    if (errno == EAGAIN || errno == EWOULDBLOCK || errno == ENOBUFS) {
      return HalStatus::Format(HalCode::kWouldBlock, "send to %s: %s", name_.c_str(), std::strerror(errno));
    }
    return HalStatus::Format(HalCode::kIo, "send to %s: %s", name_.c_str(), std::strerror(errno));
  }
  return HalStatus::Ok();
}

HalStatus UdpMulticastCanBus::Receive(CanFrame& frame, std::chrono::microseconds timeout) {
  using std::chrono::steady_clock;
  const auto deadline = steady_clock::now() + timeout;
  while (true) {
    sockaddr_storage source{};
    socklen_t source_length = sizeof(source);
    const ssize_t size = ::recvfrom(receive_fd_, receive_buffer_.data(), receive_buffer_.size(), MSG_DONTWAIT,
                                    reinterpret_cast<sockaddr*>(&source), &source_length);
    if (size >= 0) {
      if (!options_.receive_own_messages && IsOwnDatagram(&source, source_length)) continue;
      CanFrame decoded;
      const HalStatus status = DecodeUdpCanFrame(
          std::span<const std::uint8_t>(receive_buffer_.data(), static_cast<std::size_t>(size)), decoded);
      if (!status.ok()) return status;
      decoded.timestamp = steady_clock::now();
      if (decoded.error) state_ = BusStateAfterErrorFrame(decoded, state_);
      bool pass = filters_.empty() || decoded.error;
      for (const CanFilter& filter : filters_) pass = pass || filter.Matches(decoded);
      if (!pass) continue;
      frame = decoded;
      return HalStatus::Ok();
    }
    if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) {
      return HalStatus::Format(HalCode::kIo, "recvfrom %s: %s", name_.c_str(), std::strerror(errno));
    }
    const auto remaining = deadline - steady_clock::now();
    if (remaining <= steady_clock::duration::zero()) {
      return HalStatus(HalCode::kTimeout, "no frame within the timeout");
    }
    const auto remaining_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(remaining).count();
    timespec wait{static_cast<time_t>(remaining_ns / 1'000'000'000),
                  static_cast<long>(remaining_ns % 1'000'000'000)};
    pollfd descriptor{receive_fd_, POLLIN, 0};
    const int ready = ::ppoll(&descriptor, 1, &wait, nullptr);
    if (ready < 0 && errno != EINTR) {
      return HalStatus::Format(HalCode::kIo, "ppoll %s: %s", name_.c_str(), std::strerror(errno));
    }
  }
}

HalStatus UdpMulticastCanBus::SetFilters(std::span<const CanFilter> filters) {
  filters_.assign(filters.begin(), filters.end());
  return HalStatus::Ok();
}

}  // namespace ioct::hal
