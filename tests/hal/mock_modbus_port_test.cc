#include "ioct/hal/mock_modbus_port.h"

#include <doctest/doctest.h>

#include <array>

using namespace ioct::hal;

TEST_CASE("MockModbusPort serves its tables and fails on demand") {
  MockModbusPort port;
  std::array<std::uint8_t, 2> bits{};
  CHECK(port.ReadDiscreteInputs(0, bits).code() == HalCode::kClosed);
  REQUIRE(port.Connect().ok());
  port.discrete_inputs[1] = 1;
  REQUIRE(port.ReadDiscreteInputs(0, bits).ok());
  CHECK(bits[1] == 1);
  REQUIRE(port.WriteRegister(7, 99).ok());
  CHECK(port.holding_registers[7] == 99);
  port.FailNextCalls(1, HalCode::kTimeout);
  CHECK(port.ReadDiscreteInputs(0, bits).code() == HalCode::kTimeout);
  CHECK_FALSE(port.connected());
  port.refuse_connect = true;
  CHECK(port.Connect().code() == HalCode::kIo);
  port.refuse_connect = false;
  REQUIRE(port.Connect().ok());
  std::array<std::uint16_t, 4> registers{};
  CHECK(port.ReadHoldingRegisters(65534, registers).code() == HalCode::kRemote);
}
