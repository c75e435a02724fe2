// Our CANopen master (drivers/) against ioct-drive-sim in its own process on the simulated bus
// (udp_multicast, real sockets, real time): start-up over SDO, CSP motion of three joints at 1 kHz,
// the truth file, and each injected fault (drive fault with EMCY, silent drive, bus-off).
#include <doctest/doctest.h>

#include <cmath>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "../hal/test_ports.h"
#include "ioct/drivers/canopen_network.h"
#include "ioct/hal/clock.h"
#include "ioct/hal/udp_multicast_can_bus.h"
#include "ioct/tools/child_process.h"

using namespace ioct;
using namespace ioct::drivers;
using namespace std::chrono_literals;

namespace {

constexpr const char* kGroup = "239.74.163.2";

// The master's heartbeat for supervising drives: node 127 every 20 ms; the drives' consumer time is
// generous (300 ms) for a loaded 2-core VM, where this test process or the simulator may stall.
CanopenNetworkOptions MasterOptions(bool supervise) {
  CanopenNetworkOptions options;
  if (supervise) {
    options.heartbeat_node_id = 127;
    options.heartbeat_period = 20ms;
  }
  return options;
}
constexpr auto kSupervisionTime = 300ms;

struct Rig {
  // `supervise`: the drives get 0x1016 / 0x6007 = quick stop and supervise our heartbeat.
  explicit Rig(std::vector<std::string> extra = {}, bool supervise = false)
      : port(testing::UniquePort()),
        truth_path("/tmp/ioct-truth-" + std::to_string(::getpid()) + "-" + std::to_string(port) + ".json"),
        bus(kGroup, port, {}),
        network(bus, MasterOptions(supervise)) {
    std::vector<std::string> arguments = {
        "--can",        std::string("udp_multicast:") + kGroup + ":" + std::to_string(port),
        "--nodes",      "1,2,3",
        "--seed",       "11",
        "--truth-file", truth_path};
    arguments.insert(arguments.end(), extra.begin(), extra.end());
    sim = std::make_unique<tools::ChildProcess>(IOCT_BINARY_DIR "/bin/ioct-drive-sim", arguments,
                                                truth_path + ".log");
    REQUIRE_MESSAGE(sim->WaitForLog("serving", 5s), sim->Log());
    for (std::uint8_t node = 1; node <= 3; ++node) {
      Cia402DriveConfig config;
      config.node_id = node;
      config.scaling.counts_per_um = 10.0;
      config.tpdo_timeout = 100ms;  // generous: a loaded 2-core VM
      config.heartbeat_producer_time = 20ms;
      config.heartbeat_timeout = 200ms;
      if (supervise) {
        config.master_node_id = 127;
        config.master_heartbeat_timeout = kSupervisionTime;
      }
      drives.push_back(std::make_unique<Cia402Drive>(config));
      network.AddDrive(*drives.back());
    }
    REQUIRE(network.Nmt(NmtCommand::kResetNode, 0).ok());
    std::this_thread::sleep_for(50ms);
    const DriverStatus configured = network.ConfigureDrives(clock);
    REQUIRE_MESSAGE(configured.ok(), configured.ToString());
    REQUIRE(network.StartDrives(clock.Now()).ok());
  }
  ~Rig() {
    // Stop the simulator first: it rewrites the truth file at 100 Hz. A failing check has printed its log.
    sim.reset();
    std::remove(truth_path.c_str());
    std::remove((truth_path + ".log").c_str());
  }

  // One controller tick at 1 kHz; `command` may write targets.
  template <typename Command>
  void Run(std::chrono::milliseconds duration, Command command) {
    hal::TimePoint deadline = clock.Now();
    const hal::TimePoint end = deadline + duration;
    while (clock.Now() < end) {
      (void)network.Poll(clock.Now());
      command();
      (void)network.SendRpdos();
      (void)network.SendSync();
      (void)network.SendHeartbeat(clock.Now());
      deadline += 1ms;
      clock.SleepUntil(deadline);
    }
  }

  std::uint16_t port;
  std::string truth_path;
  hal::PosixClock clock;
  hal::UdpMulticastCanBus bus;
  CanopenNetwork network;
  std::vector<std::unique_ptr<Cia402Drive>> drives;
  std::unique_ptr<tools::ChildProcess> sim;
};

// Sends a run-time command to the drive simulator and waits for its "ok".
void Command(Rig& rig, const std::string& command) {
  const std::size_t mark = rig.sim->log_size();
  rig.sim->Send(command);
  REQUIRE_MESSAGE(rig.sim->WaitForLog("ok", 2s, mark), rig.sim->Log());
}

nlohmann::json ReadTruth(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

}  // namespace

TEST_CASE("Our master enables three simulated drives and moves them in CSP to within an encoder count") {
  Rig rig;
  for (auto& drive : rig.drives) drive->RequestPower(PowerTarget::kEnabled);
  const double targets_um[] = {300.0, -120.0, 75.5};
  rig.Run(1500ms, [&] {
    for (std::size_t j = 0; j < 3; ++j) {
      Cia402Drive& drive = *rig.drives[j];
      if (!drive.operation_enabled()) continue;
      const double step = std::clamp(targets_um[j] - drive.target_um(), -1.0, 1.0);  // 1000 um/s
      const DriverStatus written = drive.WriteTarget(drive.target_um() + step);
      REQUIRE_MESSAGE(written.ok(), written.ToString()
                                        << " (fault " << DriveFaultName(drive.fault()) << ", last EMCY 0x"
                                        << std::hex << drive.last_emcy().error_code << std::dec << ")\n"
                                        << rig.sim->Log());
    }
  });
  for (std::size_t j = 0; j < 3; ++j) {
    CAPTURE(j);
    INFO("fault: " << DriveFaultName(rig.drives[j]->fault()));
    CHECK_FALSE(rig.drives[j]->faulted());
    CHECK(rig.drives[j]->operation_enabled());
    CHECK(std::abs(rig.drives[j]->position_actual_um() - targets_um[j]) <= 0.2);
  }
  std::this_thread::sleep_for(50ms);
  const nlohmann::json truth = ReadTruth(rig.truth_path);
  REQUIRE(truth["joints"].size() == 3);
  for (std::size_t j = 0; j < 3; ++j) {
    const double true_um = truth["joints"][j]["true_position_um"];
    const double error_um = truth["joints"][j]["position_error_um"];
    CHECK(std::abs(true_um - targets_um[j]) < 15.0);  // 5 +- 2 um positioning error, unseen by the encoder
    CHECK(std::abs(error_um) > 0.0);
    CHECK(truth["joints"][j]["power_state"] == "operation-enabled");
  }
}

TEST_CASE("An injected drive fault arrives as EMCY and a fault state, and a reset recovers") {
  Rig rig;
  for (auto& drive : rig.drives) drive->RequestPower(PowerTarget::kEnabled);
  rig.Run(200ms, [] {});
  REQUIRE(rig.drives[1]->operation_enabled());
  Command(rig, "fault 2 2310");
  rig.Run(100ms, [] {});
  CHECK(rig.drives[1]->fault() == DriveFault::kEmcy);
  CHECK(rig.drives[1]->last_emcy().error_code == 0x2310);
  CHECK(rig.drives[1]->power_state() == PowerState::kFault);
  CHECK_FALSE(rig.drives[0]->faulted());
  rig.drives[1]->RequestFaultReset();
  rig.Run(200ms, [] {});
  CHECK_FALSE(rig.drives[1]->faulted());
  CHECK(rig.drives[1]->operation_enabled());
}

TEST_CASE("A drive that goes silent is reported lost within the TPDO timeout") {
  Rig rig;
  rig.Run(200ms, [] {});
  // A fault here is the start-up's, not the test's (a fresh-clone CI run on the loaded 2-core VM saw one):
  // name it and the simulator's log, so that the next one tells which supervision fired.
  std::string faults;
  for (const auto& drive : rig.drives)
    faults += "node " + std::to_string(drive->config().node_id) + ": " + DriveFaultName(drive->fault()) + "; ";
  INFO(faults);
  INFO(rig.sim->Log());
  REQUIRE_FALSE(rig.network.AnyFault());
  Command(rig, "silent 3 on");
  rig.Run(300ms, [] {});
  CHECK(rig.drives[2]->fault() == DriveFault::kTpdoLost);
  CHECK_FALSE(rig.drives[0]->faulted());
}

TEST_CASE("A bus-off episode makes our bus bus-off until the restart") {
  Rig rig;
  rig.Run(100ms, [] {});
  Command(rig, "busoff 300");
  bool saw_bus_off = false;
  rig.Run(150ms, [&] { saw_bus_off |= rig.network.bus_state() == hal::CanBusState::kBusOff; });
  CHECK(saw_bus_off);
  CHECK(rig.network.AnyFault());
  rig.Run(400ms, [] {});
  CHECK(rig.network.bus_state() == hal::CanBusState::kErrorActive);
}

TEST_CASE("Drives that supervise our heartbeat keep moving with it and quick-stop by themselves without it") {
  Rig rig({}, /*supervise=*/true);
  for (auto& drive : rig.drives) drive->RequestPower(PowerTarget::kEnabled);
  rig.Run(1000ms, [&] {
    for (auto& drive : rig.drives) {
      if (drive->operation_enabled() && !drive->faulted()) (void)drive->WriteTarget(drive->target_um() + 1.0);
    }
  });
  for (std::size_t j = 0; j < 3; ++j) {
    CAPTURE(j);
    INFO("fault: " << DriveFaultName(rig.drives[j]->fault()) << "\n" << rig.sim->Log());
    CHECK_FALSE(rig.drives[j]->faulted());
    CHECK(rig.drives[j]->operation_enabled());
    CHECK(rig.drives[j]->position_actual_um() > 500.0);  // 1000 um/s while enabled
  }
  // Silence: no SYNC, RPDO or heartbeat, as if this master had died.
  std::this_thread::sleep_for(kSupervisionTime + 400ms);
  const nlohmann::json first = ReadTruth(rig.truth_path);
  std::this_thread::sleep_for(200ms);
  const nlohmann::json later = ReadTruth(rig.truth_path);
  for (std::size_t j = 0; j < 3; ++j) {
    CAPTURE(j);
    CHECK(first["joints"][j]["power_state"] == "switch-on-disabled");
    CHECK(first["joints"][j]["master_heartbeat_events"] == 1);
    CHECK(later["joints"][j]["position_actual_counts"] == first["joints"][j]["position_actual_counts"]);
  }
  // What the drives said meanwhile: EMCY 0x8130, life guard or heartbeat error, communication bit.
  const hal::TimePoint until = rig.clock.Now() + 100ms;
  while (rig.clock.Now() < until) {
    (void)rig.network.Poll(rig.clock.Now());
    std::this_thread::sleep_for(1ms);
  }
  for (std::size_t j = 0; j < 3; ++j) {
    CAPTURE(j);
    CHECK(rig.drives[j]->last_emcy().error_code == emcy_code::kLifeGuardHeartbeat);
    CHECK(rig.drives[j]->last_emcy().error_register == 0x11);
  }
}
