#include "ioct/firmware/safety_io_poller.h"

#include <doctest/doctest.h>

#include <memory>
#include <string>
#include <vector>

#include "ioct/hal/mock_clock.h"
#include "ioct/hal/mock_modbus_port.h"

namespace {

using namespace ioct;
using namespace ioct::firmware;
using namespace std::chrono_literals;
namespace io_map = ioct::drivers::io_map;

// The I/O module on a mock Modbus port: E-stop chain closed, dead-man pedal held. The poller's log
// lines are kept in `lines`.
struct PollerRig {
  hal::MockModbusPort port;
  hal::MockClock clock;
  drivers::IoModule module{port, clock};
  std::unique_ptr<ControllerChannels> channels = std::make_unique<ControllerChannels>();
  std::vector<std::string> lines;
  SafetyIoPoller poller{module, *channels, clock, kSafetyIoPollInterval,
                        [this](std::string_view line) { lines.emplace_back(line); }};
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

namespace {

// A module that answers every other poll for `polls` polls of 10 ms (the counter moving while it
// answers); the queue is emptied as the cyclic thread would. Returns the number of health changes.
int Flap(PollerRig& rig, int polls) {
  int changes = 0;
  bool was_valid = true;
  for (int i = 0; i < polls; ++i) {
    rig.clock.Advance(kSafetyIoPollInterval);
    ++rig.port.input_registers[io_map::kRegisterAliveCounter];
    if (i % 2 == 0) rig.port.FailNextCalls(1, hal::HalCode::kTimeout);
    const bool valid = rig.poller.PollOnce().valid;
    changes += valid != was_valid;
    was_valid = valid;
    SafetyInputs drained;
    while (rig.channels->safety.TryPop(&drained)) {
    }
  }
  return changes;
}

// The number in "(N change(s) since the previous line not logged)", 0 without one.
int NotLogged(const std::string& line) {
  const std::size_t open = line.rfind(" (");
  if (open == std::string::npos ||
      line.find("change(s) since the previous line not logged", open) == std::string::npos)
    return 0;
  return std::stoi(line.substr(open + 2));
}

}  // namespace

TEST_CASE("SafetyIoPoller logs a flapping module at most once a second and counts what it left out") {
  PollerRig rig;
  (void)rig.poller.PollOnce();  // healthy: pedal pressed, E-stop released
  rig.lines.clear();
  const int changes = Flap(rig, 300);  // 3 s, a change at every poll, ending answering
  REQUIRE(changes == 300);
  // The first loss at once (t = 0.01 s), then one line per second of flapping (t = 1.01, 2.01 s).
  REQUIRE(rig.lines.size() == 3);
  CHECK(rig.lines[0].rfind("ioct-controller: warning: safety I/O lost: ", 0) == 0);
  CHECK(NotLogged(rig.lines[0]) == 0);
  CHECK(NotLogged(rig.lines[1]) == 99);
  // Healthy for a second more: one last line with the changes held back since t = 2.01 s.
  for (int i = 0; i < 110; ++i) {
    rig.clock.Advance(kSafetyIoPollInterval);
    ++rig.port.input_registers[io_map::kRegisterAliveCounter];
    REQUIRE(rig.poller.PollOnce().valid);
  }
  REQUIRE(rig.lines.size() == 4);
  CHECK(rig.lines[3].rfind("ioct-controller: info: safety I/O answering again (", 0) == 0);
  // Every change is either a line of its own (the first three) or counted in a later one; the last
  // line is no change of its own, only the present state.
  int accounted = NotLogged(rig.lines[3]);
  for (int i = 0; i < 3; ++i) accounted += 1 + NotLogged(rig.lines[i]);
  CHECK(accounted == changes);
}

TEST_CASE("SafetyIoPoller's last line tells the present state once a flapping module has settled") {
  PollerRig rig;
  (void)rig.poller.PollOnce();
  rig.lines.clear();
  (void)Flap(rig, 51);  // 0.51 s ending on a lost poll: only the first loss was logged
  const std::size_t during = rig.lines.size();
  CHECK(during == 1);
  // The module answers from now on: after at most a second the log says so, once.
  for (int i = 0; i < 150; ++i) {
    rig.clock.Advance(kSafetyIoPollInterval);
    ++rig.port.input_registers[io_map::kRegisterAliveCounter];
    REQUIRE(rig.poller.PollOnce().valid);
  }
  REQUIRE(rig.lines.size() == during + 1);
  CHECK(rig.lines.back().rfind("ioct-controller: info: safety I/O answering again (", 0) == 0);
  CHECK(NotLogged(rig.lines.back()) > 0);
}

TEST_CASE("SafetyIoPoller logs a single loss and its recovery at once") {
  PollerRig rig;
  (void)rig.poller.PollOnce();
  rig.lines.clear();
  rig.clock.Advance(kSafetyIoPollInterval);
  rig.port.FailNextCalls(1, hal::HalCode::kTimeout);
  REQUIRE_FALSE(rig.poller.PollOnce().valid);
  REQUIRE(rig.lines.size() == 1);
  CHECK(rig.lines[0].rfind("ioct-controller: warning: safety I/O lost: ", 0) == 0);
  rig.clock.Advance(std::chrono::seconds(2));
  ++rig.port.input_registers[io_map::kRegisterAliveCounter];
  REQUIRE(rig.poller.PollOnce().valid);
  REQUIRE(rig.lines.size() == 2);
  CHECK(rig.lines[1] == "ioct-controller: info: safety I/O answering again");
}
