#include "ioct/drivers/cia402_drive.h"

#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "ioct/drivers/sdo_abort.h"
#include "ioct/hal/mock_can_bus.h"
#include "simulated_network.h"

using namespace ioct;
using namespace ioct::drivers;
using namespace std::chrono_literals;
using hal::CanFrame;

namespace {

const hal::TimePoint kStart = hal::TimePoint{} + 100s;

Cia402DriveConfig Config(std::uint8_t node = 2) {
  Cia402DriveConfig config;
  config.node_id = node;
  config.scaling.counts_per_um = 10.0;
  config.min_position_um = -1000.0;
  config.max_position_um = 1000.0;
  config.tpdo_timeout = 5ms;
  return config;
}

CanFrame Tpdo(std::uint8_t node, std::uint16_t statusword, std::int32_t counts, hal::TimePoint at) {
  CanFrame frame;
  frame.id = cob::kTpdo1 + node;
  frame.dlc = 6;
  WriteU16(&frame.data[0], statusword);
  WriteU32(&frame.data[2], static_cast<std::uint32_t>(counts));
  frame.timestamp = at;
  return frame;
}

CanFrame Heartbeat(std::uint8_t node, NmtState state, hal::TimePoint at) {
  CanFrame frame = MakeHeartbeatFrame(node, state);
  frame.timestamp = at;
  return frame;
}

}  // namespace

TEST_CASE("Cia402DriveConfig rejects values outside their ranges") {
  Cia402DriveConfig config = Config();
  config.node_id = 0;
  CHECK_THROWS_AS(Cia402Drive{config}, std::invalid_argument);
  config = Config();
  config.min_position_um = 5;
  config.max_position_um = 5;
  CHECK_THROWS_AS(Cia402Drive{config}, std::invalid_argument);
  config = Config();
  config.heartbeat_timeout = config.heartbeat_producer_time;
  CHECK_THROWS_AS(Cia402Drive{config}, std::invalid_argument);
  config = Config();
  config.scaling.counts_per_um = 0;
  CHECK_THROWS_AS(Cia402Drive{config}, std::invalid_argument);
}

TEST_CASE("Cia402Drive decodes its TPDO1 and ignores other nodes' frames") {
  Cia402Drive drive(Config(2));
  CHECK(drive.OnFrame(Tpdo(2, 0x0637, 12345, kStart)));
  CHECK_FALSE(drive.OnFrame(Tpdo(3, 0x0040, 1, kStart)));
  CHECK(drive.power_state() == PowerState::kOperationEnabled);
  CHECK(drive.position_actual_counts() == 12345);
  CHECK(drive.position_actual_um() == doctest::Approx(1234.5));
  CHECK(drive.tpdo_count() == 1);
}

TEST_CASE("Cia402Drive steps the controlword 6, 7, 15 as the drive's state advances") {
  Cia402Drive drive(Config(2));
  drive.RequestPower(PowerTarget::kEnabled);
  const std::uint16_t states[] = {0x0240, 0x0221, 0x0223, 0x0237};
  const std::uint16_t expected[] = {0x0006, 0x0007, 0x000F, 0x000F};
  for (int i = 0; i < 4; ++i) {
    (void)drive.OnFrame(Tpdo(2, states[i], 500, kStart));
    const CanFrame& rpdo = drive.PrepareRpdo();
    CHECK(rpdo.id == cob::kRpdo1 + 2);
    CHECK(rpdo.dlc == 6);
    CHECK(ReadU16(&rpdo.data[0]) == expected[i]);
    CHECK(static_cast<std::int32_t>(ReadU32(&rpdo.data[2])) == 500);  // target follows actual
  }
}

TEST_CASE("Cia402Drive accepts targets only when enabled and inside the joint range") {
  Cia402Drive drive(Config(2));
  (void)drive.OnFrame(Tpdo(2, 0x0240, 0, kStart));
  CHECK(drive.WriteTarget(10.0).code() == DriverCode::kState);
  (void)drive.OnFrame(Tpdo(2, 0x0237, 0, kStart));
  CHECK(drive.WriteTarget(std::numeric_limits<double>::quiet_NaN()).code() == DriverCode::kInvalidArgument);
  CHECK(drive.WriteTarget(1000.5).code() == DriverCode::kInvalidArgument);
  CHECK(drive.WriteTarget(-1e9).code() == DriverCode::kInvalidArgument);
  REQUIRE(drive.WriteTarget(12.34).ok());
  const CanFrame& rpdo = drive.PrepareRpdo();
  CHECK(static_cast<std::int32_t>(ReadU32(&rpdo.data[2])) == 123);
  CHECK(drive.target_um() == doctest::Approx(12.3));
}

TEST_CASE("Cia402Drive latches a drive fault and an EMCY and quick-stops until reset") {
  Cia402Drive drive(Config(2));
  drive.RequestPower(PowerTarget::kEnabled);
  (void)drive.OnFrame(Tpdo(2, 0x0237, 0, kStart));
  EmcyMessage emcy;
  emcy.node_id = 2;
  emcy.error_code = emcy_code::kOverCurrent;
  CHECK(drive.OnFrame(MakeEmcyFrame(emcy)));
  CHECK(drive.fault() == DriveFault::kEmcy);
  CHECK(drive.last_emcy().error_code == 0x2310);
  CHECK(drive.WriteTarget(1.0).code() == DriverCode::kFault);
  CHECK(ReadU16(&drive.PrepareRpdo().data[0]) == controlword::kCommandQuickStop);
  // The drive goes to fault; a reset sends the rising edge of bit 7.
  (void)drive.OnFrame(Tpdo(2, 0x0218, 0, kStart));
  drive.RequestFaultReset();
  CHECK_FALSE(drive.faulted());
  (void)drive.OnFrame(Tpdo(2, 0x0218, 0, kStart));
  CHECK_FALSE(drive.faulted());  // the fault bit lingers while the reset is pending
  CHECK(ReadU16(&drive.PrepareRpdo().data[0]) == 0x0080);
  (void)drive.OnFrame(Tpdo(2, 0x0240, 0, kStart));
  CHECK(ReadU16(&drive.PrepareRpdo().data[0]) == 0x0006);
}

TEST_CASE("Cia402Drive keeps the code of the first EMCY behind its fault until a fault reset") {
  Cia402Drive drive(Config(2));
  drive.RequestPower(PowerTarget::kEnabled);
  (void)drive.OnFrame(Tpdo(2, 0x0237, 0, kStart));
  CHECK(drive.fault_emcy_code() == 0);
  EmcyMessage emcy;
  emcy.node_id = 2;
  emcy.error_code = emcy_code::kRpdoTimeout;
  emcy.error_register = error_register::kGeneric | error_register::kCommunication;
  (void)drive.OnFrame(MakeEmcyFrame(emcy));
  emcy.error_code = emcy_code::kLifeGuardHeartbeat;  // a second error: the first one is the reason
  (void)drive.OnFrame(MakeEmcyFrame(emcy));
  emcy.error_code = emcy_code::kNoError;  // the drive's error reset (its RPDOs came back)
  emcy.error_register = 0;
  (void)drive.OnFrame(MakeEmcyFrame(emcy));
  CHECK(drive.fault() == DriveFault::kEmcy);
  CHECK(drive.last_emcy().error_code == 0x0000);
  CHECK(drive.fault_emcy_code() == 0x8250);
  drive.RequestFaultReset();
  CHECK(drive.fault_emcy_code() == 0);
  // A statusword fault latched first, its EMCY a frame later: the code is still the drive's reason.
  (void)drive.OnFrame(Tpdo(2, 0x0240, 0, kStart));  // the reset took: switch on disabled
  (void)drive.PrepareRpdo();                        // ends the pending reset
  (void)drive.OnFrame(Tpdo(2, 0x0218, 0, kStart));  // fault
  REQUIRE(drive.fault() == DriveFault::kDriveFault);
  CHECK(drive.fault_emcy_code() == 0);
  emcy.error_code = emcy_code::kOverCurrent;
  emcy.error_register = error_register::kGeneric | error_register::kCurrent;
  (void)drive.OnFrame(MakeEmcyFrame(emcy));
  CHECK(drive.fault() == DriveFault::kDriveFault);
  CHECK(drive.fault_emcy_code() == 0x2310);
}

TEST_CASE("Cia402Drive sends one fault-reset edge per request to a drive that stays in fault") {
  Cia402Drive drive(Config(2));
  drive.RequestPower(PowerTarget::kEnabled);
  (void)drive.OnFrame(Tpdo(2, 0x0218, 0, kStart));  // statusword: Fault
  REQUIRE(drive.faulted());
  drive.RequestFaultReset();
  // RPDO1 of node 2 (COB-ID 0x202): controlword 0x0080 (bit 7 rising edge), target 0 counts.
  const CanFrame& first = drive.PrepareRpdo();
  CHECK(first.id == 0x202);
  CHECK(first.dlc == 6);
  const std::uint8_t edge[6] = {0x80, 0x00, 0x00, 0x00, 0x00, 0x00};
  for (int i = 0; i < 6; ++i) CHECK(first.data[i] == edge[i]);
  for (int cycle = 0; cycle < 10; ++cycle) {
    (void)drive.OnFrame(Tpdo(2, 0x0218, 0, kStart));  // still Fault
    CAPTURE(cycle);
    CHECK(ReadU16(&drive.PrepareRpdo().data[0]) == 0x0000);  // no second edge without a new request
  }
  drive.RequestFaultReset();
  CHECK(ReadU16(&drive.PrepareRpdo().data[0]) == 0x0080);
}

TEST_CASE("Cia402Drive latches a statusword fault and a following error") {
  Cia402Drive faulty(Config(2));
  (void)faulty.OnFrame(Tpdo(2, 0x0218, 0, kStart));
  CHECK(faulty.fault() == DriveFault::kDriveFault);
  Cia402Drive lagging(Config(2));
  (void)lagging.OnFrame(Tpdo(2, 0x2237, 0, kStart));
  CHECK(lagging.fault() == DriveFault::kFollowingError);
}

TEST_CASE("Cia402Drive reports a silent drive as heartbeat lost and TPDO lost") {
  Cia402Drive drive(Config(2));
  drive.StartSupervision(kStart);
  (void)drive.OnFrame(Heartbeat(2, NmtState::kOperational, kStart + 1ms));
  (void)drive.OnFrame(Tpdo(2, 0x0237, 0, kStart + 1ms));
  drive.Update(kStart + 5ms);
  CHECK_FALSE(drive.faulted());
  drive.Update(kStart + 7ms);
  CHECK(drive.fault() == DriveFault::kTpdoLost);
  // A fault reset re-arms the supervision: the feedback that stopped before it is not a new loss, but
  // feedback that stays away after it is.
  drive.RequestFaultReset();
  drive.Update(kStart + 20ms);
  CHECK_FALSE(drive.faulted());
  (void)drive.OnFrame(Heartbeat(2, NmtState::kOperational, kStart + 21ms));
  drive.Update(kStart + 24ms);
  CHECK_FALSE(drive.faulted());
  drive.Update(kStart + 26ms);
  CHECK(drive.fault() == DriveFault::kTpdoLost);
  Cia402Drive quiet(Config(3));
  Cia402DriveConfig config = Config(3);
  config.tpdo_timeout = 10s;
  Cia402Drive heartbeat_only(config);
  heartbeat_only.StartSupervision(kStart);
  heartbeat_only.Update(kStart + 140ms);
  CHECK_FALSE(heartbeat_only.faulted());
  heartbeat_only.Update(kStart + 151ms);
  CHECK(heartbeat_only.fault() == DriveFault::kHeartbeatLost);
}

TEST_CASE("Cia402Drive takes a pre-operational heartbeat that crossed the NMT start for no fault") {
  // The controller sends NMT start and supervises at once; a heartbeat the drive sent before it took the
  // start arrives after (seen at start-up in CI: "drive on node 3 reported a fault or left operation").
  Cia402DriveConfig config = Config(2);
  config.tpdo_timeout = 10s;  // heartbeats only
  Cia402Drive drive(config);
  drive.StartSupervision(kStart);
  (void)drive.OnFrame(Heartbeat(2, NmtState::kPreOperational, kStart + 1ms));
  drive.Update(kStart + 2ms);
  CHECK_FALSE(drive.faulted());
  (void)drive.OnFrame(Heartbeat(2, NmtState::kOperational, kStart + 21ms));
  drive.Update(kStart + 22ms);
  CHECK_FALSE(drive.faulted());
  // Once it was operational, leaving it is a fault.
  (void)drive.OnFrame(Heartbeat(2, NmtState::kStopped, kStart + 41ms));
  CHECK(drive.fault() == DriveFault::kNmtState);
}

TEST_CASE("Cia402Drive reports a drive that does not become operational after the NMT start") {
  Cia402DriveConfig config = Config(2);
  config.tpdo_timeout = 10s;  // heartbeats only
  Cia402Drive drive(config);
  drive.StartSupervision(kStart);
  // Heartbeats keep coming (no heartbeat loss), but all pre-operational: the start did not take.
  for (int ms = 1; ms <= 200; ms += 20) {
    (void)drive.OnFrame(Heartbeat(2, NmtState::kPreOperational, kStart + std::chrono::milliseconds(ms)));
    drive.Update(kStart + std::chrono::milliseconds(ms));
  }
  CHECK(drive.fault() == DriveFault::kNmtState);
}

TEST_CASE("Cia402Drive reports a drive that leaves operational or reboots") {
  Cia402Drive drive(Config(2));
  drive.StartSupervision(kStart);
  (void)drive.OnFrame(Heartbeat(2, NmtState::kOperational, kStart));
  CHECK_FALSE(drive.faulted());
  (void)drive.OnFrame(Heartbeat(2, NmtState::kPreOperational, kStart + 1ms));
  CHECK(drive.fault() == DriveFault::kNmtState);
  CHECK(drive.nmt_state() == NmtState::kPreOperational);
}

TEST_CASE("Cia402Drive configures a simulated drive's PDOs, mode and heartbeat over SDO") {
  testing::SimulatedNetwork network({2});
  Cia402DriveConfig config = Config(2);
  config.map_following_error_tpdo = true;
  Cia402Drive drive(config);
  SdoClient sdo(network.bus(), network, 2);
  REQUIRE(drive.Configure(sdo).ok());
  CHECK(network.drive(0).mode() == 8);
  std::uint16_t heartbeat_ms = 0;
  REQUIRE(sdo.ReadU16({od::kHeartbeatProducerTime, 0}, heartbeat_ms).ok());
  CHECK(heartbeat_ms == 50);
  std::uint32_t window = 0;
  REQUIRE(sdo.ReadU32({od::kFollowingErrorWindow, 0}, window).ok());
  CHECK(window == 2000);  // 200 um at 10 counts/um
  CHECK(drive.power_state() == PowerState::kSwitchOnDisabled);
}

TEST_CASE("Cia402Drive::Configure refuses a device that is not a CiA 402 drive") {
  hal::MockCanBus bus;
  testing::SimulatedNetwork clock({9});
  bus.SetResponder([](const CanFrame& sent, hal::MockCanBus& b) {
    CanFrame answer;
    answer.id = cob::kSdoTx + 2;
    answer.dlc = 8;
    answer.data = {0x43, 0x00, 0x10, 0x00, 0x91, 0x01, 0x00, 0x00};  // device type 0x191 (I/O, CiA 401)
    if (sent.data[0] == 0x40) b.Inject(answer);
  });
  Cia402Drive drive(Config(2));
  SdoClient sdo(bus, clock, 2);
  const DriverStatus status = drive.Configure(sdo);
  CHECK(status.code() == DriverCode::kDevice);
  CHECK(std::string(status.message()).find("not a CiA 402 drive") != std::string::npos);
}

namespace {

// A minimal CiA 402 drive for node 2 behind a MockCanBus: answers every upload with a 4-byte value
// (device type 0x00020192, CSP in 0x6061) and every download with success, except a download to
// `refused` (index, sub), which it aborts with `abort_code`.
void ScriptDrive(hal::MockCanBus& bus, ObjectAddress refused, std::uint32_t abort_code) {
  bus.SetResponder([refused, abort_code](const CanFrame& sent, hal::MockCanBus& b) {
    if (sent.id != cob::kSdoRx + 2) return;
    CanFrame answer;
    answer.id = cob::kSdoTx + 2;
    answer.dlc = 8;
    answer.data = {0, sent.data[1], sent.data[2], sent.data[3], 0, 0, 0, 0};
    const ObjectAddress address{ReadU16(&sent.data[1]), sent.data[3]};
    if ((sent.data[0] & 0xE0) == 0x20) {  // initiate download
      if (address == refused) {
        answer.data[0] = 0x80;
        WriteU32(&answer.data[4], abort_code);
      } else {
        answer.data[0] = 0x60;
      }
    } else if (sent.data[0] == 0x40) {  // initiate upload
      answer.data[0] = 0x43;
      if (address.index == od::kDeviceType) WriteU32(&answer.data[4], od::kDeviceTypeCia402Servo);
      if (address.index == od::kModesOfOperationDisplay) {
        answer.data[0] = 0x4F;  // 1 byte
        answer.data[4] = 8;
      }
      if (address.index == od::kStatusword) answer.data[0] = 0x4B;  // 2 bytes
    } else {
      return;
    }
    b.Inject(answer);
  });
}

Cia402DriveConfig Supervised(std::uint8_t node = 2) {
  Cia402DriveConfig config = Config(node);
  config.master_node_id = 127;
  config.master_heartbeat_timeout = 100ms;
  config.abort_connection_option = AbortConnectionOption::kQuickStop;
  return config;
}

// The SDO requests to node 2 (COB-ID 0x602) for `index`, in the order sent.
std::vector<CanFrame> RequestsFor(const hal::MockCanBus& bus, std::uint16_t index) {
  std::vector<CanFrame> frames;
  for (const CanFrame& frame : bus.sent()) {
    if (frame.id == cob::kSdoRx + 2 && ReadU16(&frame.data[1]) == index) frames.push_back(frame);
  }
  return frames;
}

}  // namespace

TEST_CASE("Cia402DriveConfig checks the master supervision only when a master node id is set") {
  Cia402DriveConfig config = Supervised(2);
  CHECK_NOTHROW(Cia402Drive{config});
  config.master_node_id = 2;  // the drive itself
  CHECK_THROWS_AS(Cia402Drive{config}, std::invalid_argument);
  config = Supervised(2);
  config.master_node_id = 128;
  CHECK_THROWS_AS(Cia402Drive{config}, std::invalid_argument);
  config = Supervised(2);
  config.master_heartbeat_timeout = 0ms;
  CHECK_THROWS_AS(Cia402Drive{config}, std::invalid_argument);
  config.master_heartbeat_timeout = 65536ms;
  CHECK_THROWS_AS(Cia402Drive{config}, std::invalid_argument);
  config = Supervised(2);
  config.abort_connection_option = static_cast<AbortConnectionOption>(4);
  CHECK_THROWS_AS(Cia402Drive{config}, std::invalid_argument);
  config.master_node_id = 0;  // no supervision: the other fields are not used
  CHECK_NOTHROW(Cia402Drive{config});
}

TEST_CASE(
    "Cia402Drive::Configure writes 0x6007 = quick stop, then 0x1016:01 = node 127 / 100 ms, byte for byte") {
  hal::MockCanBus bus;
  testing::SimulatedNetwork clock({9});
  ScriptDrive(bus, {0, 0}, 0);
  Cia402Drive drive(Supervised(2));
  SdoClient sdo(bus, clock, 2);
  const DriverStatus status = drive.Configure(sdo);
  REQUIRE_MESSAGE(status.ok(), status.ToString());
  // 0x6007:00 INTEGER16 = 3: expedited download, 2 bytes indicated (0x2B).
  const std::vector<CanFrame> option = RequestsFor(bus, od::kAbortConnectionOptionCode);
  REQUIRE(option.size() == 1);
  CHECK(option[0].dlc == 8);
  CHECK(option[0].data == std::array<std::uint8_t, 8>{0x2B, 0x07, 0x60, 0x00, 0x03, 0x00, 0x00, 0x00});
  // 0x1016:01 UNSIGNED32 = 0x007F0064 (node 127 in bits 16..23, 100 ms in bits 0..15): 4 bytes (0x23).
  const std::vector<CanFrame> consumer = RequestsFor(bus, od::kConsumerHeartbeatTime);
  REQUIRE(consumer.size() == 1);
  CHECK(consumer[0].data == std::array<std::uint8_t, 8>{0x23, 0x16, 0x10, 0x01, 0x64, 0x00, 0x7F, 0x00});
  // The action is in place before the supervision starts, and both after the producer heartbeat time.
  std::size_t at_option = 0;
  std::size_t at_consumer = 0;
  std::size_t at_producer = 0;
  for (std::size_t i = 0; i < bus.sent().size(); ++i) {
    const std::uint16_t index = ReadU16(&bus.sent()[i].data[1]);
    if (index == od::kAbortConnectionOptionCode) at_option = i;
    if (index == od::kConsumerHeartbeatTime) at_consumer = i;
    if (index == od::kHeartbeatProducerTime) at_producer = i;
  }
  CHECK(at_producer < at_option);
  CHECK(at_option < at_consumer);
}

TEST_CASE("Cia402Drive without a master node id leaves 0x1016 and 0x6007 alone") {
  hal::MockCanBus bus;
  testing::SimulatedNetwork clock({9});
  ScriptDrive(bus, {0, 0}, 0);
  Cia402Drive drive(Config(2));
  SdoClient sdo(bus, clock, 2);
  REQUIRE(drive.Configure(sdo).ok());
  CHECK(RequestsFor(bus, od::kAbortConnectionOptionCode).empty());
  CHECK(RequestsFor(bus, od::kConsumerHeartbeatTime).empty());
  REQUIRE(drive.Release(sdo).ok());
  CHECK(RequestsFor(bus, od::kConsumerHeartbeatTime).empty());
}

TEST_CASE(
    "A drive that refuses its supervision objects fails the start-up naming node, object and abort code") {
  hal::MockCanBus bus;
  testing::SimulatedNetwork clock({9});
  Cia402Drive drive(Supervised(2));
  SdoClient sdo(bus, clock, 2);
  SUBCASE("0x6007 does not exist") {
    ScriptDrive(bus, {od::kAbortConnectionOptionCode, 0}, sdo_abort::kNoObject);
    const DriverStatus status = drive.Configure(sdo);
    CHECK(status.code() == DriverCode::kSdoAbort);
    CHECK(status.abort_code() == 0x06020000);
    const std::string message(status.message());
    CHECK(message ==
          "abort connection option code = 3 (quick-stop) could not be set: node 2 SDO download 0x6007:00 "
          "aborted: 0x06020000 object does not exist in the object dictionary");
    CHECK(RequestsFor(bus, od::kConsumerHeartbeatTime).empty());  // no supervision without its action
  }
  SUBCASE("0x1016:01 refused with an invalid value") {
    ScriptDrive(bus, {od::kConsumerHeartbeatTime, 1}, sdo_abort::kInvalidValue);
    const DriverStatus status = drive.Configure(sdo);
    CHECK(status.code() == DriverCode::kSdoAbort);
    CHECK(status.abort_code() == 0x06090030);
    const std::string message(status.message());
    CHECK(message.find("consumer heartbeat time = 0x007F0064 (master 127, 100 ms) could not be set") == 0);
    CHECK(message.find("node 2 SDO download 0x1016:01 aborted: 0x06090030") != std::string::npos);
  }
}

TEST_CASE("Cia402Drive::Release ends the supervision with 0x1016:01 = 0") {
  hal::MockCanBus bus;
  testing::SimulatedNetwork clock({9});
  ScriptDrive(bus, {0, 0}, 0);
  Cia402Drive drive(Supervised(2));
  SdoClient sdo(bus, clock, 2);
  REQUIRE(drive.Release(sdo).ok());
  const std::vector<CanFrame> consumer = RequestsFor(bus, od::kConsumerHeartbeatTime);
  REQUIRE(consumer.size() == 1);
  CHECK(consumer[0].data == std::array<std::uint8_t, 8>{0x23, 0x16, 0x10, 0x01, 0x00, 0x00, 0x00, 0x00});
}

TEST_CASE("Cia402Drive configures the supervision of a simulated drive, which reads it back") {
  testing::SimulatedNetwork network({2});
  Cia402Drive drive(Supervised(2));
  SdoClient sdo(network.bus(), network, 2);
  REQUIRE(drive.Configure(sdo).ok());
  std::uint32_t entry = 0;
  REQUIRE(sdo.ReadU32({od::kConsumerHeartbeatTime, 1}, entry).ok());
  CHECK(entry == 0x007F0064);
  std::int16_t option = 0;
  REQUIRE(sdo.ReadI16({od::kAbortConnectionOptionCode, 0}, option).ok());
  CHECK(option == 3);
  REQUIRE(drive.Release(sdo).ok());
  REQUIRE(sdo.ReadU32({od::kConsumerHeartbeatTime, 1}, entry).ok());
  CHECK(entry == 0);
}

namespace {

// Node 2 behind a MockCanBus that answers as ScriptDrive does (refusing `refused`), configured with
// `config` and an RPDO timeout of `rpdo_timeout`.
struct ScriptedStartUp {
  hal::MockCanBus bus;
  testing::SimulatedNetwork clock{std::vector<std::uint8_t>{9}};
  Cia402Drive drive;
  SdoClient sdo{bus, clock, 2};
  ScriptedStartUp(Cia402DriveConfig config, std::chrono::milliseconds rpdo_timeout,
                  ObjectAddress refused = {0, 0}, std::uint32_t abort_code = 0)
      : drive((config.rpdo_timeout = rpdo_timeout, config)) {
    ScriptDrive(bus, refused, abort_code);
  }
};

}  // namespace

TEST_CASE("Cia402Drive::Configure writes the RPDO1 deadline 0x1400:05 after RPDO1, byte for byte") {
  ScriptedStartUp start_up(Supervised(2), 100ms);
  const hal::MockCanBus& bus = start_up.bus;
  const DriverStatus status = start_up.drive.Configure(start_up.sdo);
  REQUIRE_MESSAGE(status.ok(), status.ToString());
  std::vector<CanFrame> timer;
  std::size_t at_timer = 0;
  std::size_t at_rpdo_valid = 0;
  std::size_t at_option = 0;
  for (std::size_t i = 0; i < bus.sent().size(); ++i) {
    const CanFrame& frame = bus.sent()[i];
    if (frame.id != cob::kSdoRx + 2) continue;
    const std::uint16_t index = ReadU16(&frame.data[1]);
    if (index == od::kAbortConnectionOptionCode) at_option = i;
    if (index == od::kRpdo1Communication && frame.data[3] == 5) {
      timer.push_back(frame);
      at_timer = i;
    }
    // The last write of 0x1400:01 validates RPDO1 (COB-ID 0x202, bit 31 clear).
    if (index == od::kRpdo1Communication && frame.data[3] == 1 && ReadU32(&frame.data[4]) == 0x202)
      at_rpdo_valid = i;
  }
  // 0x1400:05 UNSIGNED16 = 100 ms: expedited download, 2 bytes indicated (0x2B).
  REQUIRE(timer.size() == 1);
  CHECK(timer[0].data == std::array<std::uint8_t, 8>{0x2B, 0x00, 0x14, 0x05, 0x64, 0x00, 0x00, 0x00});
  CHECK(at_option < at_timer);      // the action is in place before the deadline can be armed
  CHECK(at_rpdo_valid < at_timer);  // RPDO1 configured and valid first (CiA 301 order)

  // Without it (0), 0x1400:05 is not touched: drives without the object still start.
  ScriptedStartUp plain(Supervised(2), 0ms);
  REQUIRE(plain.drive.Configure(plain.sdo).ok());
  for (const CanFrame& frame : RequestsFor(plain.bus, od::kRpdo1Communication)) CHECK(frame.data[3] != 5);
}

TEST_CASE("Cia402Drive with only an RPDO timeout writes 0x6007 and 0x1400:05, not 0x1016") {
  ScriptedStartUp start_up(Config(2), 40ms);
  hal::MockCanBus& bus = start_up.bus;
  REQUIRE(start_up.drive.Configure(start_up.sdo).ok());
  CHECK(RequestsFor(bus, od::kAbortConnectionOptionCode).size() == 1);
  CHECK(RequestsFor(bus, od::kConsumerHeartbeatTime).empty());
  bus.ClearSent();
  REQUIRE(start_up.drive.Release(start_up.sdo).ok());
  const std::vector<CanFrame> released = RequestsFor(bus, od::kRpdo1Communication);
  REQUIRE(released.size() == 1);
  CHECK(released[0].data == std::array<std::uint8_t, 8>{0x2B, 0x00, 0x14, 0x05, 0x00, 0x00, 0x00, 0x00});
  CHECK(RequestsFor(bus, od::kConsumerHeartbeatTime).empty());
}

TEST_CASE("Cia402Drive::Release ends the RPDO deadline before the heartbeat supervision") {
  ScriptedStartUp start_up(Supervised(2), 100ms);
  const hal::MockCanBus& bus = start_up.bus;
  REQUIRE(start_up.drive.Release(start_up.sdo).ok());
  REQUIRE(bus.sent().size() == 2);
  CHECK(bus.sent()[0].data == std::array<std::uint8_t, 8>{0x2B, 0x00, 0x14, 0x05, 0x00, 0x00, 0x00, 0x00});
  CHECK(bus.sent()[1].data == std::array<std::uint8_t, 8>{0x23, 0x16, 0x10, 0x01, 0x00, 0x00, 0x00, 0x00});
}

TEST_CASE("A drive that refuses 0x1400:05 fails the start-up naming the RPDO timeout and the abort code") {
  ScriptedStartUp start_up(Supervised(2), 100ms, {od::kRpdo1Communication, 5}, sdo_abort::kNoSubindex);
  const DriverStatus status = start_up.drive.Configure(start_up.sdo);
  CHECK(status.code() == DriverCode::kSdoAbort);
  CHECK(status.abort_code() == 0x06090011);
  const std::string message(status.message());
  CHECK(message.find("RPDO1 event timer (RPDO timeout) = 100 ms could not be set: node 2 SDO download "
                     "0x1400:05 aborted: 0x06090011") == 0);
}

TEST_CASE("Cia402DriveConfig accepts an RPDO timeout of 0..65535 ms") {
  Cia402DriveConfig config = Config(2);
  config.rpdo_timeout = 0ms;
  CHECK_NOTHROW(Cia402Drive{config});
  config.rpdo_timeout = 65535ms;
  CHECK_NOTHROW(Cia402Drive{config});
  config.rpdo_timeout = 65536ms;
  CHECK_THROWS_WITH_AS(Cia402Drive{config}, doctest::Contains("rpdo_timeout 65536 ms outside 0..65535"),
                       std::invalid_argument);
  config.rpdo_timeout = -1ms;
  CHECK_THROWS_AS(Cia402Drive{config}, std::invalid_argument);
  config.rpdo_timeout = 50ms;
  config.abort_connection_option = static_cast<AbortConnectionOption>(7);  // checked for the RPDO too
  CHECK_THROWS_AS(Cia402Drive{config}, std::invalid_argument);
}
