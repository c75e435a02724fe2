#include "ioct/firmware/safety_io_poller.h"

#include <doctest/doctest.h>

#include <memory>

#include "ioct/hal/mock_clock.h"
#include "ioct/hal/mock_modbus_port.h"

namespace {

using namespace ioct;
using namespace ioct::firmware;
using namespace std::chrono_literals;
namespace io_map = ioct::drivers::io_map;

// The I/O module on a mock Modbus port: E-stop chain closed, dead-man pedal held.
struct PollerRig {
  hal::MockModbusPort port;
  hal::MockClock clock;
  drivers::IoModule module{port, clock};
  std::unique_ptr<ControllerChannels> channels = std::make_unique<ControllerChannels>();
  SafetyIoPoller poller{module, *channels, clock};
  PollerRig() {
    port.input_registers[io_map::kRegisterDeviceId] = io_map::kDeviceId;
    port.discrete_inputs[io_map::kInputEstopChainClosed] = 1;
    port.discrete_inputs[io_map::kInputPedalDeadMan] = 1;
  }
};

}  // namespace

TEST_CASE("SafetyIoPoller stamps each sample with the controller clock's time of the read") {
  PollerRig rig;
  const TimePoint first = rig.clock.Now();
  const SafetyInputs sample = rig.poller.PollOnce();
  CHECK(sample.valid);
  CHECK_FALSE(sample.estop_active);
  CHECK(sample.pedal_pressed);
  CHECK(sample.sample_time == first);
  rig.clock.Advance(10ms);
  rig.port.input_registers[io_map::kRegisterAliveCounter] = 1;
  (void)rig.poller.PollOnce();
  SafetyInputs queued;
  REQUIRE(rig.channels->safety.TryPop(&queued));
  CHECK(queued.sample_time == first);
  REQUIRE(rig.channels->safety.TryPop(&queued));
  CHECK(queued.sample_time == first + 10ms);
  CHECK(queued.pedal_pressed);
}

TEST_CASE("SafetyIoPoller sends a failed read as an invalid sample, stamped too") {
  PollerRig rig;
  (void)rig.poller.PollOnce();
  rig.clock.Advance(10ms);
  rig.port.FailNextCalls(1, hal::HalCode::kTimeout);
  const SafetyInputs sample = rig.poller.PollOnce();
  CHECK_FALSE(sample.valid);
  CHECK(sample.estop_active);
  CHECK(sample.sample_time == rig.clock.Now());
}

TEST_CASE("SafetyIoPoller::Run polls on absolute deadlines of the clock until stopped") {
  // A clock that jumps to each deadline and asks the poller to stop after the fifth sleep.
  struct StoppingClock final : hal::Clock {
    TimePoint now = TimePoint{} + 1s;
    std::atomic<bool>* stop = nullptr;
    int sleeps = 0;
    TimePoint Now() const override { return now; }
    void SleepUntil(TimePoint deadline) override {
      now = deadline;
      if (++sleeps == 5) stop->store(true);
    }
  };
  PollerRig rig;
  StoppingClock clock;
  std::atomic<bool> stop{false};
  clock.stop = &stop;
  SafetyIoPoller poller(rig.module, *rig.channels, clock);
  poller.Run(stop);
  CHECK(clock.sleeps == 5);
  SafetyInputs sample;
  for (int i = 0; i < 5; ++i) {
    REQUIRE(rig.channels->safety.TryPop(&sample));
    CHECK(sample.sample_time == TimePoint{} + 1s + i * kSafetyIoPollInterval);
  }
  CHECK_FALSE(rig.channels->safety.TryPop(&sample));
}
