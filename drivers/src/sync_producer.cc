#include "ioct/drivers/sync_producer.h"

#include <stdexcept>
#include <string>

#include "ioct/drivers/canopen.h"

namespace ioct::drivers {

SyncProducer::SyncProducer(hal::CanBus& bus, std::uint8_t counter_overflow)
    : bus_(bus), frame_(MakeSyncFrame()), counter_overflow_(counter_overflow) {
  if (counter_overflow == 1 || counter_overflow > 240) {
    throw std::invalid_argument("SyncProducer: counter_overflow " + std::to_string(counter_overflow) +
                                " must be 0 (no counter) or 2..240 (CiA 301, 0x1019)");
  }
  if (counter_overflow_ != 0) {
    frame_.dlc = 1;
    frame_.data[0] = 1;
  }
}

DriverStatus SyncProducer::Send() {
  const hal::HalStatus status = bus_.Send(frame_);
  if (!status.ok()) return DriverStatus::FromHal(status, "SYNC send");
  ++sent_;
  if (counter_overflow_ != 0) {
    frame_.data[0] = frame_.data[0] >= counter_overflow_ ? 1 : static_cast<std::uint8_t>(frame_.data[0] + 1);
  }
  return DriverStatus::Ok();
}

}  // namespace ioct::drivers
