#include "ioct/hal/can_endpoint.h"

#include <arpa/inet.h>

#include <algorithm>
#include <charconv>
#include <stdexcept>

#include "ioct/hal/socketcan_bus.h"
#include "ioct/hal/udp_multicast_can_bus.h"

namespace ioct::hal {
namespace {

constexpr const char* kAcceptedForms =
    "accepted: socketcan:IFACE, udp_multicast:GROUP:PORT, udp_multicast:GROUP, udp_multicast "
    "(GROUP an IPv4 224.0.0.0/4 or IPv6 ff00::/8 multicast address, PORT 1..65535)";

[[noreturn]] void Fail(std::string_view text, const std::string& why) {
  throw std::invalid_argument("ParseCanEndpoint: '" + std::string(text) + "': " + why + "; " +
                              kAcceptedForms);
}

bool IsMulticastGroup(const std::string& group) {
  in_addr v4{};
  if (inet_pton(AF_INET, group.c_str(), &v4) == 1) {
    return (ntohl(v4.s_addr) >> 28) == 0xE;
  }
  in6_addr v6{};
  if (inet_pton(AF_INET6, group.c_str(), &v6) == 1) return v6.s6_addr[0] == 0xFF;
  return false;
}

bool ParsePort(std::string_view text, std::uint16_t& port) {
  unsigned value = 0;
  const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (error != std::errc() || end != text.data() + text.size() || value < 1 || value > 65535) return false;
  port = static_cast<std::uint16_t>(value);
  return true;
}

}  // namespace

std::string CanEndpoint::ToString() const {
  if (kind == Kind::kSocketCan) return "socketcan:" + interface;
  return "udp_multicast:" + group + ":" + std::to_string(port);
}

CanEndpoint ParseCanEndpoint(std::string_view text) {
  CanEndpoint endpoint;
  constexpr std::string_view kSocketCan = "socketcan:";
  constexpr std::string_view kUdp = "udp_multicast";
  if (text.starts_with(kSocketCan)) {
    endpoint.kind = CanEndpoint::Kind::kSocketCan;
    endpoint.interface = std::string(text.substr(kSocketCan.size()));
    if (endpoint.interface.empty() || endpoint.interface.size() > 15) {
      Fail(text, "interface name must have 1..15 characters");
    }
    if (endpoint.interface.find_first_of(":/ ") != std::string::npos) {
      Fail(text, "interface name contains ':', '/' or a space");
    }
    return endpoint;
  }
  if (!text.starts_with(kUdp)) Fail(text, "unknown bus kind");
  endpoint.kind = CanEndpoint::Kind::kUdpMulticast;
  std::string_view rest = text.substr(kUdp.size());
  if (rest.empty()) {
    endpoint.group = std::string(kUdpMulticastDefaultGroupIpv6);
    return endpoint;
  }
  if (rest.front() != ':') Fail(text, "expected ':' after udp_multicast");
  rest.remove_prefix(1);
  if (rest.empty()) Fail(text, "empty group");
  if (rest.front() == '[') {  // [v6]:port or [v6]
    const auto close = rest.find(']');
    if (close == std::string_view::npos) Fail(text, "unclosed '['");
    endpoint.group = std::string(rest.substr(1, close - 1));
    std::string_view after = rest.substr(close + 1);
    if (!after.empty()) {
      if (after.front() != ':' || !ParsePort(after.substr(1), endpoint.port)) Fail(text, "bad port");
    }
  } else {
    const auto colons = std::count(rest.begin(), rest.end(), ':');
    const auto last = rest.rfind(':');
    std::string candidate = std::string(rest);
    if (colons == 1 || (colons > 1 && !IsMulticastGroup(candidate))) {
      // GROUP:PORT (IPv4 with one colon; IPv6 where the whole text is not itself an address).
      endpoint.group = std::string(rest.substr(0, last));
      if (!ParsePort(rest.substr(last + 1), endpoint.port)) Fail(text, "port must be 1..65535");
    } else {
      endpoint.group = candidate;
    }
  }
  if (!IsMulticastGroup(endpoint.group)) Fail(text, "'" + endpoint.group + "' is not a multicast group");
  return endpoint;
}

void CanBusOptions::Validate() const {
  if (hop_limit < 0 || hop_limit > 255) {
    throw std::invalid_argument("CanBusOptions::Validate: hop_limit " + std::to_string(hop_limit) +
                                " outside 0..255");
  }
}

std::unique_ptr<CanBus> OpenCanBus(const CanEndpoint& endpoint, const CanBusOptions& options) {
  options.Validate();
  if (endpoint.kind == CanEndpoint::Kind::kSocketCan) {
    return std::make_unique<SocketCanBus>(endpoint.interface, options);
  }
  return std::make_unique<UdpMulticastCanBus>(endpoint.group, endpoint.port, options);
}

}  // namespace ioct::hal
