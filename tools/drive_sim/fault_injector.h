#pragma once
/// @file FaultInjector: the drive simulator's path to the bus, where frames of a node can be dropped
/// (a percentage, seeded), delayed, or suppressed (a silent node), and where a bus-off episode is
/// played: an error frame with CAN_ERR_BUSOFF to every peer, silence, then CAN_ERR_RESTARTED.

#include <array>
#include <chrono>
#include <cstdint>
#include <deque>
#include <random>
#include <utility>

#include "ioct/hal/can_bus.h"

namespace ioct::tools {

class FaultInjector {
 public:
  FaultInjector(hal::CanBus& bus, std::uint64_t seed) : bus_(bus), random_(seed) {}

  /// Sends `frame` from `node_id` now, later, or never, as configured.
  void Emit(std::uint8_t node_id, const hal::CanFrame& frame, hal::TimePoint now);
  /// Sends delayed frames that are due and ends a bus-off episode that is over.
  void Flush(hal::TimePoint now);

  /// node 0 = all nodes.
  void SetDropPercent(std::uint8_t node_id, double percent);
  void SetDelay(std::uint8_t node_id, std::chrono::milliseconds delay);
  void SetSilent(std::uint8_t node_id, bool silent);
  /// Starts a bus-off episode of `duration`.
  void BusOff(std::chrono::milliseconds duration, hal::TimePoint now);
  bool silent(std::uint8_t node_id) const { return silent_[node_id]; }
  bool bus_off() const { return bus_off_; }
  std::uint64_t dropped() const { return dropped_; }
  std::uint64_t send_failures() const { return send_failures_; }

 private:
  void Send(const hal::CanFrame& frame);

  hal::CanBus& bus_;
  std::mt19937_64 random_;
  std::array<double, 128> drop_percent_{};
  std::array<std::chrono::milliseconds, 128> delay_{};
  std::array<bool, 128> silent_{};
  std::deque<std::pair<hal::TimePoint, hal::CanFrame>> delayed_;
  bool bus_off_ = false;
  hal::TimePoint bus_off_end_{};
  std::uint64_t dropped_ = 0;
  std::uint64_t send_failures_ = 0;
};

}  // namespace ioct::tools
