#include "ioct/hal/can_frame.h"

#include <doctest/doctest.h>

#include "ioct/hal/can_bus.h"

using namespace ioct::hal;

TEST_CASE("CanFrame validity follows the id kind and the dlc") {
  CanFrame frame;
  frame.id = 0x7FF;
  CHECK(frame.Valid());
  frame.id = 0x800;
  CHECK_FALSE(frame.Valid());
  frame.extended = true;
  CHECK(frame.Valid());
  frame.id = 0x20000000;
  CHECK_FALSE(frame.Valid());
  frame.id = 1;
  frame.dlc = 9;
  CHECK_FALSE(frame.Valid());
}

TEST_CASE("SameContent compares only the valid data bytes and ignores timestamps") {
  CanFrame a;
  a.id = 0x181;
  a.dlc = 2;
  a.data = {1, 2, 3};
  CanFrame b = a;
  b.data[2] = 99;
  b.timestamp = TimePoint(std::chrono::seconds(5));
  CHECK(SameContent(a, b));
  b.data[1] = 7;
  CHECK_FALSE(SameContent(a, b));
}

TEST_CASE("Error frames move the bus state through passive, bus-off and restart") {
  CanFrame error;
  error.error = true;
  error.dlc = 8;
  error.id = can_error::kController;
  error.data[1] = can_error::kControllerTxPassive;
  CHECK(BusStateAfterErrorFrame(error, CanBusState::kErrorActive) == CanBusState::kErrorPassive);
  error.id = can_error::kBusOff;
  CHECK(BusStateAfterErrorFrame(error, CanBusState::kErrorPassive) == CanBusState::kBusOff);
  error.id = can_error::kRestarted;
  CHECK(BusStateAfterErrorFrame(error, CanBusState::kBusOff) == CanBusState::kErrorActive);
  error.id = can_error::kNoAck;
  CHECK(BusStateAfterErrorFrame(error, CanBusState::kErrorPassive) == CanBusState::kErrorPassive);
  CanFrame data;
  CHECK(BusStateAfterErrorFrame(data, CanBusState::kBusOff) == CanBusState::kBusOff);
}

TEST_CASE("CanFilter matches id under mask and lets error frames through") {
  const CanFilter filter{0x180, 0x780};
  CanFrame frame;
  frame.id = 0x183;
  CHECK(filter.Matches(frame));
  frame.id = 0x203;
  CHECK_FALSE(filter.Matches(frame));
  frame.error = true;
  CHECK(filter.Matches(frame));
  const CanFilter extended_only{0, 0, true, true};
  CanFrame standard;
  CHECK_FALSE(extended_only.Matches(standard));
}
