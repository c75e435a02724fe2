#include "ioct/drivers/heartbeat_consumer.h"

#include <stdexcept>
#include <string>

namespace ioct::drivers {

HeartbeatConsumer::HeartbeatConsumer(std::chrono::microseconds timeout) : timeout_(timeout) {
  if (timeout.count() <= 0) {
    throw std::invalid_argument("HeartbeatConsumer: timeout " + std::to_string(timeout.count()) +
                                " us must be > 0");
  }
}

void HeartbeatConsumer::Arm(hal::TimePoint now) {
  armed_ = true;
  last_ = now;
}

void HeartbeatConsumer::OnHeartbeat(NmtState state, hal::TimePoint now) {
  if (state == NmtState::kBootUp && state_ != NmtState::kUnknown && state_ != NmtState::kBootUp) {
    restarted_ = true;
  }
  state_ = state;
  if (now > last_) last_ = now;
}

bool HeartbeatConsumer::Expired(hal::TimePoint now) const { return armed_ && now - last_ > timeout_; }

}  // namespace ioct::drivers
