#pragma once
/// @file SafetyIoPoller: the controller's I/O thread. Polls the safety I/O module over Modbus
/// (ioct::drivers::IoModule: foot pedal dead-man contact, E-stop chain, alive counter) at a fixed
/// interval and hands each sample, time-stamped on the controller's clock, to the cyclic thread through
/// the safety queue. Modbus calls block up to the port's timeout, which is why they live here and never
/// in the cyclic path. Fail-safe: a failed poll or a stale module is sent as valid = false, which the
/// cyclic thread treats as an E-stop; and since every sample carries the time it was read, a poller that
/// stops sending (a stalled thread, a Modbus call that hangs) leaves the cyclic thread a sample that ages
/// past ControllerConfig::safety_io_max_age, which it treats as lost I/O too.

#include <atomic>
#include <chrono>
#include <functional>
#include <string_view>

#include "ioct/drivers/io_module.h"
#include "ioct/firmware/controller_channels.h"
#include "ioct/firmware/log_rate_limiter.h"
#include "ioct/hal/clock.h"

namespace ioct::firmware {

/// How often the I/O thread polls the module.
inline constexpr std::chrono::milliseconds kSafetyIoPollInterval{10};
/// The shortest time between two log lines about the same signal (module health, E-stop, pedal).
inline constexpr std::chrono::milliseconds kSafetyIoLogInterval{1000};

/// Thread safety: PollOnce() and Run() on the I/O thread only.
class SafetyIoPoller {
 public:
  /// Receives one log line (without the newline), e.g. "ioct-controller: warning: safety I/O lost: ...".
  using LogSink = std::function<void(std::string_view line)>;

  /// `module` must be Open()ed or will be reconnected by Poll. `clock` must be the one the cyclic loop
  /// runs on (the samples' times are compared with its tick times). All three must outlive this.
  /// `log`: where the lines go; empty = stderr.
  SafetyIoPoller(ioct::drivers::IoModule& module, ControllerChannels& channels, hal::Clock& clock,
                 std::chrono::milliseconds interval = kSafetyIoPollInterval, LogSink log = {});
  /// Reads the module once and pushes the sample, stamped with the clock's time before the read; a full
  /// queue drops it (the cyclic thread is behind, the next sample follows). Logs the changes of the
  /// module's health, of the E-stop and of the pedal, each signal rate-limited (LogRateLimiter,
  /// kSafetyIoLogInterval): the first change at once, then at most one line per second naming the
  /// changes not logged, and a last line with the present state once a second has passed. Returns the
  /// sample.
  SafetyInputs PollOnce();
  /// Polls every `interval` (absolute deadlines on the clock) until `stop`.
  void Run(const std::atomic<bool>& stop);

 private:
  ioct::drivers::IoModule& module_;
  ControllerChannels& channels_;
  hal::Clock& clock_;
  void Log(const LogRateLimiter::Decision& decision, const char* severity, std::string_view text) const;

  std::chrono::milliseconds interval_;
  LogSink log_;
  LogRateLimiter health_log_{kSafetyIoLogInterval};
  LogRateLimiter estop_log_{kSafetyIoLogInterval};
  LogRateLimiter pedal_log_{kSafetyIoLogInterval};
  bool was_valid_ = true;
  bool was_estop_ = false;
  bool was_pedal_ = false;
};

}  // namespace ioct::firmware
