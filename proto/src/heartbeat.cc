#include "ioct/proto/heartbeat.h"

#include "ioct/v1/motion.pb.h"

namespace ioct::proto {

HeartbeatSender::HeartbeatSender(std::chrono::microseconds period) : period_(period) {}

bool HeartbeatSender::Due(SteadyTime now, ioct::v1::Heartbeat* heartbeat) {
  if (counter_ != 0 && now < next_) return false;
  ++counter_;
  heartbeat->set_counter(counter_);
  heartbeat->set_sender_time_ns(
      std::chrono::duration_cast<std::chrono::nanoseconds>(now.time_since_epoch()).count());
  // Schedule from the previous due time so the rate does not drift; catch up without bursts.
  next_ = (counter_ == 1 || now - next_ > period_) ? now + period_ : next_ + period_;
  return true;
}

HeartbeatWatchdog::HeartbeatWatchdog(std::chrono::microseconds timeout) : timeout_(timeout) {}

void HeartbeatWatchdog::Arm(SteadyTime now) {
  armed_ = true;
  last_ = now;
}

void HeartbeatWatchdog::Feed(SteadyTime now) {
  armed_ = true;
  last_ = now;
}

bool HeartbeatWatchdog::Expired(SteadyTime now) const { return armed_ && now - last_ > timeout_; }

}  // namespace ioct::proto
