// SocketCAN on vcan0. Exits 77 (CTest: skipped) with the reason when the kernel has no PF_CAN or
// there is no vcan0; set one up with: modprobe vcan; ip link add vcan0 type vcan; ip link set vcan0 up.
#define DOCTEST_CONFIG_IMPLEMENT
#include "ioct/hal/socketcan_bus.h"

#include <doctest/doctest.h>
#include <net/if.h>

#include <chrono>
#include <cstdio>
#include <string>

using namespace ioct::hal;
using namespace std::chrono_literals;

TEST_CASE("Two SocketCAN sockets on vcan0 exchange frames and do not see their own") {
  SocketCanBus a("vcan0", {});
  SocketCanBus b("vcan0", {});
  CanFrame frame;
  frame.id = 0x181;
  frame.dlc = 3;
  frame.data = {1, 2, 3};
  REQUIRE(a.Send(frame).ok());
  CanFrame received;
  REQUIRE(b.Receive(received, 500ms).ok());
  CHECK(SameContent(frame, received));
  CHECK(a.Receive(received, 50ms).code() == HalCode::kTimeout);
  const CanFilter only{0x700, 0x780};
  REQUIRE(b.SetFilters({&only, 1}).ok());
  REQUIRE(a.Send(frame).ok());
  CHECK(b.Receive(received, 50ms).code() == HalCode::kTimeout);
}

int main(int argc, char** argv) {
  std::string reason;
  if (!SocketCanAvailable(&reason)) {
    std::printf("SKIPPED: SocketCAN test: %s\n", reason.c_str());
    return 77;
  }
  if (if_nametoindex("vcan0") == 0) {
    std::printf(
        "SKIPPED: SocketCAN test: no vcan0 interface (modprobe vcan; ip link add vcan0 type vcan; "
        "ip link set vcan0 up)\n");
    return 77;
  }
  doctest::Context context(argc, argv);
  return context.run();
}
