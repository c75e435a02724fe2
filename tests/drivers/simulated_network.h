#pragma once
// Test fixture: simulated CiA 402 drives (tools/drive_sim's SimulatedDrive) behind a MockCanBus, and a
// Clock whose SleepUntil/Advance steps the drives on a 1 ms grid. Frames our drivers send reach the
// drives at once; the drives' answers are queued for our Receive with the simulated time as timestamp.
// Deterministic: no sockets, no threads, no wall-clock time.
#include <chrono>
#include <memory>
#include <vector>

#include "ioct/hal/clock.h"
#include "ioct/hal/mock_can_bus.h"
#include "simulated_drive.h"

namespace ioct::testing {

class SimulatedNetwork final : public hal::Clock {
 public:
  explicit SimulatedNetwork(const std::vector<std::uint8_t>& nodes,
                            tools::SimulatedDriveOptions options = {}) {
    options.heartbeat_ms = options.heartbeat_ms == 0 ? 0 : options.heartbeat_ms;
    for (std::uint8_t node : nodes) {
      options.node_id = node;
      drives_.push_back(std::make_unique<tools::SimulatedDrive>(options, [this](const hal::CanFrame& frame) {
        if (silent_) return;
        hal::CanFrame stamped = frame;
        stamped.timestamp = now_;
        bus_.Inject(stamped);
      }));
    }
    bus_.SetResponder([this](const hal::CanFrame& frame, hal::MockCanBus&) {
      for (auto& drive : drives_) drive->OnFrame(frame, now_);
    });
    for (auto& drive : drives_) drive->Boot(now_);
  }

  hal::TimePoint Now() const override { return now_; }
  /// The drives step on a fixed 1 ms grid, as ioct-drive-sim's loop does; time between grid points
  /// only moves the clock, so frames sent then reach the drives between two steps.
  void SleepUntil(hal::TimePoint deadline) override {
    while (now_ < deadline) {
      const auto since_epoch = now_.time_since_epoch();
      const hal::TimePoint next_step = hal::TimePoint{} +
                                       std::chrono::floor<std::chrono::milliseconds>(since_epoch) +
                                       std::chrono::milliseconds(1);
      if (next_step > deadline) {
        now_ = deadline;
        break;
      }
      now_ = next_step;
      for (auto& drive : drives_) drive->Step(now_);
    }
  }
  void Advance(std::chrono::nanoseconds step) { SleepUntil(now_ + step); }

  hal::MockCanBus& bus() { return bus_; }
  tools::SimulatedDrive& drive(std::size_t i) { return *drives_.at(i); }
  /// Drops everything the drives send while true (a silent network).
  void SetSilent(bool silent) { silent_ = silent; }
  /// Removes queued frames (e.g. boot-up messages) from the bus.
  void Drain() {
    hal::CanFrame frame;
    while (bus_.Receive(frame, std::chrono::microseconds(0)).ok()) {
    }
  }

 private:
  hal::MockCanBus bus_;
  hal::TimePoint now_ = hal::TimePoint{} + std::chrono::seconds(10);
  std::vector<std::unique_ptr<tools::SimulatedDrive>> drives_;
  bool silent_ = false;
};

}  // namespace ioct::testing
