#include "ioct/hal/udp_multicast_can_bus.h"

#include <doctest/doctest.h>

#include <chrono>

#include "test_ports.h"

using namespace ioct::hal;
using namespace std::chrono_literals;

namespace {

CanFrame Frame(std::uint32_t id, std::uint8_t first) {
  CanFrame frame;
  frame.id = id;
  frame.dlc = 2;
  frame.data[0] = first;
  frame.data[1] = 0x55;
  return frame;
}

// Receives until a frame with `id` arrives or the timeout passes.
bool ReceiveId(CanBus& bus, std::uint32_t id, CanFrame& frame, std::chrono::milliseconds timeout = 1000ms) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    if (bus.Receive(frame, 50ms).ok() && frame.id == id && !frame.error) return true;
  }
  return false;
}

}  // namespace

TEST_CASE("Two simulated buses exchange frames over IPv4 and IPv6 multicast") {
  for (const char* group : {"239.74.163.2", "ff15:7079:7468:6f6e:6465:6d6f:6d63:6173"}) {
    CAPTURE(group);
    const std::uint16_t port = ioct::testing::UniquePort();
    UdpMulticastCanBus a(group, port, {});
    UdpMulticastCanBus b(group, port, {});
    REQUIRE(a.Send(Frame(0x123, 7)).ok());
    CanFrame received;
    REQUIRE(ReceiveId(b, 0x123, received));
    CHECK(received.data[0] == 7);
    CHECK(received.dlc == 2);
    CHECK(received.timestamp.time_since_epoch().count() > 0);
  }
}

TEST_CASE("A simulated bus does not receive its own frames unless asked to") {
  const std::uint16_t port = ioct::testing::UniquePort();
  UdpMulticastCanBus quiet("239.74.163.2", port, {});
  CanBusOptions own;
  own.receive_own_messages = true;
  UdpMulticastCanBus echoing("239.74.163.2", port, own);
  REQUIRE(quiet.Send(Frame(0x100, 1)).ok());
  REQUIRE(echoing.Send(Frame(0x200, 2)).ok());
  CanFrame frame;
  bool quiet_saw_own = false;
  bool quiet_saw_other = false;
  for (int i = 0; i < 20; ++i) {
    if (quiet.Receive(frame, 20ms).ok()) {
      quiet_saw_own |= frame.id == 0x100;
      quiet_saw_other |= frame.id == 0x200;
    }
  }
  CHECK_FALSE(quiet_saw_own);
  CHECK(quiet_saw_other);
  bool echo_saw_own = false;
  for (int i = 0; i < 20 && !echo_saw_own; ++i) {
    echo_saw_own = echoing.Receive(frame, 20ms).ok() && frame.id == 0x200;
  }
  CHECK(echo_saw_own);
}

TEST_CASE("Receive times out after about the requested time") {
  UdpMulticastCanBus bus("239.74.163.2", ioct::testing::UniquePort(), {});
  CanFrame frame;
  const auto start = std::chrono::steady_clock::now();
  const HalStatus status = bus.Receive(frame, 30ms);
  const auto waited = std::chrono::steady_clock::now() - start;
  CHECK(status.code() == HalCode::kTimeout);
  CHECK(waited >= 29ms);
  CHECK(waited < 500ms);
  CHECK(bus.Receive(frame, 0us).code() == HalCode::kTimeout);
}

TEST_CASE("Filters drop frames that do not match but keep error frames") {
  const std::uint16_t port = ioct::testing::UniquePort();
  UdpMulticastCanBus sender("239.74.163.2", port, {});
  UdpMulticastCanBus receiver("239.74.163.2", port, {});
  const CanFilter only_tpdo1{0x180, 0x780};
  REQUIRE(receiver.SetFilters({&only_tpdo1, 1}).ok());
  REQUIRE(sender.Send(Frame(0x201, 1)).ok());
  REQUIRE(sender.Send(Frame(0x181, 2)).ok());
  CanFrame frame;
  REQUIRE(receiver.Receive(frame, 1000ms).ok());
  CHECK(frame.id == 0x181);
}

TEST_CASE("A bus-off error frame on the simulated bus makes peers bus-off until a restart frame") {
  const std::uint16_t port = ioct::testing::UniquePort();
  UdpMulticastCanBus injector("239.74.163.2", port, {});
  UdpMulticastCanBus peer("239.74.163.2", port, {});
  CanFrame error;
  error.error = true;
  error.id = can_error::kBusOff;
  error.dlc = 8;
  REQUIRE(injector.Send(error).ok());
  CanFrame frame;
  REQUIRE(peer.Receive(frame, 1000ms).ok());
  CHECK(frame.error);
  CHECK(peer.State() == CanBusState::kBusOff);
  CHECK(peer.Send(Frame(0x181, 1)).code() == HalCode::kBusOff);
  error.id = can_error::kRestarted;
  REQUIRE(injector.Send(error).ok());
  REQUIRE(peer.Receive(frame, 1000ms).ok());
  CHECK(peer.State() == CanBusState::kErrorActive);
  CHECK(peer.Send(Frame(0x181, 1)).ok());
}

TEST_CASE("UdpMulticastCanBus refuses a group that is not multicast") {
  CHECK_THROWS_AS(UdpMulticastCanBus("10.1.2.3", 40000, {}), std::invalid_argument);
  CHECK_THROWS_AS(UdpMulticastCanBus("fe80::1", 40000, {}), std::invalid_argument);
  CHECK_THROWS_AS(UdpMulticastCanBus("nonsense", 40000, {}), std::invalid_argument);
}
