// ioct-jog: moves one joint by a step (or to a position) in profile position mode, inside the given
// limits, only while the surgeon's dead-man pedal is held and the E-stop chain is closed (read from the
// Modbus I/O module). Releasing the pedal or pressing E-stop quick-stops the joint at once.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <thread>

#include "cli.h"
#include "ioct/drivers/cia402.h"
#include "ioct/drivers/cia402_sdo.h"
#include "ioct/drivers/io_module.h"
#include "ioct/drivers/nmt_master.h"
#include "ioct/drivers/sdo_client.h"
#include "ioct/hal/can_endpoint.h"
#include "ioct/hal/clock.h"
#include "ioct/hal/libmodbus_port.h"

namespace {

using namespace ioct;
using namespace ioct::drivers;
using namespace std::chrono_literals;

constexpr const char* kUsage =
    R"(usage: ioct-jog --can ENDPOINT --node N --min-um A --max-um B (--by-um D | --to-um X)
               (--io tcp:HOST:PORT | --no-deadman) [options]
Moves one joint in profile position mode while the dead-man pedal is held.
  --min-um A --max-um B      joint limits; the target must lie inside [A, B] (required)
  --by-um D | --to-um X      relative step or absolute target, um
  --io ENDPOINT              Modbus I/O module with the dead-man pedal and E-stop (docs/modbus_register_map.md)
  --no-deadman               no pedal: only on the simulated bus (udp_multicast), refused on socketcan
  --counts-per-um X          drive resolution (default 10)
  --zero-um X                joint position at zero counts (default 0)
  --speed-um-per-s V         profile velocity, 1..5000 (default 500)
  --acceleration-um-per-s2 A 1..100000 (default 5000)
  --start                    send NMT start to the node first
  --reset-fault              reset a drive fault before enabling
  --disable-after            switch the drive off after the move
Exit status: 0 moved, 1 stopped (dead-man released, E-stop, fault, timeout; reason printed), 2 usage.
)";

}  // namespace

int main(int argc, char** argv) {
  tools::CommandLine cli(argc, argv, kUsage, {"--no-deadman", "--start", "--reset-fault", "--disable-after"});
  const int node = static_cast<int>(cli.ParseInteger("--node", cli.Require("--node"), 1, 127));
  const double min_um = cli.ParseNumber("--min-um", cli.Require("--min-um"), -1e6, 1e6);
  const double max_um = cli.ParseNumber("--max-um", cli.Require("--max-um"), -1e6, 1e6);
  if (!(min_um < max_um)) cli.Fail("--min-um must be below --max-um");
  if (cli.Has("--by-um") == cli.Has("--to-um")) cli.Fail("give exactly one of --by-um and --to-um");
  JointScaling scaling{cli.Number("--counts-per-um", 10, 1e-3, 1e4), cli.Number("--zero-um", 0, -1e7, 1e7)};
  ProfileMoveOptions move;
  move.velocity_um_per_s = cli.Number("--speed-um-per-s", 500, 1, 5000);
  move.acceleration_um_per_s2 = cli.Number("--acceleration-um-per-s2", 5000, 1, 100000);
  hal::CanEndpoint endpoint;
  std::unique_ptr<hal::CanBus> bus;
  try {
    endpoint = hal::ParseCanEndpoint(cli.Require("--can"));
  } catch (const std::invalid_argument& error) {
    cli.Fail(error.what());
  }
  if (cli.Has("--no-deadman") == cli.Has("--io")) cli.Fail("give exactly one of --io and --no-deadman");
  if (cli.Has("--no-deadman") && endpoint.kind == hal::CanEndpoint::Kind::kSocketCan) {
    cli.Fail("--no-deadman is refused on real hardware (socketcan); connect the I/O module with --io");
  }
  try {
    bus = hal::OpenCanBus(endpoint);
  } catch (const std::exception& error) {
    std::cerr << "ioct-jog: " << error.what() << std::endl;
    return 1;
  }
  hal::PosixClock clock;
  std::unique_ptr<hal::LibmodbusPort> modbus;
  std::unique_ptr<IoModule> io;
  if (cli.Has("--io")) {
    try {
      modbus = std::make_unique<hal::LibmodbusPort>(hal::ParseModbusEndpoint(cli.Get("--io")));
    } catch (const std::invalid_argument& error) {
      cli.Fail(error.what());
    }
    io = std::make_unique<IoModule>(*modbus, clock);
    if (const DriverStatus status = io->Open(); !status.ok()) {
      std::cerr << "ioct-jog: I/O module: " << status.ToString() << std::endl;
      return 1;
    }
  }
  const auto safe = [&](std::string& why) {
    if (!io) return true;
    IoModuleState state;
    const DriverStatus status = io->Poll(state);
    if (!status.ok())
      why = "I/O module: " + status.ToString();
    else if (!state.estop_chain_closed)
      why = "E-stop pressed";
    else if (!state.dead_man_pressed)
      why = "dead-man pedal not held";
    return state.SafeToMove();
  };

  SdoClient sdo(*bus, clock, static_cast<std::uint8_t>(node));
  const auto fail = [&](const std::string& what, const DriverStatus& status) {
    std::cerr << "ioct-jog: " << what << ": " << status.ToString() << std::endl;
    return 1;
  };
  if (cli.Has("--start")) {
    if (const DriverStatus s = NmtMaster(*bus).Send(NmtCommand::kStart, static_cast<std::uint8_t>(node));
        !s.ok()) {
      return fail("NMT start", s);
    }
  }
  std::uint32_t device_type = 0;
  if (const DriverStatus s = sdo.ReadU32({od::kDeviceType, 0}, device_type); !s.ok())
    return fail("device type", s);
  if ((device_type & 0xFFFF) != od::kProfileCia402) {
    std::fprintf(stderr, "ioct-jog: node %d has device type 0x%08X, not a CiA 402 drive\n", node,
                 device_type);
    return 1;
  }
  std::int32_t counts = 0;
  if (const DriverStatus s = sdo.ReadI32({od::kPositionActualValue, 0}, counts); !s.ok())
    return fail("position", s);
  const double from_um = scaling.ToUm(counts);
  const double target_um = cli.Has("--by-um")
                               ? from_um + cli.ParseNumber("--by-um", cli.Get("--by-um"), -1e5, 1e5)
                               : cli.ParseNumber("--to-um", cli.Get("--to-um"), -1e6, 1e6);
  if (target_um < min_um || target_um > max_um) {
    std::fprintf(stderr, "ioct-jog: target %.1f um outside the limits [%.1f, %.1f] um; not moving\n",
                 target_um, min_um, max_um);
    return 1;
  }
  std::string why;
  if (!safe(why)) {
    std::cerr << "ioct-jog: not moving: " << why << std::endl;
    return 1;
  }
  if (const DriverStatus s =
          DrivePowerTo(sdo, clock, PowerTarget::kEnabled, cli.Has("--reset-fault"), 2000ms);
      !s.ok()) {
    return fail("enable", s);
  }
  std::int32_t target_counts = 0;
  if (!scaling.ToCounts(target_um, target_counts)) cli.Fail("target does not fit int32 counts");
  const DriverStatus steps[] = {
      sdo.WriteI8({od::kModesOfOperation, 0}, static_cast<std::int8_t>(OperationMode::kProfilePosition)),
      sdo.WriteU32({od::kProfileVelocity, 0}, scaling.RateToCounts(move.velocity_um_per_s)),
      sdo.WriteU32({od::kProfileAcceleration, 0}, scaling.RateToCounts(move.acceleration_um_per_s2)),
      sdo.WriteU32({od::kProfileDeceleration, 0}, scaling.RateToCounts(move.acceleration_um_per_s2)),
      sdo.WriteI32({od::kTargetPosition, 0}, target_counts),
      sdo.WriteU16({od::kControlword, 0}, controlword::kCommandEnableOperation),
      sdo.WriteU16({od::kControlword, 0}, controlword::kCommandEnableOperation | controlword::kNewSetPoint)};
  for (const DriverStatus& s : steps) {
    if (!s.ok()) return fail("profile set-up", s);
  }
  std::printf("moving node %d from %.1f um to %.1f um at %.0f um/s\n", node, from_um, target_um,
              move.velocity_um_per_s);
  const double distance_um = std::abs(target_um - from_um);
  const auto timeout = std::chrono::duration<double>(2.0 * distance_um / move.velocity_um_per_s + 2.0);
  const auto start = std::chrono::steady_clock::now();
  bool acknowledged = false;
  while (true) {
    if (!safe(why)) {
      (void)sdo.WriteU16({od::kControlword, 0}, controlword::kCommandQuickStop);
      std::cerr << "ioct-jog: " << why << ": quick stop" << std::endl;
      return 1;
    }
    std::uint16_t statusword = 0;
    if (const DriverStatus s = sdo.ReadU16({od::kStatusword, 0}, statusword); !s.ok())
      return fail("statusword", s);
    const PowerState state = DecodePowerState(statusword);
    if (state != PowerState::kOperationEnabled) {
      std::fprintf(stderr, "ioct-jog: drive left operation-enabled: %s (statusword 0x%04X)\n",
                   PowerStateName(state), statusword);
      return 1;
    }
    if (!acknowledged && (statusword & statusword::kSetPointAcknowledge)) {
      acknowledged = true;
      (void)sdo.WriteU16({od::kControlword, 0}, controlword::kCommandEnableOperation);
    }
    if (acknowledged && (statusword & statusword::kTargetReached) &&
        !(statusword & statusword::kSetPointAcknowledge))
      break;
    if (std::chrono::steady_clock::now() - start > timeout) {
      (void)sdo.WriteU16({od::kControlword, 0}, controlword::kCommandQuickStop);
      std::cerr << "ioct-jog: target not reached in time: quick stop" << std::endl;
      return 1;
    }
    std::this_thread::sleep_for(10ms);
  }
  (void)sdo.ReadI32({od::kPositionActualValue, 0}, counts);
  std::printf("reached %.1f um (target %.1f um, %.1f um off)\n", scaling.ToUm(counts), target_um,
              scaling.ToUm(counts) - target_um);
  if (cli.Has("--disable-after")) {
    if (const DriverStatus s = DrivePowerTo(sdo, clock, PowerTarget::kDisabled, false, 2000ms); !s.ok()) {
      return fail("disable", s);
    }
  }
  return 0;
}
