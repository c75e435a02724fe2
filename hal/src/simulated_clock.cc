#include "ioct/hal/simulated_clock.h"

#include <string>

#include "ioct/proto/check.h"

namespace ioct::hal {

SimulatedClock::SimulatedClock(TimePoint start)
    : now_ns_(std::chrono::duration_cast<std::chrono::nanoseconds>(start.time_since_epoch()).count()) {}

TimePoint SimulatedClock::Now() const {
  return TimePoint(std::chrono::duration_cast<TimePoint::duration>(std::chrono::nanoseconds(now_ns_.load())));
}

void SimulatedClock::SleepUntil(TimePoint deadline) {
  const std::int64_t target =
      std::chrono::duration_cast<std::chrono::nanoseconds>(deadline.time_since_epoch()).count();
  std::int64_t current = now_ns_.load();
  while (target > current && !now_ns_.compare_exchange_weak(current, target)) {
  }
}

void SimulatedClock::Advance(std::chrono::nanoseconds step) {
  IOCT_CHECK(step.count() >= 0,
             "SimulatedClock::Advance: negative step " + std::to_string(step.count()) + " ns");
  now_ns_.fetch_add(step.count());
}

}  // namespace ioct::hal
