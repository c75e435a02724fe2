#include "ioct/firmware/safety_io_poller.h"

#include <cstdio>
#include <string>

namespace ioct::firmware {

SafetyIoPoller::SafetyIoPoller(ioct::drivers::IoModule& module, ControllerChannels& channels,
                               hal::Clock& clock, std::chrono::milliseconds interval)
    : module_(module), channels_(channels), clock_(clock), interval_(interval) {}

SafetyInputs SafetyIoPoller::PollOnce() {
  SafetyInputs inputs;
  // Before the request: the inputs the module returns are at least this recent, never older.
  inputs.sample_time = clock_.Now();
  ioct::drivers::IoModuleState state;
  const ioct::drivers::DriverStatus status = module_.Poll(state);
  inputs.valid = status.ok() && state.valid;
  inputs.estop_active = state.EstopActive();
  inputs.pedal_pressed = state.dead_man_pressed;
  inputs.contact_detected = false;
  if (inputs.valid != was_valid_) {
    std::fprintf(stderr, "ioct-controller: %s: safety I/O %s%s\n", inputs.valid ? "info" : "warning",
                 inputs.valid ? "answering again" : "lost: ",
                 inputs.valid ? "" : (status.ok() ? "alive counter stale" : status.ToString().c_str()));
    was_valid_ = inputs.valid;
  }
  if (inputs.valid && inputs.estop_active != was_estop_) {
    std::fprintf(stderr, "ioct-controller: info: E-stop %s\n", inputs.estop_active ? "pressed" : "released");
    was_estop_ = inputs.estop_active;
  }
  if (inputs.valid && inputs.pedal_pressed != was_pedal_) {
    std::fprintf(stderr, "ioct-controller: info: pedal %s\n", inputs.pedal_pressed ? "pressed" : "released");
    was_pedal_ = inputs.pedal_pressed;
  }
  (void)channels_.safety.TryPush(inputs);  // full: the cyclic thread is behind; the next sample follows
  return inputs;
}

void SafetyIoPoller::Run(const std::atomic<bool>& stop) {
  TimePoint next = clock_.Now();
  while (!stop.load()) {
    (void)PollOnce();
    next += interval_;
    const TimePoint now = clock_.Now();
    if (next < now) next = now;  // behind (a slow poll): the next one at once, not a burst
    clock_.SleepUntil(next);
  }
}

}  // namespace ioct::firmware
