#include "ioct/drivers/cia402.h"

#include <doctest/doctest.h>

#include <initializer_list>
#include <stdexcept>
#include <string>

using namespace ioct::drivers;

TEST_CASE("DecodePowerState reads every state of the CiA 402 statusword table") {
  CHECK(DecodePowerState(0x0000) == PowerState::kNotReadyToSwitchOn);
  CHECK(DecodePowerState(0x0040) == PowerState::kSwitchOnDisabled);
  CHECK(DecodePowerState(0x0021) == PowerState::kReadyToSwitchOn);
  CHECK(DecodePowerState(0x0023) == PowerState::kSwitchedOn);
  CHECK(DecodePowerState(0x0027) == PowerState::kOperationEnabled);
  CHECK(DecodePowerState(0x0007) == PowerState::kQuickStopActive);
  CHECK(DecodePowerState(0x000F) == PowerState::kFaultReactionActive);
  CHECK(DecodePowerState(0x0008) == PowerState::kFault);
  CHECK(DecodePowerState(0x0637) == PowerState::kOperationEnabled);  // with voltage, remote, target reached
  CHECK(DecodePowerState(0x004F) == PowerState::kUnknown);
}

TEST_CASE("PowerStateBits is the inverse of DecodePowerState for every state") {
  for (PowerState state :
       {PowerState::kNotReadyToSwitchOn, PowerState::kSwitchOnDisabled, PowerState::kReadyToSwitchOn,
        PowerState::kSwitchedOn, PowerState::kOperationEnabled, PowerState::kQuickStopActive,
        PowerState::kFaultReactionActive, PowerState::kFault, PowerState::kUnknown}) {
    CAPTURE(PowerStateName(state));
    CHECK(DecodePowerState(PowerStateBits(state)) == state);
  }
}

TEST_CASE("DecodeDeviceCommand decodes the CiA 402 command coding") {
  CHECK(DecodeDeviceCommand(0x0006) == DeviceCommand::kShutdown);
  CHECK(DecodeDeviceCommand(0x0007) == DeviceCommand::kSwitchOn);
  CHECK(DecodeDeviceCommand(0x000F) == DeviceCommand::kEnableOperation);
  CHECK(DecodeDeviceCommand(0x001F) == DeviceCommand::kEnableOperation);
  CHECK(DecodeDeviceCommand(0x0000) == DeviceCommand::kDisableVoltage);
  CHECK(DecodeDeviceCommand(0x000D) == DeviceCommand::kDisableVoltage);
  CHECK(DecodeDeviceCommand(0x0002) == DeviceCommand::kQuickStop);
  CHECK(DecodeDeviceCommand(0x000B) == DeviceCommand::kQuickStop);
  CHECK(DecodeDeviceCommand(0x0080) == DeviceCommand::kFaultReset);
}

TEST_CASE("NextControlword walks from switch-on-disabled to operation-enabled with 6, 7, 15") {
  std::uint16_t word = 0;
  word = NextControlword(PowerState::kSwitchOnDisabled, PowerTarget::kEnabled, false, word);
  CHECK(word == 0x0006);
  word = NextControlword(PowerState::kReadyToSwitchOn, PowerTarget::kEnabled, false, word);
  CHECK(word == 0x0007);
  word = NextControlword(PowerState::kSwitchedOn, PowerTarget::kEnabled, false, word);
  CHECK(word == 0x000F);
  CHECK(NextControlword(PowerState::kOperationEnabled, PowerTarget::kEnabled, false, word) == 0x000F);
}

TEST_CASE("NextControlword disables, switches off and quick-stops from operation-enabled") {
  CHECK(NextControlword(PowerState::kOperationEnabled, PowerTarget::kDisabled, false, 0x0F) == 0x0000);
  CHECK(NextControlword(PowerState::kOperationEnabled, PowerTarget::kSwitchedOn, false, 0x0F) == 0x0007);
  CHECK(NextControlword(PowerState::kOperationEnabled, PowerTarget::kQuickStop, false, 0x0F) == 0x0002);
  CHECK(NextControlword(PowerState::kQuickStopActive, PowerTarget::kQuickStop, false, 0x02) == 0x0002);
  CHECK(NextControlword(PowerState::kQuickStopActive, PowerTarget::kDisabled, false, 0x02) == 0x0000);
  CHECK(NextControlword(PowerState::kSwitchOnDisabled, PowerTarget::kQuickStop, false, 0x00) == 0x0000);
}

TEST_CASE("NextControlword resets a fault only on a rising edge of bit 7") {
  CHECK(NextControlword(PowerState::kFault, PowerTarget::kEnabled, false, 0x0000) == 0x0000);
  const std::uint16_t edge = NextControlword(PowerState::kFault, PowerTarget::kEnabled, true, 0x0000);
  CHECK(edge == 0x0080);
  CHECK(NextControlword(PowerState::kFault, PowerTarget::kEnabled, true, edge) ==
        0x0000);  // falls, next rises
  CHECK(NextControlword(PowerState::kFaultReactionActive, PowerTarget::kEnabled, true, 0x0F) == 0x0000);
}

TEST_CASE("NextControlword keeps mode-specific bits such as halt") {
  CHECK(NextControlword(PowerState::kOperationEnabled, PowerTarget::kEnabled, false, 0x010F) == 0x010F);
}

TEST_CASE("OperationModeName names the modes this project uses") {
  CHECK(std::string(OperationModeName(8)) == "cyclic-synchronous-position");
  CHECK(std::string(OperationModeName(1)) == "profile-position");
  CHECK(std::string(OperationModeName(-3)) == "manufacturer-specific-or-reserved");
}
