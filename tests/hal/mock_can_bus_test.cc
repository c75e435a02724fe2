#include "ioct/hal/mock_can_bus.h"

#include <doctest/doctest.h>

using namespace ioct::hal;
using namespace std::chrono_literals;

TEST_CASE("MockCanBus records sent frames and returns injected ones in order") {
  MockCanBus bus;
  CanFrame frame;
  frame.id = 0x10;
  REQUIRE(bus.Send(frame).ok());
  REQUIRE(bus.sent().size() == 1);
  frame.id = 0x20;
  bus.Inject(frame);
  frame.id = 0x30;
  bus.Inject(frame);
  CanFrame out;
  REQUIRE(bus.Receive(out, 0us).ok());
  CHECK(out.id == 0x20);
  REQUIRE(bus.Receive(out, 0us).ok());
  CHECK(out.id == 0x30);
  CHECK(bus.Receive(out, 5ms).code() == HalCode::kTimeout);
  CHECK(bus.waited() == 5ms);
}

TEST_CASE("MockCanBus runs its responder and forces send failures") {
  MockCanBus bus;
  bus.SetResponder([](const CanFrame& sent, MockCanBus& b) {
    CanFrame reply = sent;
    reply.id = sent.id + 1;
    b.Inject(reply);
  });
  CanFrame frame;
  frame.id = 0x100;
  REQUIRE(bus.Send(frame).ok());
  CanFrame reply;
  REQUIRE(bus.Receive(reply, 0us).ok());
  CHECK(reply.id == 0x101);
  bus.FailNextSends(1, HalCode::kWouldBlock);
  CHECK(bus.Send(frame).code() == HalCode::kWouldBlock);
  CHECK(bus.Send(frame).ok());
  bus.SetState(CanBusState::kBusOff);
  CHECK(bus.Send(frame).code() == HalCode::kBusOff);
}

TEST_CASE("MockCanBus applies filters and updates its state from error frames") {
  MockCanBus bus;
  const CanFilter filter{0x700, 0x780};
  REQUIRE(bus.SetFilters({&filter, 1}).ok());
  CanFrame frame;
  frame.id = 0x181;
  bus.Inject(frame);
  frame.id = 0x701;
  bus.Inject(frame);
  CanFrame out;
  REQUIRE(bus.Receive(out, 0us).ok());
  CHECK(out.id == 0x701);
  CanFrame error;
  error.error = true;
  error.id = can_error::kBusOff;
  bus.Inject(error);
  REQUIRE(bus.Receive(out, 0us).ok());
  CHECK(bus.State() == CanBusState::kBusOff);
}
