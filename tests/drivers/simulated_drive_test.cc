// The drive simulator's supervision of its master (tools/drive_sim/simulated_drive.cc): the consumer
// heartbeat time 0x1016 (CiA 301) and the abort connection option code 0x6007 (CiA 402) as objects, and
// what a drive does when its master's heartbeat stops. Deterministic: SimulatedNetwork's 1 ms grid.
#include "simulated_drive.h"

#include <doctest/doctest.h>

#include <cmath>
#include <optional>
#include <vector>

#include "ioct/drivers/cia402_sdo.h"
#include "ioct/drivers/emcy.h"
#include "ioct/drivers/heartbeat_producer.h"
#include "ioct/drivers/sdo_abort.h"
#include "ioct/drivers/sdo_client.h"
#include "simulated_network.h"

using namespace ioct;
using namespace ioct::drivers;
using namespace std::chrono_literals;
using hal::CanFrame;

namespace {

constexpr std::uint8_t kNode = 2;
constexpr std::uint8_t kMaster = 127;

CanFrame Request(std::array<std::uint8_t, 8> bytes) {
  CanFrame frame;
  frame.id = cob::kSdoRx + kNode;
  frame.dlc = 8;
  frame.data = bytes;
  return frame;
}

// Sends one raw SDO request and returns the drive's answer (the first SDO response queued).
std::optional<CanFrame> Exchange(testing::SimulatedNetwork& sim, const CanFrame& request) {
  sim.Drain();
  REQUIRE(sim.bus().Send(request).ok());
  CanFrame frame;
  while (sim.bus().Receive(frame, 0us).ok()) {
    if (frame.id == cob::kSdoTx + kNode) return frame;
  }
  return std::nullopt;
}

// The EMCY frames of the node queued on the bus (other frames are dropped).
std::vector<EmcyMessage> TakeEmcys(testing::SimulatedNetwork& sim) {
  std::vector<EmcyMessage> emcys;
  CanFrame frame;
  while (sim.bus().Receive(frame, 0us).ok()) {
    if (frame.id == cob::kEmcy + kNode) emcys.push_back(*DecodeEmcy(frame));
  }
  return emcys;
}

// A drive in profile position mode, enabled, on a move of 2000 um at 1000 um/s (2 s), its master
// producing heartbeats every 20 ms through the SDO client's waits and Beat().
struct MovingDrive {
  testing::SimulatedNetwork sim{std::vector<std::uint8_t>{kNode}};
  SdoClient sdo{sim.bus(), sim, kNode};
  HeartbeatProducer master{sim.bus(), kMaster, 20ms};

  explicit MovingDrive(std::optional<std::int16_t> abort_option, bool supervise = true) {
    sdo.SetWaitHandler([this](hal::TimePoint now) { (void)master.Poll(now); }, 5ms);
    REQUIRE(sdo.WriteI8({od::kModesOfOperation, 0}, 1).ok());
    REQUIRE(sdo.WriteU32({od::kProfileVelocity, 0}, 10'000).ok());  // counts/s: 1000 um/s
    if (abort_option) REQUIRE(sdo.WriteI16({od::kAbortConnectionOptionCode, 0}, *abort_option).ok());
    if (supervise)
      REQUIRE(sdo.WriteU32({od::kConsumerHeartbeatTime, 1}, ConsumerHeartbeatEntry(kMaster, 100)).ok());
    REQUIRE(DrivePowerTo(sdo, sim, PowerTarget::kEnabled, false, 1000ms).ok());
    REQUIRE(sdo.WriteU32({od::kTargetPosition, 0}, 20'000).ok());
    REQUIRE(sdo.WriteU16({od::kControlword, 0}, 0x001F).ok());  // new set-point, absolute
    REQUIRE(sdo.WriteU16({od::kControlword, 0}, 0x000F).ok());
  }
  // `duration` on the 1 ms grid, the master's heartbeat going on.
  void Beat(std::chrono::milliseconds duration) {
    for (auto t = 0ms; t < duration; t += 1ms) {
      (void)master.Poll(sim.Now());
      sim.Advance(1ms);
    }
  }
  double position_um() { return sim.drive(0).position_actual_counts() / 10.0; }
};

}  // namespace

TEST_CASE("The simulated drive's 0x1016 and 0x6007 have the CiA 301 / 402 types, defaults and access") {
  testing::SimulatedNetwork sim({kNode});
  SdoClient sdo(sim.bus(), sim, kNode);
  std::uint8_t entries = 0;
  REQUIRE(sdo.ReadU8({od::kConsumerHeartbeatTime, 0}, entries).ok());  // UNSIGNED8, one entry
  CHECK(entries == 1);
  std::uint32_t entry = 0xFFFFFFFF;
  REQUIRE(sdo.ReadU32({od::kConsumerHeartbeatTime, 1}, entry).ok());  // UNSIGNED32
  CHECK(entry == 0);                                                  // not used: no supervision
  std::int16_t option = 0;
  REQUIRE(sdo.ReadI16({od::kAbortConnectionOptionCode, 0}, option).ok());  // INTEGER16
  CHECK(option == 1);

  REQUIRE(sdo.WriteU32({od::kConsumerHeartbeatTime, 1}, ConsumerHeartbeatEntry(kMaster, 100)).ok());
  REQUIRE(sdo.ReadU32({od::kConsumerHeartbeatTime, 1}, entry).ok());
  CHECK(entry == 0x007F0064);
  for (std::int16_t code = 0; code <= 3; ++code) {
    CAPTURE(code);
    REQUIRE(sdo.WriteI16({od::kAbortConnectionOptionCode, 0}, code).ok());
    REQUIRE(sdo.ReadI16({od::kAbortConnectionOptionCode, 0}, option).ok());
    CHECK(option == code);
  }

  CHECK(sdo.WriteU8({od::kConsumerHeartbeatTime, 0}, 2).abort_code() == sdo_abort::kReadOnly);
  CHECK(sdo.WriteU32({od::kConsumerHeartbeatTime, 2}, 0).abort_code() == sdo_abort::kNoSubindex);
  CHECK(sdo.WriteU16({od::kConsumerHeartbeatTime, 1}, 100).abort_code() == sdo_abort::kLengthTooLow);
  CHECK(sdo.WriteU32({od::kConsumerHeartbeatTime, 1}, 0x017F0064).abort_code() == sdo_abort::kInvalidValue);
  CHECK(sdo.WriteU32({od::kAbortConnectionOptionCode, 0}, 3).abort_code() == sdo_abort::kLengthTooHigh);
  CHECK(sdo.WriteU8({od::kAbortConnectionOptionCode, 0}, 3).abort_code() == sdo_abort::kLengthTooLow);
  CHECK(sdo.WriteI16({od::kAbortConnectionOptionCode, 0}, 4).abort_code() == sdo_abort::kValueTooHigh);
  CHECK(sdo.WriteI16({od::kAbortConnectionOptionCode, 0}, -1).abort_code() == sdo_abort::kInvalidValue);
  REQUIRE(sdo.ReadI16({od::kAbortConnectionOptionCode, 0}, option).ok());
  CHECK(option == 3);  // refused writes change nothing
}

TEST_CASE("The simulated drive answers SDO requests for 0x1016 and 0x6007 byte for byte") {
  testing::SimulatedNetwork sim({kNode});
  // Expedited download of 4 bytes to 0x1016:01 = 0x007F0064 (node 127, 100 ms); initiate download response.
  auto answer = Exchange(sim, Request({0x23, 0x16, 0x10, 0x01, 0x64, 0x00, 0x7F, 0x00}));
  REQUIRE(answer);
  CHECK(answer->id == 0x582);
  CHECK(answer->data == std::array<std::uint8_t, 8>{0x60, 0x16, 0x10, 0x01, 0, 0, 0, 0});
  // Upload 0x1016:01: expedited, 4 bytes (0x43).
  answer = Exchange(sim, Request({0x40, 0x16, 0x10, 0x01, 0, 0, 0, 0}));
  REQUIRE(answer);
  CHECK(answer->data == std::array<std::uint8_t, 8>{0x43, 0x16, 0x10, 0x01, 0x64, 0x00, 0x7F, 0x00});
  // Two bytes to the UNSIGNED32: abort 0x06070013 (length too low).
  answer = Exchange(sim, Request({0x2B, 0x16, 0x10, 0x01, 0x64, 0x00, 0, 0}));
  REQUIRE(answer);
  CHECK(answer->data == std::array<std::uint8_t, 8>{0x80, 0x16, 0x10, 0x01, 0x13, 0x00, 0x07, 0x06});
  // 0x6007 = 3 (quick stop), 2 bytes (0x2B); upload gives 2 bytes (0x4B).
  answer = Exchange(sim, Request({0x2B, 0x07, 0x60, 0x00, 0x03, 0x00, 0, 0}));
  REQUIRE(answer);
  CHECK(answer->data == std::array<std::uint8_t, 8>{0x60, 0x07, 0x60, 0x00, 0, 0, 0, 0});
  answer = Exchange(sim, Request({0x40, 0x07, 0x60, 0x00, 0, 0, 0, 0}));
  REQUIRE(answer);
  CHECK(answer->data == std::array<std::uint8_t, 8>{0x4B, 0x07, 0x60, 0x00, 0x03, 0x00, 0, 0});
  // Four bytes to the INTEGER16: abort 0x06070012 (length too high).
  answer = Exchange(sim, Request({0x23, 0x07, 0x60, 0x00, 0x03, 0x00, 0, 0}));
  REQUIRE(answer);
  CHECK(answer->data == std::array<std::uint8_t, 8>{0x80, 0x07, 0x60, 0x00, 0x12, 0x00, 0x07, 0x06});
}

TEST_CASE("A silent master makes a moving simulated drive quick-stop on its own within the consumer time") {
  MovingDrive drive(3);
  drive.Beat(300ms);
  tools::SimulatedDrive& sim_drive = drive.sim.drive(0);
  REQUIRE(sim_drive.power_state() == PowerState::kOperationEnabled);
  CHECK(sim_drive.heartbeat_events() == 0);
  const double moving_um = drive.position_um();
  CHECK(moving_um > 100.0);  // on its way to 2000 um
  (void)TakeEmcys(drive.sim);

  // The master falls silent: no heartbeat after its last one.
  const hal::TimePoint last_heartbeat = drive.master.last_sent();
  int steps = 0;
  while (sim_drive.power_state() == PowerState::kOperationEnabled && steps < 1000) {
    drive.sim.Advance(1ms);
    ++steps;
  }
  const auto reacted = drive.sim.Now() - last_heartbeat;
  CHECK(reacted > 100ms);
  CHECK(reacted <= 102ms);  // the 1 ms step grid
  CHECK(sim_drive.power_state() == PowerState::kQuickStopActive);
  CHECK(sim_drive.heartbeat_events() == 1);
  CHECK(sim_drive.communication_error());
  const std::vector<EmcyMessage> emcys = TakeEmcys(drive.sim);
  REQUIRE(emcys.size() == 1);
  CHECK(emcys[0].error_code == emcy_code::kLifeGuardHeartbeat);  // 0x8130
  CHECK(emcys[0].error_register == (error_register::kGeneric | error_register::kCommunication));

  // Quick stop (0x605A = 2): the stage stops, then the drive goes to switch on disabled and stays put.
  drive.sim.Advance(100ms);
  CHECK(sim_drive.power_state() == PowerState::kSwitchOnDisabled);
  const double stopped_um = drive.position_um();
  drive.sim.Advance(1000ms);
  CHECK(drive.position_um() == stopped_um);
  // 1000 um/s for at most 102 ms, then the halt ramp (50 um at 10000 um/s^2): far short of 2000 um.
  CHECK(stopped_um < moving_um + 200.0);
  std::uint8_t error_register_value = 0;
  SdoClient quiet(drive.sim.bus(), drive.sim, kNode);  // drive.sdo would send the master's heartbeat
  REQUIRE(quiet.ReadU8({od::kErrorRegister, 0}, error_register_value).ok());
  CHECK(error_register_value == 0x11);
}

TEST_CASE("With its master's heartbeats a supervised simulated drive finishes its move") {
  MovingDrive drive(3);
  drive.Beat(2500ms);
  tools::SimulatedDrive& sim_drive = drive.sim.drive(0);
  CHECK(sim_drive.power_state() == PowerState::kOperationEnabled);
  CHECK(sim_drive.heartbeat_events() == 0);
  CHECK(std::abs(drive.position_um() - 2000.0) <= 2.0);
  CHECK(TakeEmcys(drive.sim).empty());
}

TEST_CASE(
    "Without 0x1016 written, or before the master's first heartbeat, a simulated drive is not supervised") {
  SUBCASE("no consumer heartbeat time: a master that sends no heartbeat (bring-up tools) is fine") {
    MovingDrive drive(3, /*supervise=*/false);
    drive.sim.Advance(2500ms);  // no heartbeat at all
    CHECK(drive.sim.drive(0).power_state() == PowerState::kOperationEnabled);
    CHECK(drive.sim.drive(0).heartbeat_events() == 0);
    CHECK(std::abs(drive.position_um() - 2000.0) <= 2.0);
  }
  SUBCASE("0x1016 written, but monitoring starts only with the first heartbeat after the write") {
    testing::SimulatedNetwork sim({kNode});
    SdoClient sdo(sim.bus(), sim, kNode);
    REQUIRE(sdo.WriteU32({od::kConsumerHeartbeatTime, 1}, ConsumerHeartbeatEntry(kMaster, 100)).ok());
    REQUIRE(DrivePowerTo(sdo, sim, PowerTarget::kEnabled, false, 1000ms).ok());
    sim.Advance(500ms);
    CHECK(sim.drive(0).power_state() == PowerState::kOperationEnabled);
    HeartbeatProducer other(sim.bus(), 126, 20ms);  // another node's heartbeat does not start it
    (void)other.Poll(sim.Now());
    sim.Advance(500ms);
    CHECK(sim.drive(0).power_state() == PowerState::kOperationEnabled);
    HeartbeatProducer master(sim.bus(), kMaster, 20ms);
    (void)master.Poll(sim.Now());
    sim.Advance(100ms);
    CHECK(sim.drive(0).power_state() == PowerState::kOperationEnabled);
    sim.Advance(2ms);
    CHECK(sim.drive(0).heartbeat_events() == 1);
  }
}

TEST_CASE("The abort connection option code decides what a simulated drive does on a heartbeat event") {
  SUBCASE("1: fault signal, EMCY 0x8130 once and Fault until a fault reset") {
    MovingDrive drive(1);
    drive.Beat(200ms);
    (void)TakeEmcys(drive.sim);
    drive.sim.Advance(150ms);
    CHECK(drive.sim.drive(0).power_state() == PowerState::kFault);
    const std::vector<EmcyMessage> emcys = TakeEmcys(drive.sim);
    REQUIRE(emcys.size() == 1);
    CHECK(emcys[0].error_code == 0x8130);
    CHECK(emcys[0].error_register == 0x11);
    std::uint16_t error_code = 0;
    REQUIRE(drive.sdo.ReadU16({od::kErrorCode, 0}, error_code).ok());
    CHECK(error_code == 0x8130);
  }
  SUBCASE("2: disable voltage, at once") {
    MovingDrive drive(2);
    drive.Beat(200ms);
    drive.sim.Advance(110ms);
    CHECK(drive.sim.drive(0).power_state() == PowerState::kSwitchOnDisabled);
    CHECK(drive.sim.drive(0).heartbeat_events() == 1);
  }
  SUBCASE("0: no action, only the EMCY") {
    MovingDrive drive(0);
    drive.Beat(200ms);
    (void)TakeEmcys(drive.sim);
    drive.sim.Advance(150ms);
    CHECK(drive.sim.drive(0).power_state() == PowerState::kOperationEnabled);
    const std::vector<EmcyMessage> emcys = TakeEmcys(drive.sim);
    REQUIRE(emcys.size() == 1);
    CHECK(emcys[0].error_code == 0x8130);
  }
}

TEST_CASE("The master's heartbeat coming back clears the communication error with an EMCY error reset") {
  MovingDrive drive(3);
  drive.Beat(200ms);
  drive.sim.Advance(200ms);
  REQUIRE(drive.sim.drive(0).communication_error());
  (void)TakeEmcys(drive.sim);
  drive.Beat(50ms);
  CHECK_FALSE(drive.sim.drive(0).communication_error());
  const std::vector<EmcyMessage> emcys = TakeEmcys(drive.sim);
  REQUIRE(emcys.size() == 1);
  CHECK(emcys[0].error_code == emcy_code::kNoError);
  CHECK(emcys[0].error_register == 0x00);
  // Supervision runs again from that heartbeat on: a second silence is a second event.
  drive.sim.Advance(200ms);
  CHECK(drive.sim.drive(0).heartbeat_events() == 2);
}

TEST_CASE("NMT reset communication returns 0x1016 to not used and keeps 0x6007") {
  testing::SimulatedNetwork sim({kNode});
  SdoClient sdo(sim.bus(), sim, kNode);
  REQUIRE(sdo.WriteU32({od::kConsumerHeartbeatTime, 1}, ConsumerHeartbeatEntry(kMaster, 100)).ok());
  REQUIRE(sdo.WriteI16({od::kAbortConnectionOptionCode, 0}, 3).ok());
  REQUIRE(sim.bus().Send(MakeNmtFrame(NmtCommand::kResetCommunication, kNode)).ok());
  std::uint32_t entry = 1;
  REQUIRE(sdo.ReadU32({od::kConsumerHeartbeatTime, 1}, entry).ok());
  CHECK(entry == 0);
  std::int16_t option = 0;
  REQUIRE(sdo.ReadI16({od::kAbortConnectionOptionCode, 0}, option).ok());
  CHECK(option == 3);
}

// ---- RPDO deadline (CiA 301 event timer of a receive PDO, 0x1400:05) ----

namespace {

// RPDO1 of node kNode with the default mapping (controlword 0x6040, target 0x607A), event-driven.
CanFrame Rpdo1(std::uint16_t controlword, std::int32_t target_counts = 0) {
  CanFrame frame;
  frame.id = cob::kRpdo1 + kNode;
  frame.dlc = 6;
  WriteU16(&frame.data[0], controlword);
  WriteU32(&frame.data[2], static_cast<std::uint32_t>(target_counts));
  return frame;
}

// A drive operational and enabled through its RPDO1 (one every 1 ms), the RPDO deadline at
// `deadline_ms` (written before the first RPDO), the abort connection option at `abort_option`.
struct RpdoDrive {
  testing::SimulatedNetwork sim{std::vector<std::uint8_t>{kNode}};
  SdoClient sdo{sim.bus(), sim, kNode};

  RpdoDrive(std::uint16_t deadline_ms, std::int16_t abort_option) {
    REQUIRE(sdo.WriteI16({od::kAbortConnectionOptionCode, 0}, abort_option).ok());
    REQUIRE(sdo.WriteU16({od::kRpdo1Communication, od::kPdoEventTimerSub}, deadline_ms).ok());
    REQUIRE(sim.bus().Send(MakeNmtFrame(NmtCommand::kStart, kNode)).ok());
    for (const std::uint16_t controlword : {0x0006, 0x0007, 0x000F}) {
      REQUIRE(sim.bus().Send(Rpdo1(controlword)).ok());
      sim.Advance(1ms);
    }
    REQUIRE(sim.drive(0).power_state() == PowerState::kOperationEnabled);
  }
  // `duration` on the 1 ms grid with one RPDO1 (enable operation) per step.
  void Feed(std::chrono::milliseconds duration) {
    for (auto t = 0ms; t < duration; t += 1ms) {
      REQUIRE(sim.bus().Send(Rpdo1(0x000F)).ok());
      last_rpdo = sim.Now();
      sim.Advance(1ms);
    }
  }
  hal::TimePoint last_rpdo{};
};

}  // namespace

TEST_CASE("The simulated drive's RPDO event timer 0x1400:05 is an UNSIGNED16, 0 by default, byte for byte") {
  testing::SimulatedNetwork sim({kNode});
  SdoClient sdo(sim.bus(), sim, kNode);
  std::uint8_t highest = 0;
  REQUIRE(sdo.ReadU8({od::kRpdo1Communication, 0}, highest).ok());
  CHECK(highest == 5);  // highest sub-index supported
  std::uint16_t timer = 0xFFFF;
  REQUIRE(sdo.ReadU16({od::kRpdo1Communication, od::kPdoEventTimerSub}, timer).ok());
  CHECK(timer == 0);  // not monitored
  CHECK(sdo.WriteU32({od::kRpdo1Communication, od::kPdoEventTimerSub}, 100).abort_code() ==
        sdo_abort::kLengthTooHigh);
  // Expedited download of 2 bytes (0x2B) to 0x1400:05 = 100 ms; upload answers 2 bytes (0x4B).
  auto answer = Exchange(sim, Request({0x2B, 0x00, 0x14, 0x05, 0x64, 0x00, 0, 0}));
  REQUIRE(answer);
  CHECK(answer->data == std::array<std::uint8_t, 8>{0x60, 0x00, 0x14, 0x05, 0, 0, 0, 0});
  answer = Exchange(sim, Request({0x40, 0x00, 0x14, 0x05, 0, 0, 0, 0}));
  REQUIRE(answer);
  CHECK(answer->data == std::array<std::uint8_t, 8>{0x4B, 0x00, 0x14, 0x05, 0x64, 0x00, 0, 0});
}

TEST_CASE(
    "A simulated drive whose RPDOs stop quick-stops on its own after the event timer, with EMCY 0x8250") {
  RpdoDrive drive(50, 3);
  drive.Feed(300ms);
  tools::SimulatedDrive& sim_drive = drive.sim.drive(0);
  REQUIRE(sim_drive.power_state() == PowerState::kOperationEnabled);
  CHECK(sim_drive.rpdo_timeouts() == 0);  // one RPDO per ms: well within the deadline
  (void)TakeEmcys(drive.sim);

  int steps = 0;
  while (sim_drive.power_state() == PowerState::kOperationEnabled && steps < 1000) {
    drive.sim.Advance(1ms);
    ++steps;
  }
  const auto reacted = drive.sim.Now() - drive.last_rpdo;
  CHECK(reacted > 50ms);
  CHECK(reacted <= 52ms);  // the 1 ms step grid
  CHECK(sim_drive.power_state() == PowerState::kQuickStopActive);
  CHECK(sim_drive.rpdo_timeouts() == 1);
  CHECK(sim_drive.heartbeat_events() == 0);
  CHECK(sim_drive.communication_error());
  std::vector<EmcyMessage> emcys = TakeEmcys(drive.sim);
  REQUIRE(emcys.size() == 1);
  CHECK(emcys[0].error_code == emcy_code::kRpdoTimeout);  // 0x8250
  CHECK(emcys[0].error_register == (error_register::kGeneric | error_register::kCommunication));
  drive.sim.Advance(100ms);
  CHECK(sim_drive.power_state() == PowerState::kSwitchOnDisabled);
  CHECK(sim_drive.rpdo_timeouts() == 1);  // one event, then the deadline waits for the next RPDO

  // The RPDO coming back clears the error (EMCY 0x0000) and re-arms the deadline.
  drive.Feed(10ms);
  CHECK_FALSE(sim_drive.communication_error());
  emcys = TakeEmcys(drive.sim);
  REQUIRE(emcys.size() == 1);
  CHECK(emcys[0].error_code == emcy_code::kNoError);
  CHECK(emcys[0].error_register == 0x00);
  drive.sim.Advance(60ms);
  CHECK(sim_drive.rpdo_timeouts() == 2);
}

TEST_CASE("The RPDO deadline follows 0x6007, is off at 0, and only runs in NMT operational") {
  SUBCASE("1: fault signal, with error code 0x8250") {
    RpdoDrive drive(50, 1);
    drive.Feed(100ms);
    drive.sim.Advance(80ms);
    CHECK(drive.sim.drive(0).power_state() == PowerState::kFault);
    std::uint16_t error_code = 0;
    REQUIRE(drive.sdo.ReadU16({od::kErrorCode, 0}, error_code).ok());
    CHECK(error_code == 0x8250);
  }
  SUBCASE("0x1400:05 = 0: no deadline, the drive holds operation enabled without RPDOs") {
    RpdoDrive drive(0, 3);
    drive.Feed(100ms);
    drive.sim.Advance(1000ms);
    CHECK(drive.sim.drive(0).power_state() == PowerState::kOperationEnabled);
    CHECK(drive.sim.drive(0).rpdo_timeouts() == 0);
  }
  SUBCASE("written again: disarmed until the next RPDO") {
    RpdoDrive drive(50, 3);
    drive.Feed(100ms);
    REQUIRE(drive.sdo.WriteU16({od::kRpdo1Communication, od::kPdoEventTimerSub}, 50).ok());
    drive.sim.Advance(500ms);
    CHECK(drive.sim.drive(0).rpdo_timeouts() == 0);
    CHECK(drive.sim.drive(0).power_state() == PowerState::kOperationEnabled);
  }
  SUBCASE("pre-operational: no PDOs, no deadline") {
    RpdoDrive drive(50, 3);
    drive.Feed(100ms);
    REQUIRE(drive.sim.bus().Send(MakeNmtFrame(NmtCommand::kEnterPreOperational, kNode)).ok());
    drive.sim.Advance(500ms);
    CHECK(drive.sim.drive(0).rpdo_timeouts() == 0);
  }
}
