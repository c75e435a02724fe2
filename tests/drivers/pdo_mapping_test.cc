#include "ioct/drivers/pdo_mapping.h"

#include <doctest/doctest.h>

#include <stdexcept>

#include "ioct/drivers/cia402.h"
#include "ioct/drivers/sdo_abort.h"
#include "simulated_network.h"

using namespace ioct;
using namespace ioct::drivers;

TEST_CASE("The CSP PDOs map controlword + target and statusword + position actual") {
  const PdoConfig rpdo = CspRpdo1(4);
  CHECK(rpdo.cob_id == 0x204);
  CHECK(rpdo.CommunicationIndex() == 0x1400);
  CHECK(rpdo.MappingIndex() == 0x1600);
  CHECK(rpdo.entries[0].Encoded() == 0x60400010);
  CHECK(rpdo.entries[1].Encoded() == 0x607A0020);
  const PdoConfig tpdo = CspTpdo1(4);
  CHECK(tpdo.cob_id == 0x184);
  CHECK(tpdo.MappingIndex() == 0x1A00);
  CHECK(tpdo.entries[1].Encoded() == 0x60640020);
  CHECK(FollowingErrorTpdo2(4).CommunicationIndex() == 0x1801);
  CHECK(PdoMappingEntry::Decode(0x60410010).index == 0x6041);
}

TEST_CASE("PdoConfig::Validate rejects PDOs the standard does not allow") {
  PdoConfig config = CspRpdo1(1);
  config.number = 5;
  CHECK_THROWS_AS(config.Validate(), std::invalid_argument);
  config = CspRpdo1(1);
  config.entries.push_back({0x6060, 0, 32});
  config.entries.push_back({0x6061, 0, 32});
  CHECK_THROWS_AS(config.Validate(), std::invalid_argument);  // 112 bits
  config = CspRpdo1(1);
  config.entries[0].bit_length = 12;
  CHECK_THROWS_AS(config.Validate(), std::invalid_argument);
  config = CspRpdo1(1);
  config.transmission_type = 250;
  CHECK_THROWS_AS(config.Validate(), std::invalid_argument);
}

TEST_CASE("ConfigurePdo writes the CiA 301 sequence and reads back the mapping from a simulated drive") {
  testing::SimulatedNetwork network({6});
  SdoClient sdo(network.bus(), network, 6);
  network.Drain();
  network.bus().ClearSent();
  REQUIRE(ConfigurePdo(sdo, CspTpdo1(6)).ok());
  // invalidate (0x1800:1), count 0, two entries, count 2, type, validate: 7 SDO downloads.
  std::vector<std::pair<std::uint16_t, std::uint8_t>> writes;
  for (const hal::CanFrame& frame : network.bus().sent()) {
    if (frame.id == cob::kSdoRx + 6) writes.emplace_back(ReadU16(&frame.data[1]), frame.data[3]);
  }
  const std::vector<std::pair<std::uint16_t, std::uint8_t>> expected = {
      {0x1800, 1}, {0x1A00, 0}, {0x1A00, 1}, {0x1A00, 2}, {0x1A00, 0}, {0x1800, 2}, {0x1800, 1}};
  CHECK(writes == expected);
  std::uint32_t cob_id = 0;
  std::uint8_t type = 0;
  std::vector<PdoMappingEntry> entries;
  REQUIRE(ReadPdoMapping(sdo, PdoDirection::kTransmit, 1, cob_id, type, entries).ok());
  CHECK(cob_id == 0x186);
  CHECK(type == 1);
  REQUIRE(entries.size() == 2);
  CHECK(entries[0].index == od::kStatusword);
  CHECK(entries[1].index == od::kPositionActualValue);
}

TEST_CASE("ConfigurePdo reports the drive's abort for an object it cannot map") {
  testing::SimulatedNetwork network({6});
  SdoClient sdo(network.bus(), network, 6);
  PdoConfig config = CspRpdo1(6);
  config.entries[1] = {od::kPositionActualValue, 0, 32};  // read-only input: not RPDO-mappable
  const DriverStatus status = ConfigurePdo(sdo, config);
  CHECK(status.code() == DriverCode::kSdoAbort);
  CHECK(status.abort_code() == sdo_abort::kNotMappable);
}

TEST_CASE("A simulated drive refuses mapping changes while the PDO is valid") {
  testing::SimulatedNetwork network({6});
  SdoClient sdo(network.bus(), network, 6);
  CHECK(sdo.WriteU8({0x1600, 0}, 0).abort_code() == sdo_abort::kCannotStoreState);
}
