#pragma once
/// @file CanBus: the interface to one CAN bus (classic frames). Implementations: SocketCanBus
/// (hardware, Linux PF_CAN), UdpMulticastCanBus (the simulated bus, python-can's udp_multicast wire
/// format) and MockCanBus (unit tests).

#include <chrono>
#include <cstdint>
#include <span>
#include <string_view>

#include "ioct/hal/can_frame.h"
#include "ioct/hal/status.h"

namespace ioct::hal {

/// An acceptance filter: a received frame passes when (frame.id & mask) == (id & mask) and, if
/// `match_extended`, its id kind equals `extended`. Error frames always pass (they carry bus state).
struct CanFilter {
  std::uint32_t id = 0;
  std::uint32_t mask = 0;  ///< 0 accepts everything
  bool extended = false;
  bool match_extended = false;
  bool Matches(const CanFrame& frame) const;
};

/// One CAN bus. Send and Receive never allocate in steady state and never block longer than the
/// timeout given, so they may be called from the controller's cyclic path.
/// Thread safety: one thread may Send while another Receives; otherwise not thread-safe.
class CanBus {
 public:
  virtual ~CanBus() = default;

  /// Queues `frame` for transmission without blocking. Returns kWouldBlock when the transmit queue is
  /// full, kBusOff when the controller is bus-off, kUnsupported for frame kinds the bus cannot send
  /// (error frames), kIo on other errors. Precondition: frame.Valid() (checked: aborts otherwise).
  virtual HalStatus Send(const CanFrame& frame) = 0;

  /// Waits at most `timeout` (zero: poll) for the next frame that passes the filters and stores it in
  /// `frame` with its receive timestamp. Error frames are delivered (frame.error) and update State().
  /// Returns kTimeout when none arrived, kMalformed for a datagram that does not decode (it is dropped),
  /// kIo on other errors.
  virtual HalStatus Receive(CanFrame& frame, std::chrono::microseconds timeout) = 0;

  /// Replaces the acceptance filters (empty: accept everything). Not for the cyclic path.
  virtual HalStatus SetFilters(std::span<const CanFilter> filters) = 0;

  /// The fault-confinement state as last reported by the controller (or simulated).
  virtual CanBusState State() const = 0;

  /// The endpoint this bus was opened with, e.g. "udp_multicast:239.74.163.2:43113".
  virtual std::string_view Name() const = 0;
};

}  // namespace ioct::hal
