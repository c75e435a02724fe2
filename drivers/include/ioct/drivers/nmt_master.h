#pragma once
/// @file NmtMaster: sends CiA 301 NMT module-control commands (start, stop, pre-operational, resets).

#include <cstdint>

#include "ioct/drivers/canopen.h"
#include "ioct/drivers/driver_status.h"
#include "ioct/hal/can_bus.h"

namespace ioct::drivers {

/// Thread safety: as the bus's Send.
class NmtMaster {
 public:
  explicit NmtMaster(hal::CanBus& bus) : bus_(bus) {}
  /// Sends `command` to `node_id` (0 = all nodes). kInvalidArgument for a node id above 127; kBus when
  /// the bus refuses the frame. Does not wait for the nodes (watch their heartbeats).
  DriverStatus Send(NmtCommand command, std::uint8_t node_id);

 private:
  hal::CanBus& bus_;
};

}  // namespace ioct::drivers
