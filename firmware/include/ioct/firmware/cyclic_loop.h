#pragma once
/// @file CyclicLoop: the controller's real-time thread body. Sleeps to absolute deadlines on a
/// ioct::hal::Clock (deadline_k = start + k * period, so sleeps never accumulate drift), runs one
/// MotionController::Tick per deadline and records compute time, wake-up latency and period jitter.
/// An overrun (a tick ending after the next deadline) is counted, and the missed deadlines are skipped
/// rather than run back to back. Its thread asks for SCHED_FIFO and mlockall with
/// ioct::hal::EnableRealtime (hal/realtime.h).

#include <atomic>
#include <chrono>
#include <cstdint>
#include <string>

#include "ioct/firmware/motion_controller.h"
#include "ioct/firmware/tick_statistics.h"
#include "ioct/hal/clock.h"

namespace ioct::firmware {

/// Thread safety: Run/RunTicks on one thread; statistics() after that thread stopped.
class CyclicLoop {
 public:
  /// `period` > 0 (checked). Clock and controller must outlive the loop.
  CyclicLoop(hal::Clock& clock, MotionController& controller, std::chrono::microseconds period);

  /// Ticks until `stop` becomes true (checked once per tick).
  void Run(const std::atomic<bool>& stop);
  /// Runs exactly `ticks` ticks (tests, benchmarks).
  void RunTicks(std::uint64_t ticks);

  const TickStatistics& statistics() const { return statistics_; }

 private:
  void Step();  // sleep to the next deadline, tick, record
  hal::Clock& clock_;
  MotionController& controller_;
  std::chrono::nanoseconds period_;
  TickStatistics statistics_;
  hal::TimePoint next_deadline_{};
  hal::TimePoint previous_start_{};
  bool started_ = false;
};

}  // namespace ioct::firmware
