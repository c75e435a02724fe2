#include "ioct/firmware/safety_io_poller.h"

#include <cstdio>
#include <string>
#include <thread>

namespace ioct::firmware {

SafetyIoPoller::SafetyIoPoller(ioct::drivers::IoModule& module, ControllerChannels& channels,
                               std::chrono::milliseconds interval)
    : module_(module), channels_(channels), interval_(interval) {}

void SafetyIoPoller::Run(const std::atomic<bool>& stop) {
  bool was_valid = true;
  bool was_estop = false;
  bool was_pedal = false;
  auto next = std::chrono::steady_clock::now();
  while (!stop.load()) {
    ioct::drivers::IoModuleState state;
    const ioct::drivers::DriverStatus status = module_.Poll(state);
    SafetyInputs inputs;
    inputs.valid = status.ok() && state.valid;
    inputs.estop_active = state.EstopActive();
    inputs.pedal_pressed = state.dead_man_pressed;
    inputs.contact_detected = false;
    if (inputs.valid != was_valid) {
      std::fprintf(stderr, "ioct-controller: %s: safety I/O %s%s\n", inputs.valid ? "info" : "warning",
                   inputs.valid ? "answering again" : "lost: ",
                   inputs.valid ? "" : (status.ok() ? "alive counter stale" : status.ToString().c_str()));
      was_valid = inputs.valid;
    }
    if (inputs.valid && inputs.estop_active != was_estop) {
      std::fprintf(stderr, "ioct-controller: info: E-stop %s\n",
                   inputs.estop_active ? "pressed" : "released");
      was_estop = inputs.estop_active;
    }
    if (inputs.valid && inputs.pedal_pressed != was_pedal) {
      std::fprintf(stderr, "ioct-controller: info: pedal %s\n",
                   inputs.pedal_pressed ? "pressed" : "released");
      was_pedal = inputs.pedal_pressed;
    }
    (void)channels_.safety.TryPush(inputs);  // full: the cyclic thread is behind; the next sample follows
    next += interval_;
    const auto now = std::chrono::steady_clock::now();
    if (next < now) next = now;
    std::this_thread::sleep_until(next);
  }
}

}  // namespace ioct::firmware
