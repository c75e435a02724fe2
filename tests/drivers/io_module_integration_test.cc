// IoModule over libmodbus TCP against two servers in their own processes: our ioct-modbus-sim and an
// independent implementation (python3-pymodbus) serving the same register map.
#include <doctest/doctest.h>

#include <chrono>
#include <stdexcept>
#include <string>
#include <thread>

#include "../hal/test_ports.h"
#include "ioct/drivers/io_module.h"
#include "ioct/hal/clock.h"
#include "ioct/hal/libmodbus_port.h"
#include "ioct/tools/child_process.h"

using namespace ioct;
using namespace ioct::drivers;
using namespace std::chrono_literals;

namespace {

std::string LogPath(const char* name, std::uint16_t port) {
  return std::string(IOCT_BINARY_DIR) + "/tests/" + name + "_" + std::to_string(port) + ".log";
}

// Polls until `predicate(state)` holds or 3 s pass.
template <typename Predicate>
bool PollUntil(IoModule& module, IoModuleState& state, Predicate predicate) {
  const auto deadline = std::chrono::steady_clock::now() + 3s;
  while (std::chrono::steady_clock::now() < deadline) {
    if (module.Poll(state).ok() && predicate(state)) return true;
    std::this_thread::sleep_for(20ms);
  }
  return false;
}

}  // namespace

TEST_CASE("IoModule follows pedal and E-stop changes on ioct-modbus-sim") {
  const std::uint16_t port = testing::UniquePort();
  tools::ChildProcess sim(IOCT_BINARY_DIR "/bin/ioct-modbus-sim",
                          {"--endpoint", "tcp:127.0.0.1:" + std::to_string(port)},
                          LogPath("io_module_modbus_sim", port));
  REQUIRE_MESSAGE(sim.WaitForLog("serving", 5s), sim.Log());
  hal::PosixClock clock;
  hal::LibmodbusPort modbus(hal::ParseModbusEndpoint("tcp:127.0.0.1:" + std::to_string(port)));
  IoModule module(modbus, clock);
  REQUIRE(module.Open().ok());
  IoModuleState state;
  REQUIRE(PollUntil(module, state, [](const IoModuleState& s) { return s.valid && s.estop_chain_closed; }));
  CHECK_FALSE(state.SafeToMove());  // dead-man not held
  sim.Send("deadman 1");
  REQUIRE(PollUntil(module, state, [](const IoModuleState& s) { return s.dead_man_pressed; }));
  CHECK(state.SafeToMove());
  // The simulator's control registers are writable by any Modbus client: press the E-stop.
  REQUIRE(modbus.WriteRegister(102, 1).ok());
  REQUIRE(PollUntil(module, state, [](const IoModuleState& s) { return !s.estop_chain_closed; }));
  CHECK(state.EstopActive());
  REQUIRE(module.SetOutput(io_map::kCoilLampMoving, true).ok());
  std::array<std::uint8_t, 3> coils{};
  REQUIRE(modbus.ReadCoils(0, coils).ok());
  CHECK(coils[io_map::kCoilLampMoving] == 1);
  // A frozen alive counter makes the module stale: stale_timeout after the last change a poll saw. The
  // first poll after the freeze may still see the counter's last step (taken before the simulator read the
  // command, later on a loaded machine), so the test polls until stale, within a bound.
  sim.Send("freeze 1");
  IoModuleState frozen;
  bool stale = false;
  const auto deadline = std::chrono::steady_clock::now() + 3s;
  while (!stale && std::chrono::steady_clock::now() < deadline) {
    stale = module.Poll(frozen).code() == DriverCode::kDevice;
    if (!stale) std::this_thread::sleep_for(20ms);
  }
  CHECK(stale);
  CHECK_FALSE(frozen.valid);
  // The simulator going away is an E-stop too.
  CHECK(sim.Stop() == 0);
  IoModuleState gone;
  CHECK_FALSE(module.Poll(gone).ok());
  CHECK(gone.EstopActive());
}

TEST_CASE("IoModule reads the same register map from an independent pymodbus server") {
  const std::uint16_t port = testing::UniquePort();
  tools::ChildProcess server(
      IOCT_PYTHON,
      {IOCT_SOURCE_DIR "/tests/drivers/pymodbus_io_server.py", std::to_string(port), "1", "1", "1"},
      LogPath("io_module_pymodbus", port));
  REQUIRE_MESSAGE(server.WaitForLog("ready", 10s), server.Log());
  hal::PosixClock clock;
  hal::LibmodbusPort modbus(hal::ParseModbusEndpoint("tcp:127.0.0.1:" + std::to_string(port)));
  IoModule module(modbus, clock);
  REQUIRE(module.Open().ok());
  IoModuleState state;
  REQUIRE(PollUntil(module, state, [](const IoModuleState& s) { return s.valid; }));
  CHECK(state.approval_pressed);
  CHECK(state.dead_man_pressed);
  CHECK(state.estop_chain_closed);
  CHECK(state.SafeToMove());
  const std::uint16_t first = state.alive_counter;
  std::this_thread::sleep_for(100ms);
  REQUIRE(module.Poll(state).ok());
  CHECK(state.alive_counter != first);
  REQUIRE(module.SetOutput(io_map::kCoilLampReady, true).ok());
}
