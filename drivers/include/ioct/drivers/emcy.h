#pragma once
/// @file CiA 301 emergency (EMCY) messages (7.2.7): COB-ID 0x80 + node, 8 bytes: error code (u16),
/// error register 0x1001 (u8), 5 manufacturer bytes. Error codes per CiA 301 table 21 and CiA 402.

#include <array>
#include <cstdint>
#include <optional>

#include "ioct/hal/can_frame.h"

namespace ioct::drivers {

struct EmcyMessage {
  std::uint8_t node_id = 0;
  std::uint16_t error_code = 0;  ///< 0x0000 = error reset / no error
  std::uint8_t error_register = 0;
  std::array<std::uint8_t, 5> manufacturer{};
  bool IsReset() const { return error_code == 0; }
};

/// Error codes this project raises and recognises specifically (CiA 301 table 21, CiA 402 part 2).
namespace emcy_code {
inline constexpr std::uint16_t kNoError = 0x0000;
inline constexpr std::uint16_t kGeneric = 0x1000;
inline constexpr std::uint16_t kOverCurrent = 0x2310;
inline constexpr std::uint16_t kDcLinkOverVoltage = 0x3210;
inline constexpr std::uint16_t kDcLinkUnderVoltage = 0x3220;
inline constexpr std::uint16_t kDeviceOverTemperature = 0x4210;
inline constexpr std::uint16_t kCanOverrun = 0x8110;
inline constexpr std::uint16_t kCanErrorPassive = 0x8120;
inline constexpr std::uint16_t kLifeGuardHeartbeat = 0x8130;
inline constexpr std::uint16_t kRecoveredBusOff = 0x8140;
inline constexpr std::uint16_t kPdoLength = 0x8210;
inline constexpr std::uint16_t kRpdoTimeout = 0x8250;  ///< CiA 301: an RPDO's event timer (deadline) expired
inline constexpr std::uint16_t kFollowingError = 0x8611;         ///< CiA 402: position following error
inline constexpr std::uint16_t kSoftwarePositionLimit = 0x8612;  ///< CiA 402 (manufacturer use common)
inline constexpr std::uint16_t kEncoder = 0x7305;                ///< incremental sensor 1 fault
}  // namespace emcy_code

/// Error register 0x1001 bits (CiA 301 7.5.2.2); an EMCY carries the register as its byte 2. Bit 0 is
/// set whenever any error is present.
namespace error_register {
inline constexpr std::uint8_t kGeneric = 0x01;
inline constexpr std::uint8_t kCurrent = 0x02;
inline constexpr std::uint8_t kVoltage = 0x04;
inline constexpr std::uint8_t kTemperature = 0x08;
inline constexpr std::uint8_t kCommunication = 0x10;  ///< overrun, error state, heartbeat / life guard
inline constexpr std::uint8_t kDeviceProfile = 0x20;
inline constexpr std::uint8_t kManufacturer = 0x80;
}  // namespace error_register

/// Decodes an EMCY frame (COB-ID 0x81..0xFF, 8 data bytes; shorter frames are zero-padded as some drives
/// send them). nullopt for any other frame.
std::optional<EmcyMessage> DecodeEmcy(const hal::CanFrame& frame);
/// The frame a node sends for `message`.
hal::CanFrame MakeEmcyFrame(const EmcyMessage& message);
/// Text for an error code: the specific name when known ("following error"), else the CiA 301 class
/// ("current", "voltage", "temperature", "device hardware", "device software", "additional modules",
/// "monitoring", "external error", "additional functions", "device specific").
const char* EmcyCodeText(std::uint16_t error_code);

}  // namespace ioct::drivers
