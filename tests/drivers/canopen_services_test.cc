// CiA 301 services: COB-IDs, NMT, heartbeat consumer and producer, SYNC producer, EMCY, SDO abort texts,
// statuses.
#include <doctest/doctest.h>

#include <stdexcept>
#include <string>

#include "ioct/drivers/canopen.h"
#include "ioct/drivers/cia402.h"
#include "ioct/drivers/driver_status.h"
#include "ioct/drivers/emcy.h"
#include "ioct/drivers/heartbeat_consumer.h"
#include "ioct/drivers/heartbeat_producer.h"
#include "ioct/drivers/nmt_master.h"
#include "ioct/drivers/sdo_abort.h"
#include "ioct/drivers/sync_producer.h"
#include "ioct/hal/mock_can_bus.h"

using namespace ioct;
using namespace ioct::drivers;
using namespace std::chrono_literals;

TEST_CASE("ClassifyCobId follows the predefined connection set") {
  CHECK(ClassifyCobId(0x000).function == CobFunction::kNmt);
  CHECK(ClassifyCobId(0x080).function == CobFunction::kSync);
  CHECK(ClassifyCobId(0x085).function == CobFunction::kEmcy);
  CHECK(ClassifyCobId(0x085).node_id == 5);
  CHECK(ClassifyCobId(0x2A3).function == CobFunction::kTpdo);
  CHECK(ClassifyCobId(0x2A3).pdo_number == 2);
  CHECK(ClassifyCobId(0x50F).function == CobFunction::kRpdo);
  CHECK(ClassifyCobId(0x50F).pdo_number == 4);
  CHECK(ClassifyCobId(0x5FF).function == CobFunction::kSdoResponse);
  CHECK(ClassifyCobId(0x601).function == CobFunction::kSdoRequest);
  CHECK(ClassifyCobId(0x77F).function == CobFunction::kHeartbeat);
  CHECK(ClassifyCobId(0x700).function == CobFunction::kOther);
  CHECK(ClassifyCobId(0x7E5).function == CobFunction::kOther);
}

TEST_CASE("NMT frames and heartbeat states encode as CiA 301 says") {
  const hal::CanFrame start = MakeNmtFrame(NmtCommand::kStart, 3);
  CHECK(start.id == 0);
  CHECK(start.dlc == 2);
  CHECK(start.data[0] == 0x01);
  CHECK(start.data[1] == 3);
  CHECK(NmtStateFromByte(0x05) == NmtState::kOperational);
  CHECK(NmtStateFromByte(0x85) == NmtState::kOperational);
  CHECK(NmtStateFromByte(0x7F) == NmtState::kPreOperational);
  CHECK_FALSE(NmtStateFromByte(0x33).has_value());
  hal::MockCanBus bus;
  NmtMaster nmt(bus);
  REQUIRE(nmt.Send(NmtCommand::kResetNode, 0).ok());
  CHECK(bus.sent().back().data[0] == 0x81);
  CHECK(nmt.Send(NmtCommand::kStart, 200).code() == DriverCode::kInvalidArgument);
  bus.FailNextSends(1);
  CHECK(nmt.Send(NmtCommand::kStart, 1).code() == DriverCode::kBus);
}

TEST_CASE("HeartbeatConsumer expires after its timeout and notices a reboot") {
  const hal::TimePoint t0 = hal::TimePoint{} + 1s;
  HeartbeatConsumer consumer(100ms);
  CHECK_FALSE(consumer.Expired(t0 + 1h));  // not armed
  consumer.Arm(t0);
  CHECK_FALSE(consumer.Expired(t0 + 100ms));
  CHECK(consumer.Expired(t0 + 101ms));
  consumer.OnHeartbeat(NmtState::kOperational, t0 + 90ms);
  CHECK_FALSE(consumer.Expired(t0 + 180ms));
  CHECK(consumer.state() == NmtState::kOperational);
  consumer.OnHeartbeat(NmtState::kBootUp, t0 + 200ms);
  CHECK(consumer.restarted());
  CHECK_THROWS_AS(HeartbeatConsumer(0us), std::invalid_argument);
}

TEST_CASE("HeartbeatProducer sends 0x700 + node with its NMT state on a fixed grid, without bursts") {
  hal::MockCanBus bus;
  HeartbeatProducer producer(bus, 127, 20ms);
  const hal::TimePoint t0 = hal::TimePoint{} + 1s;
  REQUIRE(producer.Poll(t0).ok());  // the first call sends at once
  REQUIRE(bus.sent().size() == 1);
  CHECK(bus.sent()[0].id == 0x77F);
  CHECK(bus.sent()[0].dlc == 1);
  CHECK(bus.sent()[0].data[0] == 0x05);  // operational
  for (auto t = 1ms; t <= 100ms; t += 1ms) REQUIRE(producer.Poll(t0 + t).ok());
  CHECK(producer.sent() == 6);  // t0, +20, +40, +60, +80, +100 ms
  CHECK(producer.last_sent() == t0 + 100ms);
  // A call 2 ms late keeps the grid: the next one is due at +140 ms, not +142 ms.
  REQUIRE(producer.Poll(t0 + 122ms).ok());
  REQUIRE(producer.Poll(t0 + 139ms).ok());
  CHECK(producer.sent() == 7);
  REQUIRE(producer.Poll(t0 + 140ms).ok());
  CHECK(producer.sent() == 8);
  // After a 300 ms stall: one heartbeat, and the grid restarts from then.
  REQUIRE(producer.Poll(t0 + 440ms).ok());
  REQUIRE(producer.Poll(t0 + 441ms).ok());
  CHECK(producer.sent() == 9);
  REQUIRE(producer.Poll(t0 + 460ms).ok());
  CHECK(producer.sent() == 10);
  // A refused send is retried at the next call.
  bus.FailNextSends(1);
  CHECK(producer.Poll(t0 + 480ms).code() == DriverCode::kBus);
  REQUIRE(producer.Poll(t0 + 481ms).ok());
  CHECK(producer.sent() == 11);
  CHECK(producer.last_sent() == t0 + 481ms);
  HeartbeatProducer pre_operational(bus, 5, 100ms, NmtState::kPreOperational);
  REQUIRE(pre_operational.Poll(t0).ok());
  CHECK(bus.sent().back().id == 0x705);
  CHECK(bus.sent().back().data[0] == 0x7F);
  CHECK_THROWS_AS(HeartbeatProducer(bus, 0, 20ms), std::invalid_argument);
  CHECK_THROWS_AS(HeartbeatProducer(bus, 128, 20ms), std::invalid_argument);
  CHECK_THROWS_AS(HeartbeatProducer(bus, 1, 0ms), std::invalid_argument);
  CHECK_THROWS_AS(HeartbeatProducer(bus, 1, 65536ms), std::invalid_argument);
}

TEST_CASE("A consumer heartbeat time entry packs the producer's node id above the time in ms") {
  static_assert(ConsumerHeartbeatEntry(127, 100) == 0x007F0064);
  static_assert(ConsumerHeartbeatEntry(1, 65535) == 0x0001FFFF);
  CHECK(ConsumerHeartbeatNode(0x007F0064) == 127);
  CHECK(ConsumerHeartbeatTimeMs(0x007F0064) == 100);
  CHECK(std::string(AbortConnectionOptionName(3)) == "quick-stop");
  CHECK(std::string(AbortConnectionOptionName(1)) == "fault-signal");
  CHECK(std::string(AbortConnectionOptionName(-2)) == "manufacturer-specific");
  CHECK(std::string(AbortConnectionOptionName(9)) == "reserved");
}

TEST_CASE("SyncProducer sends SYNC with and without a counter") {
  hal::MockCanBus bus;
  SyncProducer plain(bus);
  REQUIRE(plain.Send().ok());
  CHECK(bus.sent().back().id == 0x80);
  CHECK(bus.sent().back().dlc == 0);
  SyncProducer counting(bus, 3);
  for (int i = 0; i < 4; ++i) REQUIRE(counting.Send().ok());
  CHECK(bus.sent()[1].data[0] == 1);
  CHECK(bus.sent()[3].data[0] == 3);
  CHECK(bus.sent()[4].data[0] == 1);  // wrapped
  CHECK_THROWS_AS(SyncProducer(bus, 1), std::invalid_argument);
  CHECK_THROWS_AS(SyncProducer(bus, 241), std::invalid_argument);
}

TEST_CASE("EMCY frames decode with their error code text") {
  EmcyMessage message;
  message.node_id = 9;
  message.error_code = emcy_code::kFollowingError;
  message.error_register = 0x21;
  message.manufacturer = {1, 2, 3, 4, 5};
  const hal::CanFrame frame = MakeEmcyFrame(message);
  CHECK(frame.id == 0x89);
  const auto decoded = DecodeEmcy(frame);
  REQUIRE(decoded.has_value());
  CHECK(decoded->error_code == 0x8611);
  CHECK(decoded->error_register == 0x21);
  CHECK(decoded->manufacturer[4] == 5);
  CHECK(std::string(EmcyCodeText(0x8611)) == "following error");
  CHECK(std::string(EmcyCodeText(0x4321)) == "temperature");
  CHECK(std::string(EmcyCodeText(0xFF01)) == "device specific");
  hal::CanFrame sync = MakeSyncFrame();
  CHECK_FALSE(DecodeEmcy(sync).has_value());
}

TEST_CASE("SDO abort codes have the CiA 301 texts") {
  CHECK(std::string(SdoAbortText(0x06020000)) == "object does not exist in the object dictionary");
  CHECK(std::string(SdoAbortText(0x06010002)) == "attempt to write a read only object");
  CHECK(std::string(SdoAbortText(0x05040000)) == "SDO protocol timed out");
  CHECK(std::string(SdoAbortText(0x12345678)) == "unknown abort code");
  const DriverStatus status = DriverStatus::SdoAbort(3, "upload", 0x2000, 0, 0x06020000);
  CHECK(status.abort_code() == 0x06020000);
  CHECK(status.ToString() ==
        "sdo-abort: node 3 SDO upload 0x2000:00 aborted: 0x06020000 object does not exist in the object "
        "dictionary");
  const DriverStatus hal_timeout = DriverStatus::FromHal(hal::HalStatus(hal::HalCode::kTimeout, "x"), "ctx");
  CHECK(hal_timeout.code() == DriverCode::kTimeout);
}
