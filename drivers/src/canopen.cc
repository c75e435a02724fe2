#include "ioct/drivers/canopen.h"

namespace ioct::drivers {

CobIdInfo ClassifyCobId(std::uint32_t cob_id) {
  CobIdInfo info;
  if (cob_id > 0x7FF) return info;
  if (cob_id == cob::kNmt) {
    info.function = CobFunction::kNmt;
    return info;
  }
  if (cob_id == cob::kSync) {
    info.function = CobFunction::kSync;
    return info;
  }
  const std::uint32_t function = cob_id & 0x780;
  const std::uint8_t node = static_cast<std::uint8_t>(cob_id & 0x7F);
  if (node == 0) return info;
  info.node_id = node;
  switch (function) {
    case 0x080:
      info.function = CobFunction::kEmcy;
      break;
    case 0x180:
    case 0x280:
    case 0x380:
    case 0x480:
      info.function = CobFunction::kTpdo;
      info.pdo_number = static_cast<int>((function - 0x180) / 0x100) + 1;
      break;
    case 0x200:
    case 0x300:
    case 0x400:
    case 0x500:
      info.function = CobFunction::kRpdo;
      info.pdo_number = static_cast<int>((function - 0x200) / 0x100) + 1;
      break;
    case 0x580:
      info.function = CobFunction::kSdoResponse;
      break;
    case 0x600:
      info.function = CobFunction::kSdoRequest;
      break;
    case 0x700:
      info.function = CobFunction::kHeartbeat;
      break;
    default:
      info.node_id = 0;
      break;
  }
  return info;
}

const char* CobFunctionName(CobFunction function) {
  switch (function) {
    case CobFunction::kNmt:
      return "NMT";
    case CobFunction::kSync:
      return "SYNC";
    case CobFunction::kEmcy:
      return "EMCY";
    case CobFunction::kTpdo:
      return "TPDO";
    case CobFunction::kRpdo:
      return "RPDO";
    case CobFunction::kSdoResponse:
      return "SDO-response";
    case CobFunction::kSdoRequest:
      return "SDO-request";
    case CobFunction::kHeartbeat:
      return "heartbeat";
    case CobFunction::kOther:
      return "other";
  }
  return "other";
}

const char* NmtCommandName(NmtCommand command) {
  switch (command) {
    case NmtCommand::kStart:
      return "start";
    case NmtCommand::kStop:
      return "stop";
    case NmtCommand::kEnterPreOperational:
      return "enter-pre-operational";
    case NmtCommand::kResetNode:
      return "reset-node";
    case NmtCommand::kResetCommunication:
      return "reset-communication";
  }
  return "unknown";
}

const char* NmtStateName(NmtState state) {
  switch (state) {
    case NmtState::kBootUp:
      return "boot-up";
    case NmtState::kStopped:
      return "stopped";
    case NmtState::kOperational:
      return "operational";
    case NmtState::kPreOperational:
      return "pre-operational";
    case NmtState::kUnknown:
      return "unknown";
  }
  return "unknown";
}

std::optional<NmtState> NmtStateFromByte(std::uint8_t value) {
  // Bit 7 is the (node guarding) toggle bit; heartbeats send it as 0, but accept it.
  switch (value & 0x7F) {
    case 0x00:
      return NmtState::kBootUp;
    case 0x04:
      return NmtState::kStopped;
    case 0x05:
      return NmtState::kOperational;
    case 0x7F:
      return NmtState::kPreOperational;
    default:
      return std::nullopt;
  }
}

hal::CanFrame MakeNmtFrame(NmtCommand command, std::uint8_t node_id) {
  hal::CanFrame frame;
  frame.id = cob::kNmt;
  frame.dlc = 2;
  frame.data[0] = static_cast<std::uint8_t>(command);
  frame.data[1] = node_id;
  return frame;
}

hal::CanFrame MakeHeartbeatFrame(std::uint8_t node_id, NmtState state) {
  hal::CanFrame frame;
  frame.id = cob::kHeartbeat + node_id;
  frame.dlc = 1;
  frame.data[0] = static_cast<std::uint8_t>(state);
  return frame;
}

hal::CanFrame MakeSyncFrame(std::optional<std::uint8_t> counter) {
  hal::CanFrame frame;
  frame.id = cob::kSync;
  if (counter) {
    frame.dlc = 1;
    frame.data[0] = *counter;
  }
  return frame;
}

}  // namespace ioct::drivers
