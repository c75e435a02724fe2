// ioct-sdo: SDO reads and writes, NMT commands, identity and PDO dumps for one CANopen node.
#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

#include "cli.h"
#include "ioct/drivers/cia402.h"
#include "ioct/drivers/nmt_master.h"
#include "ioct/drivers/pdo_mapping.h"
#include "ioct/drivers/sdo_client.h"
#include "ioct/hal/can_endpoint.h"
#include "ioct/hal/clock.h"

namespace {

using namespace ioct;
using namespace ioct::drivers;

constexpr const char* kUsage = R"(usage: ioct-sdo --can ENDPOINT --node N COMMAND ...
Commands:
  read INDEX:SUB [--type T]          SDO upload; T = u8 u16 u32 i8 i16 i32 str hex (default: by size)
  write INDEX:SUB VALUE --type T     SDO download (T as above except hex/str: VALUE is a number)
  identity                           device type 0x1000, name 0x1008, identity 0x1018
  pdo                                RPDO1-2 and TPDO1-2 communication and mapping
  state                              CiA 402 statusword, mode, position, following error
  nmt start|stop|preop|reset|resetcomm   NMT command to the node (--node 0: all nodes)
Options: --timeout-ms N (SDO response timeout, default 500)
Example: ioct-sdo --can socketcan:can0 --node 1 read 0x6041:0
Exit status: 0 ok, 1 SDO abort / timeout (reason printed), 2 usage.
)";

ObjectAddress ParseAddress(const ioct::tools::CommandLine& cli, const std::string& text) {
  const auto colon = text.find(':');
  const std::string index = text.substr(0, colon);
  const std::string sub = colon == std::string::npos ? "0" : text.substr(colon + 1);
  return {static_cast<std::uint16_t>(
              cli.ParseInteger("INDEX", index.rfind("0x", 0) == 0 ? index : "0x" + index, 0, 0xFFFF)),
          static_cast<std::uint8_t>(cli.ParseInteger("SUB", sub, 0, 255))};
}

int Report(const DriverStatus& status) {
  if (status.ok()) return 0;
  std::cerr << status.ToString() << std::endl;
  return 1;
}

std::string Format(const std::vector<std::uint8_t>& bytes, const std::string& type) {
  std::uint32_t raw = 0;
  for (std::size_t i = 0; i < bytes.size() && i < 4; ++i)
    raw |= static_cast<std::uint32_t>(bytes[i]) << (8 * i);
  char text[64];
  if (type == "str") return std::string(bytes.begin(), bytes.end());
  if (type == "i8") return std::to_string(static_cast<std::int8_t>(raw));
  if (type == "i16") return std::to_string(static_cast<std::int16_t>(raw));
  if (type == "i32") return std::to_string(static_cast<std::int32_t>(raw));
  if (type == "hex" || bytes.size() > 4) {
    std::string hex;
    for (std::uint8_t b : bytes) {
      std::snprintf(text, sizeof(text), "%02X ", b);
      hex += text;
    }
    return hex;
  }
  std::snprintf(text, sizeof(text), "%u (0x%0*X)", raw, static_cast<int>(bytes.size() * 2), raw);
  return text;
}

}  // namespace

int main(int argc, char** argv) {
  ioct::tools::CommandLine cli(argc, argv, kUsage, {});
  const auto& words = cli.positional();
  if (words.empty()) cli.Fail("no command");
  const int node = static_cast<int>(cli.ParseInteger("--node", cli.Require("--node"), 0, 127));
  std::unique_ptr<hal::CanBus> bus;
  try {
    bus = hal::OpenCanBus(hal::ParseCanEndpoint(cli.Require("--can")));
  } catch (const std::invalid_argument& error) {
    cli.Fail(error.what());
  } catch (const std::exception& error) {
    std::cerr << "ioct-sdo: " << error.what() << std::endl;
    return 1;
  }
  const std::string& command = words[0];
  if (command == "nmt") {
    if (words.size() != 2) cli.Fail("nmt needs one of start|stop|preop|reset|resetcomm");
    const std::string& what = words[1];
    NmtCommand nmt = NmtCommand::kStart;
    if (what == "start")
      nmt = NmtCommand::kStart;
    else if (what == "stop")
      nmt = NmtCommand::kStop;
    else if (what == "preop")
      nmt = NmtCommand::kEnterPreOperational;
    else if (what == "reset")
      nmt = NmtCommand::kResetNode;
    else if (what == "resetcomm")
      nmt = NmtCommand::kResetCommunication;
    else
      cli.Fail("unknown NMT command '" + what + "'");
    return Report(NmtMaster(*bus).Send(nmt, static_cast<std::uint8_t>(node)));
  }
  if (node == 0) cli.Fail("--node must be 1..127 for SDO commands");
  hal::PosixClock clock;
  SdoClientOptions options;
  options.response_timeout = std::chrono::milliseconds(cli.Integer("--timeout-ms", 500, 1, 60000));
  SdoClient sdo(*bus, clock, static_cast<std::uint8_t>(node), options);
  if (command == "read") {
    if (words.size() != 2) cli.Fail("read needs INDEX:SUB");
    std::vector<std::uint8_t> bytes;
    if (const int rc = Report(sdo.Upload(ParseAddress(cli, words[1]), bytes)); rc != 0) return rc;
    std::cout << Format(bytes, cli.Get("--type")) << std::endl;
    return 0;
  }
  if (command == "write") {
    if (words.size() != 3) cli.Fail("write needs INDEX:SUB VALUE");
    const std::string type = cli.Require("--type");
    const ObjectAddress address = ParseAddress(cli, words[1]);
    const std::int64_t value = cli.ParseInteger("VALUE", words[2], -2147483648LL, 4294967295LL);
    if (type == "u8") return Report(sdo.WriteU8(address, static_cast<std::uint8_t>(value)));
    if (type == "u16") return Report(sdo.WriteU16(address, static_cast<std::uint16_t>(value)));
    if (type == "u32") return Report(sdo.WriteU32(address, static_cast<std::uint32_t>(value)));
    if (type == "i8") return Report(sdo.WriteI8(address, static_cast<std::int8_t>(value)));
    if (type == "i16")
      return Report(sdo.WriteU16(address, static_cast<std::uint16_t>(static_cast<std::int16_t>(value))));
    if (type == "i32") return Report(sdo.WriteI32(address, static_cast<std::int32_t>(value)));
    cli.Fail("--type must be u8 u16 u32 i8 i16 i32 for write");
  }
  if (command == "identity") {
    std::uint32_t value = 0;
    if (const int rc = Report(sdo.ReadU32({od::kDeviceType, 0}, value)); rc != 0) return rc;
    std::printf("device type   0x%08X (%s)\n", value,
                (value & 0xFFFF) == od::kProfileCia402 ? "CiA 402 drive" : "not a CiA 402 drive");
    std::vector<std::uint8_t> name;
    if (sdo.Upload({0x1008, 0}, name).ok())
      std::printf("device name   %s\n", std::string(name.begin(), name.end()).c_str());
    const char* fields[] = {"vendor id", "product code", "revision", "serial number"};
    for (std::uint8_t sub = 1; sub <= 4; ++sub) {
      const DriverStatus status = sdo.ReadU32({od::kIdentity, sub}, value);
      if (status.ok())
        std::printf("%-13s 0x%08X\n", fields[sub - 1], value);
      else
        std::printf("%-13s (%s)\n", fields[sub - 1], status.ToString().c_str());
    }
    return 0;
  }
  if (command == "pdo") {
    for (PdoDirection direction : {PdoDirection::kReceive, PdoDirection::kTransmit}) {
      for (int number = 1; number <= 2; ++number) {
        std::uint32_t cob_id = 0;
        std::uint8_t type = 0;
        std::vector<PdoMappingEntry> entries;
        const char* name = direction == PdoDirection::kReceive ? "RPDO" : "TPDO";
        const DriverStatus status = ReadPdoMapping(sdo, direction, number, cob_id, type, entries);
        if (!status.ok()) {
          std::printf("%s%d: %s\n", name, number, status.ToString().c_str());
          continue;
        }
        std::printf("%s%d: COB-ID 0x%03X %s, transmission type %u:", name, number, cob_id & 0x7FF,
                    cob_id & 0x80000000u ? "(disabled)" : "(valid)", type);
        for (const PdoMappingEntry& entry : entries) {
          std::printf(" 0x%04X:%02X/%u", entry.index, entry.subindex, entry.bit_length);
        }
        std::printf("\n");
      }
    }
    return 0;
  }
  if (command == "state") {
    std::uint16_t statusword = 0;
    std::int8_t mode = 0;
    std::int32_t position = 0;
    std::int32_t following = 0;
    if (const int rc = Report(sdo.ReadU16({od::kStatusword, 0}, statusword)); rc != 0) return rc;
    std::printf("statusword     0x%04X (%s)%s%s\n", statusword, PowerStateName(DecodePowerState(statusword)),
                statusword & statusword::kTargetReached ? " target-reached" : "",
                statusword & statusword::kFollowingError ? " FOLLOWING-ERROR" : "");
    if (sdo.ReadI8({od::kModesOfOperationDisplay, 0}, mode).ok())
      std::printf("mode           %d (%s)\n", mode, OperationModeName(mode));
    if (sdo.ReadI32({od::kPositionActualValue, 0}, position).ok())
      std::printf("position       %d counts\n", position);
    if (sdo.ReadI32({od::kFollowingErrorActualValue, 0}, following).ok())
      std::printf("following err  %d counts\n", following);
    return 0;
  }
  cli.Fail("unknown command '" + command + "'");
}
