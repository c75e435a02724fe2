#pragma once
/// @file CiA 402 (IEC 61800-7-201) drive profile basics: the power state machine as the statusword
/// 0x6041 shows it, the controlword 0x6040 commands that move it, and modes of operation 0x6060/0x6061.
/// Pure functions, shared by the drive class and the drive simulator.

#include <cstdint>

namespace ioct::drivers {

/// CiA 402 objects used here.
namespace od {
inline constexpr std::uint16_t kDeviceType = 0x1000;
inline constexpr std::uint16_t kErrorRegister = 0x1001;
/// CiA 301 consumer heartbeat time: sub 0 = entries (u8), sub 1..n = u32 ConsumerHeartbeatEntry().
inline constexpr std::uint16_t kConsumerHeartbeatTime = 0x1016;
inline constexpr std::uint16_t kHeartbeatProducerTime = 0x1017;  ///< u16, ms
inline constexpr std::uint16_t kIdentity = 0x1018;  ///< sub 1 vendor, 2 product, 3 revision, 4 serial
/// CiA 301 RPDO1 communication parameter (RPDO n: + n - 1): sub 1 COB-ID, 2 transmission type,
/// 5 event timer (u16, ms): for an RPDO the deadline between two receptions, 0 = not monitored.
inline constexpr std::uint16_t kRpdo1Communication = 0x1400;
inline constexpr std::uint8_t kPdoEventTimerSub = 5;
/// CiA 402 abort connection option code (i16): the drive's action on a heartbeat event, bus-off, ...
inline constexpr std::uint16_t kAbortConnectionOptionCode = 0x6007;
inline constexpr std::uint16_t kErrorCode = 0x603F;
inline constexpr std::uint16_t kControlword = 0x6040;
inline constexpr std::uint16_t kStatusword = 0x6041;
inline constexpr std::uint16_t kQuickStopOptionCode = 0x605A;
inline constexpr std::uint16_t kModesOfOperation = 0x6060;           ///< i8
inline constexpr std::uint16_t kModesOfOperationDisplay = 0x6061;    ///< i8
inline constexpr std::uint16_t kPositionActualValue = 0x6064;        ///< i32, counts
inline constexpr std::uint16_t kFollowingErrorWindow = 0x6065;       ///< u32, counts
inline constexpr std::uint16_t kFollowingErrorTimeout = 0x6066;      ///< u16, ms
inline constexpr std::uint16_t kTargetPosition = 0x607A;             ///< i32, counts
inline constexpr std::uint16_t kSoftwarePositionLimit = 0x607D;      ///< sub 1 min, 2 max, i32 counts
inline constexpr std::uint16_t kProfileVelocity = 0x6081;            ///< u32, counts/s
inline constexpr std::uint16_t kProfileAcceleration = 0x6083;        ///< u32, counts/s^2
inline constexpr std::uint16_t kProfileDeceleration = 0x6084;        ///< u32, counts/s^2
inline constexpr std::uint16_t kFollowingErrorActualValue = 0x60F4;  ///< i32, counts
/// 0x1000 low word for a CiA 402 drive; 0x00020192 = servo drive (type 2) of profile 402 (0x192).
inline constexpr std::uint32_t kDeviceTypeCia402Servo = 0x00020192;
inline constexpr std::uint16_t kProfileCia402 = 0x0192;
}  // namespace od

/// Statusword 0x6041 bits.
namespace statusword {
inline constexpr std::uint16_t kReadyToSwitchOn = 1u << 0;
inline constexpr std::uint16_t kSwitchedOn = 1u << 1;
inline constexpr std::uint16_t kOperationEnabled = 1u << 2;
inline constexpr std::uint16_t kFault = 1u << 3;
inline constexpr std::uint16_t kVoltageEnabled = 1u << 4;
inline constexpr std::uint16_t kQuickStop = 1u << 5;  ///< 0 = quick stop active
inline constexpr std::uint16_t kSwitchOnDisabled = 1u << 6;
inline constexpr std::uint16_t kWarning = 1u << 7;
inline constexpr std::uint16_t kRemote = 1u << 9;
inline constexpr std::uint16_t kTargetReached = 1u << 10;
inline constexpr std::uint16_t kInternalLimitActive = 1u << 11;
/// Profile position: set-point acknowledge; CSP: target position ignored (0) / followed (1).
inline constexpr std::uint16_t kSetPointAcknowledge = 1u << 12;
/// Profile position and CSP: following error.
inline constexpr std::uint16_t kFollowingError = 1u << 13;
}  // namespace statusword

/// Controlword 0x6040 bits and the device-control commands of CiA 402 (table "command coding").
namespace controlword {
inline constexpr std::uint16_t kSwitchOn = 1u << 0;
inline constexpr std::uint16_t kEnableVoltage = 1u << 1;
inline constexpr std::uint16_t kQuickStop = 1u << 2;  ///< 0 = quick stop
inline constexpr std::uint16_t kEnableOperation = 1u << 3;
inline constexpr std::uint16_t kNewSetPoint = 1u << 4;  ///< profile position: rising edge starts a move
inline constexpr std::uint16_t kChangeSetImmediately = 1u << 5;
inline constexpr std::uint16_t kRelative = 1u << 6;
inline constexpr std::uint16_t kFaultReset = 1u << 7;  ///< rising edge resets a fault
inline constexpr std::uint16_t kHalt = 1u << 8;
inline constexpr std::uint16_t kCommandShutdown = 0x0006;
inline constexpr std::uint16_t kCommandSwitchOn = 0x0007;
inline constexpr std::uint16_t kCommandDisableVoltage = 0x0000;
inline constexpr std::uint16_t kCommandQuickStop = 0x0002;
inline constexpr std::uint16_t kCommandDisableOperation = 0x0007;
inline constexpr std::uint16_t kCommandEnableOperation = 0x000F;
inline constexpr std::uint16_t kCommandFaultReset = 0x0080;
}  // namespace controlword

/// The power states of the CiA 402 state machine.
enum class PowerState : std::uint8_t {
  kNotReadyToSwitchOn,
  kSwitchOnDisabled,
  kReadyToSwitchOn,
  kSwitchedOn,
  kOperationEnabled,
  kQuickStopActive,
  kFaultReactionActive,
  kFault,
  kUnknown,  ///< statusword pattern outside the table, or nothing received yet
};

/// "not-ready-to-switch-on", "switch-on-disabled", ..., "fault", "unknown".
const char* PowerStateName(PowerState state);

/// Decodes the state from statusword bits 0-3, 5, 6 (CiA 402 statusword table).
PowerState DecodePowerState(std::uint16_t statusword);

/// The statusword bits 0-6 a drive shows in `state` (voltage-enabled set except in not-ready and
/// switch-on-disabled). The inverse of DecodePowerState for every state but kUnknown.
std::uint16_t PowerStateBits(PowerState state);

/// Decodes the device-control command in a controlword (bits 0-3, 7), as a drive does. Switch on and
/// disable operation share one coding (0x07); enable operation (0x0F) received in ready-to-switch-on means
/// transitions 3 + 4 to a drive that supports it.
enum class DeviceCommand : std::uint8_t {
  kShutdown,
  kSwitchOn,
  kDisableVoltage,
  kQuickStop,
  kDisableOperation,
  kEnableOperation,
  kFaultReset,  ///< bit 7 set (acted on at its rising edge)
};
DeviceCommand DecodeDeviceCommand(std::uint16_t controlword);

/// Where the master wants the drive's power state to go.
enum class PowerTarget : std::uint8_t {
  kDisabled,    ///< switch on disabled (power stage off)
  kSwitchedOn,  ///< switched on (power stage on, no motion)
  kEnabled,     ///< operation enabled
  kQuickStop,   ///< quick stop active (stop on the quick-stop ramp, then hold or disable per 0x605A)
};

/// The controlword for one step from `current` towards `target` (CiA 402 transitions 2, 3, 4, 5, 6, 7,
/// 8, 9, 10, 11, 12, 16). In kFault it returns the fault-reset command with bit 7 set only when
/// `fault_reset` and bit 7 was clear in `previous` (a rising edge), else with bit 7 clear.
/// Bits 4-6 and 8-15 (mode-specific: new set-point, halt) are copied from `previous`.
std::uint16_t NextControlword(PowerState current, PowerTarget target, bool fault_reset,
                              std::uint16_t previous);

/// Abort connection option code 0x6007 (CiA 402, INTEGER16): what the drive does when its connection to
/// the master is lost (a heartbeat event of 0x1016, bus-off, ...) while operation enabled. 4..32767 are
/// reserved; negative values are manufacturer-specific.
enum class AbortConnectionOption : std::int16_t {
  kNoAction = 0,
  kFaultSignal = 1,     ///< fault reaction, then Fault (latched in the drive until a fault reset)
  kDisableVoltage = 2,  ///< disable voltage command: power stage off at once
  kQuickStop = 3,       ///< quick stop command: stop on the quick-stop ramp (then per 0x605A)
};
/// "no-action", "fault-signal", "disable-voltage", "quick-stop", or "manufacturer-specific" / "reserved".
const char* AbortConnectionOptionName(std::int16_t code);

/// Modes of operation 0x6060 / display 0x6061 (i8).
enum class OperationMode : std::int8_t {
  kNone = 0,
  kProfilePosition = 1,
  kProfileVelocity = 3,
  kHoming = 6,
  kCyclicSynchronousPosition = 8,
};
const char* OperationModeName(std::int8_t mode);

}  // namespace ioct::drivers
