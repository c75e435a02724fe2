#include "ioct/hal/mock_can_bus.h"

#include "ioct/proto/check.h"

namespace ioct::hal {

HalStatus MockCanBus::Send(const CanFrame& frame) {
  IOCT_CHECK(frame.Valid(), "MockCanBus::Send: invalid frame id " + std::to_string(frame.id));
  if (failing_sends_ > 0) {
    --failing_sends_;
    return HalStatus(fail_code_, "mock send failure");
  }
  if (state_ == CanBusState::kBusOff) return HalStatus(HalCode::kBusOff, "mock bus is bus-off");
  sent_.push_back(frame);
  if (responder_) responder_(frame, *this);
  return HalStatus::Ok();
}

HalStatus MockCanBus::Receive(CanFrame& frame, std::chrono::microseconds timeout) {
  while (!inbound_.empty()) {
    const CanFrame next = inbound_.front();
    inbound_.pop_front();
    if (next.error) state_ = BusStateAfterErrorFrame(next, state_);
    bool pass = filters_.empty() || next.error;
    for (const CanFilter& filter : filters_) pass = pass || filter.Matches(next);
    if (!pass) continue;
    frame = next;
    return HalStatus::Ok();
  }
  waited_ += timeout;
  return HalStatus(HalCode::kTimeout, "mock: no frame queued");
}

HalStatus MockCanBus::SetFilters(std::span<const CanFilter> filters) {
  filters_.assign(filters.begin(), filters.end());
  return HalStatus::Ok();
}

}  // namespace ioct::hal
