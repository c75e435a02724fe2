#pragma once
/// @file HeartbeatProducer: the CiA 301 heartbeat of a node the bus's other nodes consume (7.2.8.3.2.1):
/// COB-ID 0x700 + node id, one byte with the producer's NMT state, every producer heartbeat time. The
/// motion controller produces one so that the drives can supervise it (their consumer heartbeat time
/// 0x1016). The frame is built once; Poll() is allocation-free and non-blocking, for the cyclic path and
/// for the waits of blocking start-up (SdoClient::SetWaitHandler).

#include <chrono>
#include <cstdint>

#include "ioct/drivers/canopen.h"
#include "ioct/drivers/driver_status.h"
#include "ioct/hal/can_bus.h"

namespace ioct::drivers {

/// Thread safety: as the bus's Send; one thread calls Poll.
class HeartbeatProducer {
 public:
  /// `node_id` 1..127, `period` 1..65535 ms; `state` the NMT state the heartbeat reports. Throws
  /// std::invalid_argument naming the value and the accepted range.
  HeartbeatProducer(hal::CanBus& bus, std::uint8_t node_id, std::chrono::milliseconds period,
                    NmtState state = NmtState::kOperational);

  /// Sends the heartbeat when it is due at `now` (the first call sends at once), then schedules the next
  /// one `period` later on the same grid; after a stall longer than a period it sends once and restarts
  /// the grid from `now` (no burst). Returns Ok when nothing was due; kBus when the bus refused the frame
  /// (it is retried at the next call).
  DriverStatus Poll(hal::TimePoint now);

  std::uint8_t node_id() const { return node_id_; }
  std::chrono::milliseconds period() const { return period_; }
  std::uint64_t sent() const { return sent_; }
  /// When the last heartbeat went out (epoch before the first).
  hal::TimePoint last_sent() const { return last_sent_; }

 private:
  hal::CanBus& bus_;
  std::uint8_t node_id_;
  std::chrono::milliseconds period_;
  hal::CanFrame frame_;
  bool started_ = false;
  hal::TimePoint next_due_{};
  hal::TimePoint last_sent_{};
  std::uint64_t sent_ = 0;
};

}  // namespace ioct::drivers
