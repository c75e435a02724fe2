#include "frame_decoder.h"

#include <cstdio>

#include "ioct/drivers/canopen.h"
#include "ioct/drivers/cia402.h"
#include "ioct/drivers/emcy.h"
#include "ioct/drivers/sdo_abort.h"

namespace ioct::tools {
namespace {

using namespace drivers;

std::string Printf(const char* format, auto... values) {
  char buffer[256];
  std::snprintf(buffer, sizeof(buffer), format, values...);
  return buffer;
}

std::string DescribeSdo(const hal::CanFrame& frame, bool request, int node) {
  const char* kind = request ? "SDO-request" : "SDO-response";
  if (frame.dlc < 8) return Printf("%s node %d: short frame (%d bytes)", kind, node, frame.dlc);
  const std::uint8_t byte0 = frame.data[0];
  const unsigned index = ReadU16(&frame.data[1]);
  const unsigned sub = frame.data[3];
  const std::uint32_t value = ReadU32(&frame.data[4]);
  const int specifier = byte0 >> 5;
  if (specifier == 4) {
    return Printf("%s node %d: abort 0x%04X:%02X 0x%08X %s", kind, node, index, sub, value,
                  SdoAbortText(value));
  }
  if (request) {
    switch (specifier) {
      case 1:
        if (byte0 & 0x02) {
          const int size = (byte0 & 0x01) ? 4 - ((byte0 >> 2) & 3) : 4;
          return Printf("%s node %d: write 0x%04X:%02X = 0x%X (%d bytes)", kind, node, index, sub,
                        size == 4 ? value : value & ((1u << (8 * size)) - 1), size);
        }
        return Printf("%s node %d: write 0x%04X:%02X segmented, %u bytes", kind, node, index, sub, value);
      case 2:
        return Printf("%s node %d: read 0x%04X:%02X", kind, node, index, sub);
      case 3:
        return Printf("%s node %d: upload segment (toggle %d)", kind, node, (byte0 >> 4) & 1);
      case 0:
        return Printf("%s node %d: download segment (toggle %d%s)", kind, node, (byte0 >> 4) & 1,
                      byte0 & 1 ? ", last" : "");
      default:
        return Printf("%s node %d: command 0x%02X", kind, node, byte0);
    }
  }
  switch (specifier) {
    case 2:
      if (byte0 & 0x02) {
        const int size = (byte0 & 0x01) ? 4 - ((byte0 >> 2) & 3) : 4;
        return Printf("%s node %d: 0x%04X:%02X = 0x%X (%d bytes)", kind, node, index, sub,
                      size == 4 ? value : value & ((1u << (8 * size)) - 1), size);
      }
      return Printf("%s node %d: 0x%04X:%02X segmented, %u bytes", kind, node, index, sub, value);
    case 3:
      return Printf("%s node %d: written 0x%04X:%02X", kind, node, index, sub);
    case 0:
      return Printf("%s node %d: upload segment (toggle %d%s)", kind, node, (byte0 >> 4) & 1,
                    byte0 & 1 ? ", last" : "");
    case 1:
      return Printf("%s node %d: download segment acknowledged (toggle %d)", kind, node, (byte0 >> 4) & 1);
    default:
      return Printf("%s node %d: command 0x%02X", kind, node, byte0);
  }
}

}  // namespace

std::string RawFrame(const hal::CanFrame& frame) {
  std::string text = frame.extended ? Printf("%08X", frame.id) : Printf("%03X", frame.id);
  text += Printf("  [%d]", frame.dlc);
  if (frame.remote) return text + " remote";
  for (int i = 0; i < frame.dlc; ++i) text += Printf(" %02X", frame.data[i]);
  return text;
}

std::string DescribeCanopenFrame(const hal::CanFrame& frame) {
  if (frame.error) {
    const hal::CanBusState state = hal::BusStateAfterErrorFrame(frame, hal::CanBusState::kErrorActive);
    return Printf(
        "error frame: classes 0x%03X%s", frame.id,
        frame.id & (hal::can_error::kBusOff | hal::can_error::kController | hal::can_error::kRestarted)
            ? (std::string(" -> ") + hal::CanBusStateName(state)).c_str()
            : "");
  }
  if (frame.extended) return "extended frame (not CANopen)";
  const CobIdInfo info = ClassifyCobId(frame.id);
  const int node = info.node_id;
  switch (info.function) {
    case CobFunction::kNmt:
      if (frame.dlc < 2) return "NMT: short frame";
      return Printf("NMT: %s %s", NmtCommandName(static_cast<NmtCommand>(frame.data[0])),
                    frame.data[1] == 0 ? "all nodes" : Printf("node %d", frame.data[1]).c_str());
    case CobFunction::kSync:
      return frame.dlc ? Printf("SYNC counter %d", frame.data[0]) : std::string("SYNC");
    case CobFunction::kEmcy: {
      const auto emcy = DecodeEmcy(frame);
      return Printf("EMCY node %d: 0x%04X %s (error register 0x%02X)", node, emcy->error_code,
                    EmcyCodeText(emcy->error_code), emcy->error_register);
    }
    case CobFunction::kTpdo:
      if (info.pdo_number == 1 && frame.dlc == 6) {
        const std::uint16_t statusword = ReadU16(&frame.data[0]);
        return Printf("TPDO1 node %d: statusword 0x%04X (%s) position %d", node, statusword,
                      PowerStateName(DecodePowerState(statusword)),
                      static_cast<std::int32_t>(ReadU32(&frame.data[2])));
      }
      if (info.pdo_number == 2 && frame.dlc == 4) {
        return Printf("TPDO2 node %d: following error %d", node,
                      static_cast<std::int32_t>(ReadU32(&frame.data[0])));
      }
      return Printf("TPDO%d node %d: %d bytes", info.pdo_number, node, frame.dlc);
    case CobFunction::kRpdo:
      if (info.pdo_number == 1 && frame.dlc == 6) {
        return Printf("RPDO1 node %d: controlword 0x%04X target %d", node, ReadU16(&frame.data[0]),
                      static_cast<std::int32_t>(ReadU32(&frame.data[2])));
      }
      return Printf("RPDO%d node %d: %d bytes", info.pdo_number, node, frame.dlc);
    case CobFunction::kSdoRequest:
      return DescribeSdo(frame, true, node);
    case CobFunction::kSdoResponse:
      return DescribeSdo(frame, false, node);
    case CobFunction::kHeartbeat: {
      if (frame.dlc < 1) return Printf("heartbeat node %d: empty", node);
      const auto state = NmtStateFromByte(frame.data[0]);
      return Printf("heartbeat node %d: %s", node, state ? NmtStateName(*state) : "invalid state");
    }
    case CobFunction::kOther:
      break;
  }
  return "other";
}

}  // namespace ioct::tools
