#pragma once
/// @file MockCanBus: an in-memory CanBus for unit tests. Tests queue frames for Receive (Inject), read
/// what was sent (sent()), script a device's answers (SetResponder), force Send failures and the bus
/// state. Receive never waits: with an empty queue it returns kTimeout at once (the timeout is recorded).
/// Not thread-safe.

#include <chrono>
#include <deque>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "ioct/hal/can_bus.h"

namespace ioct::hal {

class MockCanBus final : public CanBus {
 public:
  /// Called for every frame sent successfully; may Inject() replies.
  using Responder = std::function<void(const CanFrame& sent, MockCanBus& bus)>;

  HalStatus Send(const CanFrame& frame) override;
  HalStatus Receive(CanFrame& frame, std::chrono::microseconds timeout) override;
  HalStatus SetFilters(std::span<const CanFilter> filters) override;
  CanBusState State() const override { return state_; }
  std::string_view Name() const override { return "mock"; }

  /// Queues `frame` to be returned by a later Receive.
  void Inject(const CanFrame& frame) { inbound_.push_back(frame); }
  /// Every frame sent so far, oldest first.
  const std::vector<CanFrame>& sent() const { return sent_; }
  void ClearSent() { sent_.clear(); }
  std::size_t pending() const { return inbound_.size(); }
  void SetResponder(Responder responder) { responder_ = std::move(responder); }
  /// The next `count` Sends fail with `code` (frames are not recorded).
  void FailNextSends(int count, HalCode code = HalCode::kWouldBlock) {
    failing_sends_ = count;
    fail_code_ = code;
  }
  void SetState(CanBusState state) { state_ = state; }
  const std::vector<CanFilter>& filters() const { return filters_; }
  /// Sum of the timeouts Receive was asked to wait (simulated waiting time).
  std::chrono::microseconds waited() const { return waited_; }

 private:
  std::deque<CanFrame> inbound_;
  std::vector<CanFrame> sent_;
  std::vector<CanFilter> filters_;
  Responder responder_;
  int failing_sends_ = 0;
  HalCode fail_code_ = HalCode::kWouldBlock;
  CanBusState state_ = CanBusState::kErrorActive;
  std::chrono::microseconds waited_{0};
};

}  // namespace ioct::hal
