#pragma once
/// @file CAN endpoint strings, the one syntax every program that touches CAN accepts with `--can`:
///   socketcan:IFACE                 e.g. socketcan:can0, socketcan:vcan0
///   udp_multicast:GROUP:PORT        e.g. udp_multicast:239.74.163.2:43113,
///                                        udp_multicast:ff15:7079:7468:6f6e:6465:6d6f:6d63:6173:43113
///   udp_multicast                   python-can's defaults (IPv6 group ff15:7079:..., port 43113)
/// For IPv6 the port is the text after the last ':'; the group may also be written in brackets.

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "ioct/hal/can_bus.h"

namespace ioct::hal {

/// python-can 4.1 UdpMulticastBus defaults (can/interfaces/udp_multicast/bus.py).
inline constexpr std::string_view kUdpMulticastDefaultGroupIpv6 = "ff15:7079:7468:6f6e:6465:6d6f:6d63:6173";
inline constexpr std::string_view kUdpMulticastDefaultGroupIpv4 = "239.74.163.2";
inline constexpr std::uint16_t kUdpMulticastDefaultPort = 43113;

/// A parsed `--can` value.
struct CanEndpoint {
  enum class Kind { kSocketCan, kUdpMulticast };
  Kind kind = Kind::kUdpMulticast;
  std::string interface;  ///< kSocketCan: network interface name (1..15 characters)
  std::string group;      ///< kUdpMulticast: IPv4 (224.0.0.0/4) or IPv6 (ff00::/8) multicast group
  std::uint16_t port = kUdpMulticastDefaultPort;  ///< kUdpMulticast: UDP port 1..65535

  /// The canonical string, parseable again: "socketcan:can0", "udp_multicast:239.74.163.2:43113".
  std::string ToString() const;
};

/// Parses an endpoint string (syntax above). Throws std::invalid_argument naming the text and the
/// accepted forms when it does not parse (a non-multicast group, a port outside 1..65535, ...).
CanEndpoint ParseCanEndpoint(std::string_view text);

/// Options common to every CanBus implementation.
struct CanBusOptions {
  /// Deliver frames this process sent back to its own Receive (python-can's receive_own_messages).
  bool receive_own_messages = false;
  /// udp_multicast: IPv6 hop limit / IPv4 TTL (python-can's hop_limit; 1 keeps it on the link).
  int hop_limit = 1;
  /// Also receive error frames (SocketCAN: CAN_RAW_ERR_FILTER for all classes).
  bool receive_error_frames = true;
  /// Throws std::invalid_argument when hop_limit is outside 0..255.
  void Validate() const;
};

/// Opens the bus an endpoint names. Throws std::runtime_error saying why when it cannot be opened
/// (no PF_CAN in this kernel, no such interface, multicast join refused, ...).
std::unique_ptr<CanBus> OpenCanBus(const CanEndpoint& endpoint, const CanBusOptions& options = {});

}  // namespace ioct::hal
