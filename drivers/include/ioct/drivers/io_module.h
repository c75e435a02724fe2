#pragma once
/// @file IoModule: the safety I/O module on Modbus (docs/modbus_register_map.md): the surgeon's foot
/// pedal (approval and dead-man contacts), the E-stop chain, indicator outputs and an alive counter.
/// Polled by the controller's I/O thread (Modbus calls block up to the port's timeout): never from the
/// cyclic path. Fail-safe reading: an E-stop chain that reads open, a stale alive counter or any
/// communication failure all mean "not safe to move".

#include <chrono>
#include <cstdint>

#include "ioct/drivers/driver_status.h"
#include "ioct/hal/can_frame.h"  // TimePoint
#include "ioct/hal/clock.h"
#include "ioct/hal/modbus_port.h"

namespace ioct::drivers {

/// Register map of the I/O module (0-based protocol addresses). See docs/modbus_register_map.md.
namespace io_map {
// Discrete inputs (function 0x02), read-only.
inline constexpr std::uint16_t kInputPedalApproval = 0;     ///< 1 = pedal fully pressed (approve motion)
inline constexpr std::uint16_t kInputPedalDeadMan = 1;      ///< 1 = dead-man contact held
inline constexpr std::uint16_t kInputEstopChainClosed = 2;  ///< 1 = E-stop chain closed (not pressed)
inline constexpr std::uint16_t kInputCount = 3;
// Coils (functions 0x01 / 0x05), outputs.
inline constexpr std::uint16_t kCoilLampReady = 0;   ///< green lamp: system ready
inline constexpr std::uint16_t kCoilLampMoving = 1;  ///< amber lamp: robot moving
inline constexpr std::uint16_t kCoilBuzzer = 2;
inline constexpr std::uint16_t kCoilCount = 3;
// Input registers (function 0x04), read-only.
inline constexpr std::uint16_t kRegisterAliveCounter = 0;     ///< increments every 10 ms, wraps at 65535
inline constexpr std::uint16_t kRegisterFirmwareVersion = 1;  ///< major << 8 | minor
inline constexpr std::uint16_t kRegisterDeviceId = 2;         ///< 0x10C7 for this I/O module
inline constexpr std::uint16_t kInputRegisterCount = 3;
inline constexpr std::uint16_t kDeviceId = 0x10C7;
// Holding registers (functions 0x03 / 0x06).
inline constexpr std::uint16_t kRegisterWatchdogTimeoutMs = 0;  ///< outputs drop after this silence
}  // namespace io_map

struct IoModuleState {
  bool approval_pressed = false;
  bool dead_man_pressed = false;
  bool estop_chain_closed = false;
  std::uint16_t alive_counter = 0;
  hal::TimePoint sample_time{};
  /// The last poll succeeded and the alive counter moved within the stale timeout.
  bool valid = false;
  /// Motion may continue: valid, E-stop chain closed, dead-man held.
  bool SafeToMove() const { return valid && estop_chain_closed && dead_man_pressed; }
  /// E-stop must be treated as pressed: chain open, or the module cannot be trusted.
  bool EstopActive() const { return !valid || !estop_chain_closed; }
};

struct IoModuleOptions {
  /// The alive counter must change within this time, else the module is stale. 20..10000 ms.
  std::chrono::milliseconds stale_timeout{200};
  void Validate() const;
};

/// Thread safety: not thread-safe (one I/O thread).
class IoModule {
 public:
  /// Throws std::invalid_argument for invalid options.
  IoModule(hal::ModbusPort& port, const hal::Clock& clock, IoModuleOptions options = {});
  /// Connects if needed and checks the device id register (kDevice when it is not an I/O module).
  DriverStatus Open();
  /// Reads inputs and the alive counter into `state`. On failure `state.valid` is false, the status
  /// says why, and the next Poll() reconnects.
  DriverStatus Poll(IoModuleState& state);
  /// Sets an output coil (io_map::kCoil*).
  DriverStatus SetOutput(std::uint16_t coil, bool on);
  const IoModuleState& last() const { return last_; }

 private:
  hal::ModbusPort& port_;
  const hal::Clock& clock_;
  IoModuleOptions options_;
  IoModuleState last_;
  hal::TimePoint counter_changed_{};
  bool have_counter_ = false;
};

}  // namespace ioct::drivers
