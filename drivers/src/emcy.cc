#include "ioct/drivers/emcy.h"

#include "ioct/drivers/canopen.h"

namespace ioct::drivers {

std::optional<EmcyMessage> DecodeEmcy(const hal::CanFrame& frame) {
  if (frame.extended || frame.remote || frame.error) return std::nullopt;
  const CobIdInfo info = ClassifyCobId(frame.id);
  if (info.function != CobFunction::kEmcy) return std::nullopt;
  std::array<std::uint8_t, 8> bytes{};
  for (int i = 0; i < frame.dlc && i < 8; ++i) bytes[i] = frame.data[i];
  EmcyMessage message;
  message.node_id = info.node_id;
  message.error_code = ReadU16(bytes.data());
  message.error_register = bytes[2];
  for (int i = 0; i < 5; ++i) message.manufacturer[i] = bytes[3 + i];
  return message;
}

hal::CanFrame MakeEmcyFrame(const EmcyMessage& message) {
  hal::CanFrame frame;
  frame.id = cob::kEmcy + message.node_id;
  frame.dlc = 8;
  WriteU16(frame.data.data(), message.error_code);
  frame.data[2] = message.error_register;
  for (int i = 0; i < 5; ++i) frame.data[3 + i] = message.manufacturer[i];
  return frame;
}

const char* EmcyCodeText(std::uint16_t error_code) {
  switch (error_code) {
    case emcy_code::kNoError:
      return "error reset or no error";
    case emcy_code::kGeneric:
      return "generic error";
    case emcy_code::kOverCurrent:
      return "continuous over-current";
    case emcy_code::kDcLinkOverVoltage:
      return "DC link over-voltage";
    case emcy_code::kDcLinkUnderVoltage:
      return "DC link under-voltage";
    case emcy_code::kDeviceOverTemperature:
      return "excess device temperature";
    case emcy_code::kCanOverrun:
      return "CAN overrun (objects lost)";
    case emcy_code::kCanErrorPassive:
      return "CAN in error passive mode";
    case emcy_code::kLifeGuardHeartbeat:
      return "life guard error or heartbeat error";
    case emcy_code::kRecoveredBusOff:
      return "recovered from bus off";
    case emcy_code::kPdoLength:
      return "PDO not processed due to length error";
    case emcy_code::kRpdoTimeout:
      return "RPDO timeout";
    case emcy_code::kFollowingError:
      return "following error";
    case emcy_code::kSoftwarePositionLimit:
      return "software position limit";
    case emcy_code::kEncoder:
      return "incremental sensor 1 fault";
    default:
      break;
  }
  switch (error_code >> 12) {
    case 0x1:
      return "generic error";
    case 0x2:
      return "current";
    case 0x3:
      return "voltage";
    case 0x4:
      return "temperature";
    case 0x5:
      return "device hardware";
    case 0x6:
      return "device software";
    case 0x7:
      return "additional modules";
    case 0x8:
      return "monitoring";
    case 0x9:
      return "external error";
    case 0xF:
      return (error_code >> 8) == 0xFF ? "device specific" : "additional functions";
    default:
      return "unknown error code";
  }
}

}  // namespace ioct::drivers
