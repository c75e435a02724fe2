#include "ioct/drivers/io_module.h"

#include <doctest/doctest.h>

#include <stdexcept>

#include "ioct/hal/mock_clock.h"
#include "ioct/hal/mock_modbus_port.h"

using namespace ioct;
using namespace ioct::drivers;
using namespace std::chrono_literals;

namespace {

struct Fixture {
  Fixture() {
    port.input_registers[io_map::kRegisterDeviceId] = io_map::kDeviceId;
    port.discrete_inputs[io_map::kInputEstopChainClosed] = 1;
  }
  hal::MockModbusPort port;
  hal::MockClock clock;
};

}  // namespace

TEST_CASE("IoModule reads the pedal and E-stop inputs") {
  Fixture f;
  IoModule module(f.port, f.clock);
  REQUIRE(module.Open().ok());
  f.port.discrete_inputs[io_map::kInputPedalDeadMan] = 1;
  IoModuleState state;
  REQUIRE(module.Poll(state).ok());
  CHECK(state.valid);
  CHECK(state.dead_man_pressed);
  CHECK_FALSE(state.approval_pressed);
  CHECK(state.SafeToMove());
  CHECK_FALSE(state.EstopActive());
  f.port.discrete_inputs[io_map::kInputEstopChainClosed] = 0;
  REQUIRE(module.Poll(state).ok());
  CHECK(state.EstopActive());
  CHECK_FALSE(state.SafeToMove());
}

TEST_CASE("IoModule treats a communication failure as E-stop and reconnects") {
  Fixture f;
  IoModule module(f.port, f.clock);
  IoModuleState state;
  REQUIRE(module.Poll(state).ok());  // connects on first poll
  f.port.FailNextCalls(1, hal::HalCode::kTimeout);
  const DriverStatus status = module.Poll(state);
  CHECK(status.code() == DriverCode::kTimeout);
  CHECK_FALSE(state.valid);
  CHECK(state.EstopActive());
  REQUIRE(module.Poll(state).ok());
  CHECK(state.valid);
  f.port.Close();
  f.port.refuse_connect = true;
  CHECK(module.Poll(state).code() == DriverCode::kBus);
  CHECK(state.EstopActive());
}

TEST_CASE("IoModule declares the module stale when its alive counter stops") {
  Fixture f;
  IoModule module(f.port, f.clock, {200ms});
  IoModuleState state;
  for (int i = 0; i < 10; ++i) {
    f.port.input_registers[io_map::kRegisterAliveCounter] = static_cast<std::uint16_t>(i);
    REQUIRE(module.Poll(state).ok());
    f.clock.Advance(50ms);
  }
  for (int i = 0; i < 4; ++i) {
    (void)module.Poll(state);
    f.clock.Advance(50ms);
  }
  const DriverStatus stale = module.Poll(state);
  CHECK(stale.code() == DriverCode::kDevice);
  CHECK(std::string(stale.message()).find("alive counter stuck") != std::string::npos);
  CHECK(state.EstopActive());
}

TEST_CASE("IoModule refuses a device with the wrong id and coils out of range") {
  Fixture f;
  f.port.input_registers[io_map::kRegisterDeviceId] = 0x1234;
  IoModule module(f.port, f.clock);
  CHECK(module.Open().code() == DriverCode::kDevice);
  f.port.input_registers[io_map::kRegisterDeviceId] = io_map::kDeviceId;
  REQUIRE(module.SetOutput(io_map::kCoilLampReady, true).ok());
  CHECK(f.port.coils[io_map::kCoilLampReady] == 1);
  CHECK(module.SetOutput(7, true).code() == DriverCode::kInvalidArgument);
  CHECK_THROWS_AS(IoModule(f.port, f.clock, {5ms}), std::invalid_argument);
}
