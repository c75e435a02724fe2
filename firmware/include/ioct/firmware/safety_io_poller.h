#pragma once
/// @file SafetyIoPoller: the controller's I/O thread. Polls the safety I/O module over Modbus
/// (ioct::drivers::IoModule: foot pedal dead-man contact, E-stop chain, alive counter) at a fixed
/// interval and hands each sample to the cyclic thread through the safety queue. Modbus calls block up to
/// the port's timeout, which is why they live here and never in the cyclic path. Fail-safe: a failed
/// poll or a stale module is sent as valid = false, which the cyclic thread treats as an E-stop.

#include <atomic>
#include <chrono>

#include "ioct/drivers/io_module.h"
#include "ioct/firmware/controller_channels.h"

namespace ioct::firmware {

/// Thread safety: Run() on the I/O thread only.
class SafetyIoPoller {
 public:
  /// `module` must be Open()ed or will be reconnected by Poll; it and `channels` must outlive this.
  SafetyIoPoller(ioct::drivers::IoModule& module, ControllerChannels& channels,
                 std::chrono::milliseconds interval = std::chrono::milliseconds(10));
  /// Polls until `stop`. Logs each change of the module's health once.
  void Run(const std::atomic<bool>& stop);

 private:
  ioct::drivers::IoModule& module_;
  ControllerChannels& channels_;
  std::chrono::milliseconds interval_;
};

}  // namespace ioct::firmware
