#pragma once
/// @file UdpMulticastCanBus: the simulated CAN bus of DESIGN.md. Every frame is one UDP datagram to a
/// multicast group holding one msgpack map exactly as python-can 4.1 packs a can.Message
/// (can/interfaces/udp_multicast/utils.py, see udp_can_codec.h), so python-can's
/// `python3 -m can.logger -i udp_multicast -c GROUP` shows our frames and python-can programs take part.
///
/// Socket set-up follows python-can's GeneralPurposeUdpMulticastBus: SO_REUSEADDR, bind to the port on
/// any address, join the group on the default interface, hop limit / TTL 1. IPv6 and IPv4 groups both
/// work on this machine (tested on loopback + eth0, Debian 12 VM). Unlike python-can (which receives its
/// own datagrams through multicast loopback), frames this bus sent are dropped on receive unless
/// CanBusOptions::receive_own_messages: sends go out of a second socket connected to the group, and
/// datagrams whose source address equals that socket's local address are ours.
/// Frames are delivered with best effort, like python-can's bus: UDP may drop or reorder under load.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "ioct/hal/can_bus.h"
#include "ioct/hal/can_endpoint.h"

namespace ioct::hal {

class UdpMulticastCanBus final : public CanBus {
 public:
  /// Joins `group`:`port`. Throws std::invalid_argument for a group that is not multicast and
  /// std::runtime_error when a socket cannot be created, bound or joined.
  UdpMulticastCanBus(const std::string& group, std::uint16_t port, const CanBusOptions& options);
  ~UdpMulticastCanBus() override;
  UdpMulticastCanBus(const UdpMulticastCanBus&) = delete;
  UdpMulticastCanBus& operator=(const UdpMulticastCanBus&) = delete;

  HalStatus Send(const CanFrame& frame) override;
  HalStatus Receive(CanFrame& frame, std::chrono::microseconds timeout) override;
  HalStatus SetFilters(std::span<const CanFilter> filters) override;
  CanBusState State() const override { return state_; }
  std::string_view Name() const override { return name_; }

  /// Simulation only: puts this bus in `state` (e.g. kBusOff makes Send fail with kBusOff), as a real
  /// controller would after error-counter changes. Used by the drive simulator's bus-off injection.
  void SimulateState(CanBusState state) { state_ = state; }

 private:
  bool IsOwnDatagram(const void* source_address, unsigned source_length) const;

  int receive_fd_ = -1;
  int send_fd_ = -1;
  bool ipv6_ = false;
  std::array<std::uint8_t, 128> own_address_{};  // sockaddr_storage bytes of send_fd_'s local address
  unsigned own_address_length_ = 0;
  CanBusOptions options_;
  std::string name_;
  CanBusState state_ = CanBusState::kErrorActive;
  std::vector<CanFilter> filters_;
  std::array<std::uint8_t, 4096> receive_buffer_{};  // python-can's max_buffer
  std::array<char, 512> send_buffer_{};
};

}  // namespace ioct::hal
