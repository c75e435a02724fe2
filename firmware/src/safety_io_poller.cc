#include "ioct/firmware/safety_io_poller.h"

#include <cstdio>
#include <string>
#include <utility>

namespace ioct::firmware {

SafetyIoPoller::SafetyIoPoller(ioct::drivers::IoModule& module, ControllerChannels& channels,
                               hal::Clock& clock, std::chrono::milliseconds interval, LogSink log)
    : module_(module), channels_(channels), clock_(clock), interval_(interval), log_(std::move(log)) {}

void SafetyIoPoller::Log(const LogRateLimiter::Decision& decision, const char* severity,
                         std::string_view text) const {
  if (!decision.log) return;
  std::string line = std::string("ioct-controller: ") + severity + ": " + std::string(text);
  if (decision.not_logged > 0) {
    line += " (" + std::to_string(decision.not_logged) + " change(s) since the previous line not logged)";
  }
  if (log_) {
    log_(line);
  } else {
    std::fprintf(stderr, "%s\n", line.c_str());
  }
}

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
  const TimePoint now = inputs.sample_time;
  const LogRateLimiter::Decision health = health_log_.Update(now, inputs.valid != was_valid_);
  was_valid_ = inputs.valid;
  if (health.log) {
    Log(health, inputs.valid ? "info" : "warning",
        inputs.valid
            ? std::string("safety I/O answering again")
            : "safety I/O lost: " + (status.ok() ? std::string("alive counter stale") : status.ToString()));
  }
  // E-stop and pedal as the module reports them; while it does not answer they keep their last state.
  if (inputs.valid) {
    Log(estop_log_.Update(now, inputs.estop_active != was_estop_), "info",
        inputs.estop_active ? "E-stop pressed" : "E-stop released");
    was_estop_ = inputs.estop_active;
    Log(pedal_log_.Update(now, inputs.pedal_pressed != was_pedal_), "info",
        inputs.pedal_pressed ? "pedal pressed" : "pedal released");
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
