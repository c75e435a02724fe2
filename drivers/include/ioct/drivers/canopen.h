#pragma once
/// @file CANopen CiA 301 basics: the predefined connection set (COB-IDs per function and node id),
/// NMT commands and states, and object addresses. Pure constants and functions.

#include <cstdint>
#include <optional>

#include "ioct/hal/can_frame.h"

namespace ioct::drivers {

/// Node ids 1..127 (CiA 301, 7.2.2).
inline constexpr std::uint8_t kMinNodeId = 1;
inline constexpr std::uint8_t kMaxNodeId = 127;
inline constexpr bool ValidNodeId(int node_id) { return node_id >= kMinNodeId && node_id <= kMaxNodeId; }

/// Predefined connection set (CiA 301, 7.3.5): function code base COB-IDs; add the node id.
namespace cob {
inline constexpr std::uint32_t kNmt = 0x000;
inline constexpr std::uint32_t kSync = 0x080;
inline constexpr std::uint32_t kEmcy = 0x080;  ///< + node id (1..127)
inline constexpr std::uint32_t kTpdo1 = 0x180;
inline constexpr std::uint32_t kRpdo1 = 0x200;
inline constexpr std::uint32_t kTpdo2 = 0x280;
inline constexpr std::uint32_t kRpdo2 = 0x300;
inline constexpr std::uint32_t kTpdo3 = 0x380;
inline constexpr std::uint32_t kRpdo3 = 0x400;
inline constexpr std::uint32_t kTpdo4 = 0x480;
inline constexpr std::uint32_t kRpdo4 = 0x500;
inline constexpr std::uint32_t kSdoTx = 0x580;  ///< server -> client (response)
inline constexpr std::uint32_t kSdoRx = 0x600;  ///< client -> server (request)
inline constexpr std::uint32_t kHeartbeat = 0x700;
}  // namespace cob

/// What a received COB-ID means in the predefined connection set.
enum class CobFunction { kNmt, kSync, kEmcy, kTpdo, kRpdo, kSdoResponse, kSdoRequest, kHeartbeat, kOther };

struct CobIdInfo {
  CobFunction function = CobFunction::kOther;
  std::uint8_t node_id = 0;  ///< 0 for NMT and SYNC
  int pdo_number = 0;        ///< 1..4 for kTpdo / kRpdo
};

/// Classifies an 11-bit COB-ID by the predefined connection set.
CobIdInfo ClassifyCobId(std::uint32_t cob_id);
/// "NMT", "SYNC", "EMCY", "TPDO", "RPDO", "SDO-response", "SDO-request", "heartbeat", "other".
const char* CobFunctionName(CobFunction function);

/// NMT command specifiers (CiA 301, 7.2.8.3.1). Frame: COB-ID 0, data {command, node id (0 = all)}.
enum class NmtCommand : std::uint8_t {
  kStart = 0x01,
  kStop = 0x02,
  kEnterPreOperational = 0x80,
  kResetNode = 0x81,
  kResetCommunication = 0x82,
};

/// NMT states as a heartbeat carries them (CiA 301, 7.2.8.3.2.1).
enum class NmtState : std::uint8_t {
  kBootUp = 0x00,
  kStopped = 0x04,
  kOperational = 0x05,
  kPreOperational = 0x7F,
  kUnknown = 0xFF,  ///< nothing heard yet (not on the wire)
};

const char* NmtCommandName(NmtCommand command);
const char* NmtStateName(NmtState state);
/// The NmtState a heartbeat byte encodes (toggle bit 7 masked off for 0x04/0x05), nullopt if invalid.
std::optional<NmtState> NmtStateFromByte(std::uint8_t value);

/// The NMT frame for `command` to `node_id` (0 = all nodes).
hal::CanFrame MakeNmtFrame(NmtCommand command, std::uint8_t node_id);
/// A heartbeat / boot-up frame as a node produces it.
hal::CanFrame MakeHeartbeatFrame(std::uint8_t node_id, NmtState state);
/// A sub-index value of the consumer heartbeat time 0x1016 (CiA 301 7.5.2.6, UNSIGNED32): bits 16..23
/// the producer's node id, bits 0..15 the consumer heartbeat time in ms, bits 24..31 reserved (0). An
/// entry with node id 0 or time 0 is not used; monitoring starts with the first heartbeat received.
inline constexpr std::uint32_t ConsumerHeartbeatEntry(std::uint8_t producer_node_id, std::uint16_t time_ms) {
  return static_cast<std::uint32_t>(producer_node_id) << 16 | time_ms;
}
inline constexpr std::uint8_t ConsumerHeartbeatNode(std::uint32_t entry) {
  return static_cast<std::uint8_t>(entry >> 16);
}
inline constexpr std::uint16_t ConsumerHeartbeatTimeMs(std::uint32_t entry) {
  return static_cast<std::uint16_t>(entry);
}
/// The SYNC frame (COB-ID 0x80, no data; with a counter byte when counter is set, CiA 301 7.2.5).
hal::CanFrame MakeSyncFrame(std::optional<std::uint8_t> counter = std::nullopt);

/// An object dictionary address.
struct ObjectAddress {
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  friend bool operator==(const ObjectAddress&, const ObjectAddress&) = default;
};

/// Little-endian helpers for CANopen payloads.
inline std::uint16_t ReadU16(const std::uint8_t* p) { return static_cast<std::uint16_t>(p[0] | (p[1] << 8)); }
inline std::uint32_t ReadU32(const std::uint8_t* p) {
  return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
         (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
}
inline void WriteU16(std::uint8_t* p, std::uint16_t v) {
  p[0] = static_cast<std::uint8_t>(v);
  p[1] = static_cast<std::uint8_t>(v >> 8);
}
inline void WriteU32(std::uint8_t* p, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}

}  // namespace ioct::drivers
