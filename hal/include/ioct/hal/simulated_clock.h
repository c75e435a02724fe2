#pragma once
/// @file SimulatedClock: a stepped clock for deterministic simulation and tests. Time moves only when
/// told: Advance(), or SleepUntil() which jumps straight to the deadline (a loop "sleeping" on it runs
/// as fast as the CPU allows, tick for tick like the real one). Thread-safe (atomic).

#include <atomic>
#include <chrono>

#include "ioct/hal/clock.h"

namespace ioct::hal {

class SimulatedClock final : public Clock {
 public:
  /// Starts at `start` (default: the epoch of steady_clock plus one second, so "zero" is never valid).
  explicit SimulatedClock(TimePoint start = TimePoint{} + std::chrono::seconds(1));
  TimePoint Now() const override;
  /// Moves time forward to `deadline` if it is later than now; never backward.
  void SleepUntil(TimePoint deadline) override;
  /// Moves time forward by `step`. Precondition: step >= 0 (checked).
  void Advance(std::chrono::nanoseconds step);

 private:
  std::atomic<std::int64_t> now_ns_;
};

}  // namespace ioct::hal
