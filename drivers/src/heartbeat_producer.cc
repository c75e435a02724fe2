#include "ioct/drivers/heartbeat_producer.h"

#include <stdexcept>
#include <string>

namespace ioct::drivers {

HeartbeatProducer::HeartbeatProducer(hal::CanBus& bus, std::uint8_t node_id, std::chrono::milliseconds period,
                                     NmtState state)
    : bus_(bus), node_id_(node_id), period_(period), frame_(MakeHeartbeatFrame(node_id, state)) {
  if (!ValidNodeId(node_id)) {
    throw std::invalid_argument("HeartbeatProducer: node id " + std::to_string(node_id) + " outside 1..127");
  }
  if (period.count() < 1 || period.count() > 65535) {
    throw std::invalid_argument("HeartbeatProducer: period " + std::to_string(period.count()) +
                                " ms outside 1..65535 (CiA 301 producer heartbeat time, UNSIGNED16 ms)");
  }
}

DriverStatus HeartbeatProducer::Poll(hal::TimePoint now) {
  if (started_ && now < next_due_) return DriverStatus::Ok();
  const hal::HalStatus status = bus_.Send(frame_);
  if (!status.ok()) return DriverStatus::FromHal(status, "heartbeat send");
  ++sent_;
  last_sent_ = now;
  next_due_ = started_ ? next_due_ + period_ : now + period_;
  if (next_due_ <= now) next_due_ = now + period_;  // late by more than a period: restart the grid
  started_ = true;
  return DriverStatus::Ok();
}

}  // namespace ioct::drivers
