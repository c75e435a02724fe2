#include "ioct/drivers/pdo_mapping.h"

#include <stdexcept>
#include <string>

#include "ioct/drivers/cia402.h"

namespace ioct::drivers {
namespace {

constexpr std::uint32_t kPdoInvalid = 0x80000000u;  // COB-ID bit 31: PDO does not exist / not valid

}  // namespace

void PdoConfig::Validate() const {
  const std::string name =
      std::string(direction == PdoDirection::kReceive ? "RPDO" : "TPDO") + std::to_string(number);
  if (number < 1 || number > 4) {
    throw std::invalid_argument("PdoConfig: PDO number " + std::to_string(number) + " outside 1..4");
  }
  if ((cob_id & ~kPdoInvalid) > 0x7FF || (cob_id & 0x7F) == 0) {
    throw std::invalid_argument("PdoConfig " + name + ": COB-ID " + std::to_string(cob_id) +
                                " is not an 11-bit id with a node part 1..127");
  }
  if (!(transmission_type >= 1 && transmission_type <= 240) && transmission_type != 254 &&
      transmission_type != 255 && transmission_type != 0) {
    throw std::invalid_argument("PdoConfig " + name + ": transmission type " +
                                std::to_string(transmission_type) + " outside 0..240, 254, 255");
  }
  if (entries.size() > 8) {
    throw std::invalid_argument("PdoConfig " + name + ": " + std::to_string(entries.size()) +
                                " entries (at most 8)");
  }
  int bits = 0;
  for (const PdoMappingEntry& entry : entries) {
    if (entry.bit_length != 8 && entry.bit_length != 16 && entry.bit_length != 32) {
      throw std::invalid_argument("PdoConfig " + name + ": entry bit length " +
                                  std::to_string(entry.bit_length) + " not 8, 16 or 32");
    }
    bits += entry.bit_length;
  }
  if (bits > 64)
    throw std::invalid_argument("PdoConfig " + name + ": " + std::to_string(bits) + " bits > 64");
}

std::uint16_t PdoConfig::CommunicationIndex() const {
  return static_cast<std::uint16_t>((direction == PdoDirection::kReceive ? 0x1400 : 0x1800) + number - 1);
}

std::uint16_t PdoConfig::MappingIndex() const {
  return static_cast<std::uint16_t>((direction == PdoDirection::kReceive ? 0x1600 : 0x1A00) + number - 1);
}

PdoConfig CspRpdo1(std::uint8_t node_id) {
  return {PdoDirection::kReceive,
          1,
          cob::kRpdo1 + node_id,
          1,
          {{od::kControlword, 0, 16}, {od::kTargetPosition, 0, 32}}};
}

PdoConfig CspTpdo1(std::uint8_t node_id) {
  return {PdoDirection::kTransmit,
          1,
          cob::kTpdo1 + node_id,
          1,
          {{od::kStatusword, 0, 16}, {od::kPositionActualValue, 0, 32}}};
}

PdoConfig FollowingErrorTpdo2(std::uint8_t node_id) {
  return {PdoDirection::kTransmit, 2, cob::kTpdo2 + node_id, 1, {{od::kFollowingErrorActualValue, 0, 32}}};
}

PdoConfig DisabledPdo(PdoDirection direction, int number, std::uint8_t node_id) {
  const std::uint32_t base = direction == PdoDirection::kReceive ? cob::kRpdo1 : cob::kTpdo1;
  return {direction,
          number,
          (base + 0x100u * static_cast<std::uint32_t>(number - 1) + node_id) | kPdoInvalid,
          1,
          {}};
}

DriverStatus ConfigurePdo(SdoClient& sdo, const PdoConfig& config) {
  config.Validate();
  const std::uint16_t communication = config.CommunicationIndex();
  const std::uint16_t mapping = config.MappingIndex();
  const std::uint32_t cob_id = config.cob_id & ~kPdoInvalid;
  // 1. invalidate, 2. clear the mapping, 3. entries, 4. count, 5. transmission type, 6. validate.
  DriverStatus status = sdo.WriteU32({communication, 1}, cob_id | kPdoInvalid);
  if (!status.ok()) return status;
  status = sdo.WriteU8({mapping, 0}, 0);
  if (!status.ok()) return status;
  for (std::size_t i = 0; i < config.entries.size(); ++i) {
    status = sdo.WriteU32({mapping, static_cast<std::uint8_t>(i + 1)}, config.entries[i].Encoded());
    if (!status.ok()) return status;
  }
  status = sdo.WriteU8({mapping, 0}, static_cast<std::uint8_t>(config.entries.size()));
  if (!status.ok()) return status;
  status = sdo.WriteU8({communication, 2}, config.transmission_type);
  if (!status.ok()) return status;
  if ((config.cob_id & kPdoInvalid) != 0) return DriverStatus::Ok();  // stays disabled
  return sdo.WriteU32({communication, 1}, cob_id);
}

DriverStatus ReadPdoMapping(SdoClient& sdo, PdoDirection direction, int number, std::uint32_t& cob_id,
                            std::uint8_t& transmission_type, std::vector<PdoMappingEntry>& entries) {
  PdoConfig probe;
  probe.direction = direction;
  probe.number = number;
  if (number < 1 || number > 4) {
    return DriverStatus::Format(DriverCode::kInvalidArgument, "PDO number %d outside 1..4", number);
  }
  DriverStatus status = sdo.ReadU32({probe.CommunicationIndex(), 1}, cob_id);
  if (!status.ok()) return status;
  status = sdo.ReadU8({probe.CommunicationIndex(), 2}, transmission_type);
  if (!status.ok()) return status;
  std::uint8_t count = 0;
  status = sdo.ReadU8({probe.MappingIndex(), 0}, count);
  if (!status.ok()) return status;
  if (count > 8) return DriverStatus::Format(DriverCode::kProtocol, "PDO mapping count %u above 8", count);
  entries.clear();
  for (std::uint8_t i = 1; i <= count; ++i) {
    std::uint32_t raw = 0;
    status = sdo.ReadU32({probe.MappingIndex(), i}, raw);
    if (!status.ok()) return status;
    entries.push_back(PdoMappingEntry::Decode(raw));
  }
  return DriverStatus::Ok();
}

}  // namespace ioct::drivers
