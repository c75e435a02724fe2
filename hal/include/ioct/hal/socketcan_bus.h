#pragma once
/// @file SocketCanBus: a CanBus on a Linux SocketCAN raw socket (PF_CAN, SOCK_RAW, CAN_RAW), for the
/// real robot. Kernel acceptance filters (CAN_RAW_FILTER), error frames (CAN_RAW_ERR_FILTER) decoded
/// into the bus state, receive timestamps from SO_TIMESTAMPNS mapped to the monotonic clock.

#include <string>

#include "ioct/hal/can_bus.h"
#include "ioct/hal/can_endpoint.h"

namespace ioct::hal {

/// True when this kernel offers PF_CAN raw sockets. When false, `reason` says why (errno text).
bool SocketCanAvailable(std::string* reason);

class SocketCanBus final : public CanBus {
 public:
  /// Opens a raw CAN socket bound to `interface` (e.g. "can0", "vcan0"). Throws std::runtime_error when
  /// PF_CAN is missing, the interface does not exist, or a socket option is refused.
  SocketCanBus(const std::string& interface, const CanBusOptions& options);
  ~SocketCanBus() override;
  SocketCanBus(const SocketCanBus&) = delete;
  SocketCanBus& operator=(const SocketCanBus&) = delete;

  HalStatus Send(const CanFrame& frame) override;
  HalStatus Receive(CanFrame& frame, std::chrono::microseconds timeout) override;
  HalStatus SetFilters(std::span<const CanFilter> filters) override;
  CanBusState State() const override { return state_; }
  std::string_view Name() const override { return name_; }

 private:
  int fd_ = -1;
  std::string name_;
  CanBusState state_ = CanBusState::kErrorActive;
};

}  // namespace ioct::hal
