#include "ioct/drivers/sdo_client.h"

#include <doctest/doctest.h>

#include <stdexcept>
#include <string>

#include "ioct/drivers/cia402.h"
#include "ioct/drivers/sdo_abort.h"
#include "ioct/hal/mock_can_bus.h"
#include "ioct/hal/mock_clock.h"
#include "simulated_network.h"

using namespace ioct;
using namespace ioct::drivers;
using hal::CanFrame;

namespace {

CanFrame Response(std::uint8_t node, std::array<std::uint8_t, 8> bytes) {
  CanFrame frame;
  frame.id = cob::kSdoTx + node;
  frame.dlc = 8;
  frame.data = bytes;
  return frame;
}

}  // namespace

TEST_CASE("SdoClient reads an expedited object from a simulated CiA 402 drive") {
  testing::SimulatedNetwork network({3});
  SdoClient sdo(network.bus(), network, 3);
  std::uint32_t device_type = 0;
  REQUIRE(sdo.ReadU32({od::kDeviceType, 0}, device_type).ok());
  CHECK(device_type == od::kDeviceTypeCia402Servo);
  std::uint8_t identity_entries = 0;
  REQUIRE(sdo.ReadU8({od::kIdentity, 0}, identity_entries).ok());
  CHECK(identity_entries == 4);
}

TEST_CASE("SdoClient uploads and downloads segmented objects") {
  testing::SimulatedNetwork network({5});
  SdoClient sdo(network.bus(), network, 5);
  std::vector<std::uint8_t> name;
  REQUIRE(sdo.Upload({0x1008, 0}, name).ok());
  CHECK(std::string(name.begin(), name.end()) == "ioct-drive-sim CiA 402 servo");
  const std::string label = "Z axis, insertion stage";  // 23 bytes: 4 segments
  REQUIRE(sdo.Download({0x2100, 0}, std::span<const std::uint8_t>(
                                        reinterpret_cast<const std::uint8_t*>(label.data()), label.size()))
              .ok());
  std::vector<std::uint8_t> back;
  REQUIRE(sdo.Upload({0x2100, 0}, back).ok());
  CHECK(std::string(back.begin(), back.end()) == label);
}

TEST_CASE("SdoClient returns the server's abort code and its CiA 301 text") {
  testing::SimulatedNetwork network({1});
  SdoClient sdo(network.bus(), network, 1);
  std::uint32_t value = 0;
  const DriverStatus missing = sdo.ReadU32({0x2000, 0}, value);
  CHECK(missing.code() == DriverCode::kSdoAbort);
  CHECK(missing.abort_code() == sdo_abort::kNoObject);
  CHECK(std::string(missing.message()).find("object does not exist in the object dictionary") !=
        std::string::npos);
  CHECK(std::string(missing.message()).find("0x2000:00") != std::string::npos);
  CHECK(sdo.WriteU16({od::kStatusword, 0}, 1).abort_code() == sdo_abort::kReadOnly);
  CHECK(sdo.WriteU32({od::kControlword, 0}, 1).abort_code() == sdo_abort::kLengthTooHigh);
  CHECK(sdo.ReadU32({od::kIdentity, 9}, value).abort_code() == sdo_abort::kNoSubindex);
  CHECK(sdo.WriteI8({od::kModesOfOperation, 0}, 42).abort_code() == sdo_abort::kInvalidValue);
}

TEST_CASE("SdoClient times out on a silent node and aborts the transfer") {
  hal::MockCanBus bus;
  hal::MockClock clock;
  SdoClient sdo(bus, clock, 7, {std::chrono::milliseconds(20)});
  std::uint16_t statusword = 0;
  const DriverStatus status = sdo.ReadU16({od::kStatusword, 0}, statusword);
  CHECK(status.code() == DriverCode::kTimeout);
  CHECK(std::string(status.message()).find("no response within 20 ms") != std::string::npos);
  REQUIRE(bus.sent().size() == 2);
  CHECK(bus.sent()[1].data[0] == 0x80);
  CHECK(ReadU32(&bus.sent()[1].data[4]) == sdo_abort::kTimeout);
}

TEST_CASE("SdoClient rejects a wrong command specifier, another object's answer and a missed toggle") {
  hal::MockCanBus bus;
  hal::MockClock clock;
  SdoClient sdo(bus, clock, 2);
  std::uint16_t value = 0;
  SUBCASE("wrong specifier") {
    bus.SetResponder([](const CanFrame& sent, hal::MockCanBus& b) {
      if (sent.data[0] != 0x80) b.Inject(Response(2, {0x60, 0x41, 0x60, 0, 0, 0, 0, 0}));
    });
    CHECK(sdo.ReadU16({od::kStatusword, 0}, value).code() == DriverCode::kProtocol);
  }
  SUBCASE("answer for another object") {
    bus.SetResponder([](const CanFrame& sent, hal::MockCanBus& b) {
      if (sent.data[0] != 0x80) b.Inject(Response(2, {0x4B, 0x40, 0x60, 0, 1, 0, 0, 0}));
    });
    CHECK(sdo.ReadU16({od::kStatusword, 0}, value).code() == DriverCode::kProtocol);
  }
  SUBCASE("toggle bit not alternated in a segmented upload") {
    bus.SetResponder([](const CanFrame& sent, hal::MockCanBus& b) {
      if (sent.data[0] == 0x40) b.Inject(Response(2, {0x41, 0x08, 0x10, 0, 20, 0, 0, 0}));
      if ((sent.data[0] & 0xE0) == 0x60) b.Inject(Response(2, {0x10, 'a', 'b', 'c', 'd', 'e', 'f', 'g'}));
    });
    std::vector<std::uint8_t> bytes;
    const DriverStatus status = sdo.Upload({0x1008, 0}, bytes);
    CHECK(status.code() == DriverCode::kProtocol);
    CHECK(ReadU32(&bus.sent().back().data[4]) == sdo_abort::kToggleBit);
  }
  SUBCASE("a size that differs from the typed read") {
    bus.SetResponder([](const CanFrame& sent, hal::MockCanBus& b) {
      if (sent.data[0] == 0x40) b.Inject(Response(2, {0x43, 0x41, 0x60, 0, 1, 2, 3, 4}));
    });
    CHECK(sdo.ReadU16({od::kStatusword, 0}, value).code() == DriverCode::kProtocol);
  }
}

TEST_CASE("SdoClient hands frames that are not its responses to the unmatched-frame handler") {
  testing::SimulatedNetwork network({4});
  int heartbeats = 0;
  SdoClient sdo(network.bus(), network, 4);
  sdo.SetUnmatchedFrameHandler([&](const CanFrame& frame) { heartbeats += frame.id == cob::kHeartbeat + 4; });
  std::uint32_t value = 0;
  REQUIRE(sdo.ReadU32({od::kDeviceType, 0}, value).ok());  // the boot-up message is queued first
  CHECK(heartbeats == 1);
}

TEST_CASE("SdoClient calls its wait handler before each request and in slices while it waits") {
  hal::MockCanBus bus;
  hal::MockClock clock;
  SdoClient sdo(bus, clock, 7, {std::chrono::milliseconds(20)});
  std::vector<hal::TimePoint> calls;
  // The mock bus returns at once; the handler stands in for the time a real wait takes.
  sdo.SetWaitHandler(
      [&](hal::TimePoint now) {
        calls.push_back(now);
        clock.Advance(std::chrono::milliseconds(5));
      },
      std::chrono::microseconds(5000));
  std::uint16_t statusword = 0;
  const DriverStatus status = sdo.ReadU16({od::kStatusword, 0}, statusword);
  CHECK(status.code() == DriverCode::kTimeout);  // the response timeout is unchanged
  CHECK(calls.size() >= 4);                      // 20 ms in slices of 5 ms
  CHECK(calls.size() <= 6);
  CHECK(bus.waited() <= std::chrono::microseconds(6 * 5000));
  // Answered at once: one call, before the request.
  calls.clear();
  bus.SetResponder([](const CanFrame& sent, hal::MockCanBus& b) {
    if (sent.data[0] == 0x40) b.Inject(Response(7, {0x4B, 0x41, 0x60, 0x00, 0x37, 0x02, 0, 0}));
  });
  REQUIRE(sdo.ReadU16({od::kStatusword, 0}, statusword).ok());
  CHECK(statusword == 0x0237);
  CHECK(calls.size() == 1);
}

TEST_CASE("SdoClient's wait slices stay bounded when neither the bus nor the clock moves") {
  hal::MockCanBus bus;
  hal::MockClock clock;  // never advances
  SdoClient sdo(bus, clock, 7, {std::chrono::milliseconds(20)});
  int calls = 0;
  sdo.SetWaitHandler([&](hal::TimePoint) { ++calls; }, std::chrono::microseconds(1000));
  std::uint16_t statusword = 0;
  CHECK(sdo.ReadU16({od::kStatusword, 0}, statusword).code() == DriverCode::kTimeout);
  CHECK(calls <= 23);  // 20 ms / 1 ms + 2 slices, plus the call before the request
}

TEST_CASE("SdoClient rejects node ids outside 1..127 and bad options") {
  hal::MockCanBus bus;
  hal::MockClock clock;
  CHECK_THROWS_AS(SdoClient(bus, clock, 0), std::invalid_argument);
  CHECK_THROWS_AS(SdoClient(bus, clock, 128), std::invalid_argument);
  CHECK_THROWS_AS(SdoClient(bus, clock, 1, {std::chrono::milliseconds(0)}), std::invalid_argument);
}
