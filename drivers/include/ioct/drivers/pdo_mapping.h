#pragma once
/// @file PDO configuration over SDO (CiA 301 7.5.2.35-7.5.2.38): communication parameters
/// 0x1400+n / 0x1800+n (COB-ID, transmission type) and mapping 0x1600+n / 0x1A00+n, written in the
/// order CiA 301 requires: invalidate the PDO (COB-ID bit 31), clear the mapping count, write the
/// entries, set the count, set the transmission type, validate the PDO with its COB-ID.

#include <cstdint>
#include <vector>

#include "ioct/drivers/driver_status.h"
#include "ioct/drivers/sdo_client.h"

namespace ioct::drivers {

/// One mapped object: the 32-bit mapping entry is index << 16 | subindex << 8 | bit length.
struct PdoMappingEntry {
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::uint8_t bit_length = 0;  ///< 8, 16 or 32
  std::uint32_t Encoded() const {
    return static_cast<std::uint32_t>(index) << 16 | static_cast<std::uint32_t>(subindex) << 8 | bit_length;
  }
  static PdoMappingEntry Decode(std::uint32_t value) {
    return {static_cast<std::uint16_t>(value >> 16), static_cast<std::uint8_t>(value >> 8),
            static_cast<std::uint8_t>(value)};
  }
};

enum class PdoDirection { kReceive, kTransmit };  ///< RPDO (master -> drive) / TPDO (drive -> master)

struct PdoConfig {
  PdoDirection direction = PdoDirection::kReceive;
  int number = 1;                        ///< 1..4 (the predefined connection set's PDOs)
  std::uint32_t cob_id = 0;              ///< 11-bit COB-ID
  std::uint8_t transmission_type = 1;    ///< 1..240: synchronous, every n-th SYNC; 254/255 event-driven
  std::vector<PdoMappingEntry> entries;  ///< at most 8, total <= 64 bits
  /// Throws std::invalid_argument naming the field and its accepted range.
  void Validate() const;
  std::uint16_t CommunicationIndex() const;  ///< 0x1400 + n - 1 or 0x1800 + n - 1
  std::uint16_t MappingIndex() const;        ///< 0x1600 + n - 1 or 0x1A00 + n - 1
};

/// RPDO1 for cyclic synchronous position: controlword 0x6040 (16) + target position 0x607A (32),
/// COB-ID 0x200 + node, transmission type 1 (applied at the next SYNC).
PdoConfig CspRpdo1(std::uint8_t node_id);
/// TPDO1: statusword 0x6041 (16) + position actual value 0x6064 (32), COB-ID 0x180 + node, sent on
/// every SYNC (transmission type 1).
PdoConfig CspTpdo1(std::uint8_t node_id);
/// TPDO2: following error actual value 0x60F4 (32), COB-ID 0x280 + node, on every SYNC.
PdoConfig FollowingErrorTpdo2(std::uint8_t node_id);
/// A disabled PDO (COB-ID bit 31 set, no mapping): keeps a drive from sending unconfigured TPDOs.
PdoConfig DisabledPdo(PdoDirection direction, int number, std::uint8_t node_id);

/// Writes `config` to the node behind `sdo`. The node should be pre-operational (CiA 301 lets drives
/// refuse mapping changes otherwise). Returns the first failing step's status (an SDO abort names it).
DriverStatus ConfigurePdo(SdoClient& sdo, const PdoConfig& config);

/// Reads a PDO's mapping back (for bring-up checks). Returns kProtocol for an unreadable count.
DriverStatus ReadPdoMapping(SdoClient& sdo, PdoDirection direction, int number, std::uint32_t& cob_id,
                            std::uint8_t& transmission_type, std::vector<PdoMappingEntry>& entries);

}  // namespace ioct::drivers
