#pragma once
/// @file Clock: monotonic time and sleeping until an absolute deadline, the time base of the
/// controller's fixed-period loop. Implementations: PosixClock (CLOCK_MONOTONIC, clock_nanosleep
/// TIMER_ABSTIME), SimulatedClock (stepped, deterministic) and MockClock (unit tests).

#include "ioct/hal/can_frame.h"  // TimePoint

namespace ioct::hal {

/// Thread safety: implementations say.
class Clock {
 public:
  virtual ~Clock() = default;
  /// The current monotonic time.
  virtual TimePoint Now() const = 0;
  /// Returns at or after `deadline` (at once when it has passed). Absolute deadlines do not accumulate
  /// drift in a periodic loop. Never allocates.
  virtual void SleepUntil(TimePoint deadline) = 0;
};

/// The host's CLOCK_MONOTONIC; SleepUntil is clock_nanosleep(TIMER_ABSTIME), resumed after signals.
/// Thread-safe (stateless).
class PosixClock final : public Clock {
 public:
  TimePoint Now() const override;
  void SleepUntil(TimePoint deadline) override;
};

}  // namespace ioct::hal
