#pragma once
/// @file MockClock: a Clock for unit tests that records every SleepUntil deadline and advances to it,
/// and whose time tests set directly. Not thread-safe.

#include <chrono>
#include <vector>

#include "ioct/hal/clock.h"

namespace ioct::hal {

class MockClock final : public Clock {
 public:
  explicit MockClock(TimePoint start = TimePoint{} + std::chrono::seconds(1)) : now_(start) {}
  TimePoint Now() const override { return now_; }
  void SleepUntil(TimePoint deadline) override {
    deadlines_.push_back(deadline);
    if (deadline > now_) now_ = deadline;
  }
  void Set(TimePoint now) { now_ = now; }
  void Advance(std::chrono::nanoseconds step) { now_ += step; }
  const std::vector<TimePoint>& deadlines() const { return deadlines_; }

 private:
  TimePoint now_;
  std::vector<TimePoint> deadlines_;
};

}  // namespace ioct::hal
