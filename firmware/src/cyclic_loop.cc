#include "ioct/firmware/cyclic_loop.h"

#include <string>

#include "ioct/proto/check.h"

namespace ioct::firmware {
CyclicLoop::CyclicLoop(hal::Clock& clock, MotionController& controller, std::chrono::microseconds period)
    : clock_(clock), controller_(controller), period_(period) {
  IOCT_CHECK(period.count() > 0, "period_us = " + std::to_string(period.count()));
}

void CyclicLoop::Step() {
  if (!started_) {
    next_deadline_ = clock_.Now() + period_;
    started_ = true;
  }
  clock_.SleepUntil(next_deadline_);
  const hal::TimePoint start = clock_.Now();
  statistics_.wakeup_latency.Record(start - next_deadline_);
  if (previous_start_ != hal::TimePoint{}) {
    const std::chrono::nanoseconds interval = start - previous_start_;
    statistics_.period_jitter.Record(interval > period_ ? interval - period_ : period_ - interval);
  }
  previous_start_ = start;
  controller_.Tick(start);
  const hal::TimePoint end = clock_.Now();
  statistics_.compute.Record(end - start);
  next_deadline_ += period_;
  if (end > next_deadline_) {
    ++statistics_.overruns;
    // Skip the deadlines already missed: the next tick starts on the grid, not in a burst.
    const auto missed = (end - next_deadline_) / period_ + 1;
    next_deadline_ += missed * period_;
  }
}

void CyclicLoop::Run(const std::atomic<bool>& stop) {
  while (!stop.load(std::memory_order_relaxed)) Step();
}

void CyclicLoop::RunTicks(std::uint64_t ticks) {
  for (std::uint64_t i = 0; i < ticks; ++i) Step();
}

}  // namespace ioct::firmware
