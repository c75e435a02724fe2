#include "fault_injector.h"

#include <algorithm>

namespace ioct::tools {

void FaultInjector::Send(const hal::CanFrame& frame) {
  if (!bus_.Send(frame).ok()) ++send_failures_;
}

void FaultInjector::Emit(std::uint8_t node_id, const hal::CanFrame& frame, hal::TimePoint now) {
  if (bus_off_ || silent_[node_id]) return;
  if (drop_percent_[node_id] > 0.0) {
    std::uniform_real_distribution<double> percent(0.0, 100.0);
    if (percent(random_) < drop_percent_[node_id]) {
      ++dropped_;
      return;
    }
  }
  if (delay_[node_id].count() > 0) {
    delayed_.emplace_back(now + delay_[node_id], frame);
    return;
  }
  Send(frame);
}

void FaultInjector::Flush(hal::TimePoint now) {
  while (!delayed_.empty() && delayed_.front().first <= now) {
    if (!bus_off_) Send(delayed_.front().second);
    delayed_.pop_front();
  }
  if (bus_off_ && now >= bus_off_end_) {
    bus_off_ = false;
    hal::CanFrame restarted;
    restarted.error = true;
    restarted.id = hal::can_error::kRestarted;
    restarted.dlc = 8;
    Send(restarted);
  }
}

void FaultInjector::SetDropPercent(std::uint8_t node_id, double percent) {
  percent = std::clamp(percent, 0.0, 100.0);
  if (node_id == 0) {
    drop_percent_.fill(percent);
  } else {
    drop_percent_[node_id] = percent;
  }
}

void FaultInjector::SetDelay(std::uint8_t node_id, std::chrono::milliseconds delay) {
  if (node_id == 0) {
    delay_.fill(delay);
  } else {
    delay_[node_id] = delay;
  }
}

void FaultInjector::SetSilent(std::uint8_t node_id, bool silent) {
  if (node_id == 0) {
    silent_.fill(silent);
  } else {
    silent_[node_id] = silent;
  }
}

void FaultInjector::BusOff(std::chrono::milliseconds duration, hal::TimePoint now) {
  hal::CanFrame error;
  error.error = true;
  error.id = hal::can_error::kBusOff;
  error.dlc = 8;
  Send(error);
  bus_off_ = true;
  bus_off_end_ = now + duration;
  delayed_.clear();
}

}  // namespace ioct::tools
