#pragma once
/// @file Heartbeat helpers: a sender that says when the next heartbeat is due, and a watchdog that
/// says when the peer has been silent for too long. Clock-agnostic: the caller passes "now".

#include <chrono>
#include <cstdint>

namespace ioct::v1 {
class Heartbeat;
}

namespace ioct::proto {

using SteadyTime = std::chrono::steady_clock::time_point;

/// Produces heartbeats at a fixed period with strictly increasing counters.
class HeartbeatSender {
 public:
  explicit HeartbeatSender(std::chrono::microseconds period);
  /// True when a heartbeat is due at `now`; then fills `heartbeat` and schedules the next one.
  bool Due(SteadyTime now, ioct::v1::Heartbeat* heartbeat);
  std::chrono::microseconds period() const { return period_; }

 private:
  std::chrono::microseconds period_;
  SteadyTime next_{};
  std::uint64_t counter_ = 0;
};

/// Watches a peer's heartbeats: Expired() once no heartbeat arrived for `timeout` after the last one
/// (or after Arm()).
class HeartbeatWatchdog {
 public:
  explicit HeartbeatWatchdog(std::chrono::microseconds timeout);
  void Arm(SteadyTime now);
  void Feed(SteadyTime now);
  bool Expired(SteadyTime now) const;
  bool armed() const { return armed_; }
  std::chrono::microseconds timeout() const { return timeout_; }

 private:
  std::chrono::microseconds timeout_;
  SteadyTime last_{};
  bool armed_ = false;
};

}  // namespace ioct::proto
