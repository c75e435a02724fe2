#pragma once
/// @file SyncProducer: the CiA 301 SYNC producer (COB-ID 0x80). The frame is built once; Send() is
/// allocation-free and non-blocking, for the controller's cyclic path.

#include <cstdint>

#include "ioct/drivers/driver_status.h"
#include "ioct/hal/can_bus.h"

namespace ioct::drivers {

class SyncProducer {
 public:
  /// `counter_overflow` 0: SYNC without data; 2..240: with a counter byte 1..overflow (CiA 301, 0x1019).
  /// Throws std::invalid_argument for 1 or above 240.
  explicit SyncProducer(hal::CanBus& bus, std::uint8_t counter_overflow = 0);
  /// Sends one SYNC. kBus when the bus refuses it.
  DriverStatus Send();
  std::uint64_t sent() const { return sent_; }

 private:
  hal::CanBus& bus_;
  hal::CanFrame frame_;
  std::uint8_t counter_overflow_;
  std::uint64_t sent_ = 0;
};

}  // namespace ioct::drivers
