#include "ioct/drivers/cia402.h"

namespace ioct::drivers {

const char* PowerStateName(PowerState state) {
  switch (state) {
    case PowerState::kNotReadyToSwitchOn:
      return "not-ready-to-switch-on";
    case PowerState::kSwitchOnDisabled:
      return "switch-on-disabled";
    case PowerState::kReadyToSwitchOn:
      return "ready-to-switch-on";
    case PowerState::kSwitchedOn:
      return "switched-on";
    case PowerState::kOperationEnabled:
      return "operation-enabled";
    case PowerState::kQuickStopActive:
      return "quick-stop-active";
    case PowerState::kFaultReactionActive:
      return "fault-reaction-active";
    case PowerState::kFault:
      return "fault";
    case PowerState::kUnknown:
      return "unknown";
  }
  return "unknown";
}

PowerState DecodePowerState(std::uint16_t statusword) {
  // CiA 402 statusword state coding: bits 6 (SOD), 5 (QS), 3 (F), 2 (OE), 1 (SO), 0 (RTSO).
  const std::uint16_t with_qs = statusword & 0x6F;
  const std::uint16_t without_qs = statusword & 0x4F;
  if (without_qs == 0x00) return PowerState::kNotReadyToSwitchOn;
  if (without_qs == 0x40) return PowerState::kSwitchOnDisabled;
  if (with_qs == 0x21) return PowerState::kReadyToSwitchOn;
  if (with_qs == 0x23) return PowerState::kSwitchedOn;
  if (with_qs == 0x27) return PowerState::kOperationEnabled;
  if (with_qs == 0x07) return PowerState::kQuickStopActive;
  if (without_qs == 0x0F) return PowerState::kFaultReactionActive;
  if (without_qs == 0x08) return PowerState::kFault;
  return PowerState::kUnknown;
}

std::uint16_t PowerStateBits(PowerState state) {
  using namespace statusword;
  switch (state) {
    case PowerState::kNotReadyToSwitchOn:
      return 0;
    case PowerState::kSwitchOnDisabled:
      return kSwitchOnDisabled;
    case PowerState::kReadyToSwitchOn:
      return kReadyToSwitchOn | kQuickStop | kVoltageEnabled;
    case PowerState::kSwitchedOn:
      return kReadyToSwitchOn | kSwitchedOn | kQuickStop | kVoltageEnabled;
    case PowerState::kOperationEnabled:
      return kReadyToSwitchOn | kSwitchedOn | kOperationEnabled | kQuickStop | kVoltageEnabled;
    case PowerState::kQuickStopActive:
      return kReadyToSwitchOn | kSwitchedOn | kOperationEnabled | kVoltageEnabled;
    case PowerState::kFaultReactionActive:
      return kReadyToSwitchOn | kSwitchedOn | kOperationEnabled | kFault | kVoltageEnabled;
    case PowerState::kFault:
      return kFault | kVoltageEnabled;
    case PowerState::kUnknown:
      return 0x0F | kSwitchOnDisabled;  // no state has SOD with bits 0-3 set
  }
  return 0;
}

DeviceCommand DecodeDeviceCommand(std::uint16_t controlword) {
  // CiA 402 command coding (bits 7, 3, 2, 1, 0); bit 7 wins.
  if (controlword & controlword::kFaultReset) return DeviceCommand::kFaultReset;
  const std::uint16_t low = controlword & 0x0F;
  if ((low & 0x02) == 0) return DeviceCommand::kDisableVoltage;  // x x 0 x
  if ((low & 0x06) == 0x02) return DeviceCommand::kQuickStop;    // x 0 1 x
  if ((low & 0x07) == 0x06) return DeviceCommand::kShutdown;     // x 1 1 0
  if (low == 0x07) return DeviceCommand::kSwitchOn;              // 0 1 1 1 (= disable operation)
  return DeviceCommand::kEnableOperation;                        // 1 1 1 1
}

std::uint16_t NextControlword(PowerState current, PowerTarget target, bool fault_reset,
                              std::uint16_t previous) {
  using namespace controlword;
  const std::uint16_t mode_bits = previous & static_cast<std::uint16_t>(~0x008F);
  std::uint16_t command = kCommandDisableVoltage;
  switch (current) {
    case PowerState::kFault: {
      const bool edge = fault_reset && (previous & kFaultReset) == 0;
      return static_cast<std::uint16_t>(mode_bits | (edge ? kCommandFaultReset : 0));
    }
    case PowerState::kFaultReactionActive:
    case PowerState::kNotReadyToSwitchOn:
    case PowerState::kUnknown:
      command = kCommandDisableVoltage;  // wait; the drive moves on by itself
      break;
    case PowerState::kSwitchOnDisabled:
      command = target == PowerTarget::kDisabled || target == PowerTarget::kQuickStop
                    ? kCommandDisableVoltage
                    : kCommandShutdown;  // 2
      break;
    case PowerState::kReadyToSwitchOn:
      if (target == PowerTarget::kDisabled || target == PowerTarget::kQuickStop) {
        command = kCommandDisableVoltage;  // 7
      } else {
        command = kCommandSwitchOn;  // 3
      }
      break;
    case PowerState::kSwitchedOn:
      if (target == PowerTarget::kEnabled) {
        command = kCommandEnableOperation;  // 4
      } else if (target == PowerTarget::kSwitchedOn) {
        command = kCommandSwitchOn;  // stay
      } else {
        command = kCommandDisableVoltage;  // 10 (quick stop from switched on also disables: 12 n/a)
      }
      break;
    case PowerState::kOperationEnabled:
      if (target == PowerTarget::kEnabled) {
        command = kCommandEnableOperation;  // stay
      } else if (target == PowerTarget::kSwitchedOn) {
        command = kCommandDisableOperation;  // 5
      } else if (target == PowerTarget::kQuickStop) {
        command = kCommandQuickStop;  // 11
      } else {
        command = kCommandDisableVoltage;  // 9
      }
      break;
    case PowerState::kQuickStopActive:
      if (target == PowerTarget::kQuickStop) {
        command = kCommandQuickStop;  // stay
      } else if (target == PowerTarget::kEnabled) {
        command = kCommandEnableOperation;  // 16 (if the quick-stop option code allows it)
      } else {
        command = kCommandDisableVoltage;  // 12
      }
      break;
  }
  return static_cast<std::uint16_t>(mode_bits | command);
}

const char* OperationModeName(std::int8_t mode) {
  switch (mode) {
    case 0:
      return "none";
    case 1:
      return "profile-position";
    case 3:
      return "profile-velocity";
    case 4:
      return "profile-torque";
    case 6:
      return "homing";
    case 7:
      return "interpolated-position";
    case 8:
      return "cyclic-synchronous-position";
    case 9:
      return "cyclic-synchronous-velocity";
    case 10:
      return "cyclic-synchronous-torque";
    default:
      return "manufacturer-specific-or-reserved";
  }
}

const char* AbortConnectionOptionName(std::int16_t code) {
  switch (code) {
    case 0:
      return "no-action";
    case 1:
      return "fault-signal";
    case 2:
      return "disable-voltage";
    case 3:
      return "quick-stop";
    default:
      return code < 0 ? "manufacturer-specific" : "reserved";
  }
}

}  // namespace ioct::drivers
