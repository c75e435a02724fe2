#pragma once
/// @file HeartbeatConsumer: watches one node's CiA 301 heartbeat (7.2.8.3.2.2): the node is lost when
/// no heartbeat arrived within the consumer time after the last one (or after Arm()). A boot-up message
/// after the first heartbeat means the node restarted. No heap, no blocking: safe in the cyclic path.

#include <chrono>
#include <cstdint>

#include "ioct/drivers/canopen.h"
#include "ioct/hal/can_frame.h"

namespace ioct::drivers {

class HeartbeatConsumer {
 public:
  /// Throws std::invalid_argument when `timeout` is not positive.
  explicit HeartbeatConsumer(std::chrono::microseconds timeout);
  /// Starts supervision at `now`: the first heartbeat must come within the timeout.
  void Arm(hal::TimePoint now);
  /// Records a heartbeat (or boot-up) carrying `state`, received at `now`.
  void OnHeartbeat(NmtState state, hal::TimePoint now);
  /// True when armed and nothing arrived for longer than the timeout.
  bool Expired(hal::TimePoint now) const;
  /// The state of the last heartbeat (kUnknown before the first).
  NmtState state() const { return state_; }
  /// True once a boot-up (state 0) arrived after another heartbeat: the node reset itself.
  bool restarted() const { return restarted_; }
  void ClearRestarted() { restarted_ = false; }
  bool armed() const { return armed_; }
  std::chrono::microseconds timeout() const { return timeout_; }

 private:
  std::chrono::microseconds timeout_;
  hal::TimePoint last_{};
  NmtState state_ = NmtState::kUnknown;
  bool armed_ = false;
  bool restarted_ = false;
};

}  // namespace ioct::drivers
