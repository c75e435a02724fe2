// ioct-modbus-probe: identifies the safety I/O module on Modbus and shows (or watches) its inputs,
// outputs and alive counter; sets an output; raw reads of any table for other devices.
#include <chrono>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <thread>
#include <vector>

#include "cli.h"
#include "ioct/drivers/io_module.h"
#include "ioct/hal/clock.h"
#include "ioct/hal/libmodbus_port.h"

namespace {

using namespace ioct;
using namespace std::chrono_literals;
namespace io_map = drivers::io_map;

volatile std::sig_atomic_t g_stop = 0;
void OnSignal(int) { g_stop = 1; }

constexpr const char* kUsage = R"(usage: ioct-modbus-probe --endpoint ENDPOINT [options] [COMMAND]
  --endpoint ENDPOINT        tcp:HOST:PORT or rtu:DEVICE:BAUD:PARITY:DATA:STOP (required)
  --unit-id N                Modbus unit id 1..247 (default 1)
  --timeout-ms N             response timeout (default 200)
Commands (default: show):
  show                       identify the I/O module and print pedal, E-stop, lamps, alive counter
  watch [--period-ms N]      print a line on every change until Ctrl-C (default period 50 ms)
  set-coil N 0|1             set output coil N (0 ready lamp, 1 moving lamp, 2 buzzer)
  read TABLE ADDRESS COUNT   raw read; TABLE = coils | inputs | holding | input-registers
Exit status: 0 ok, 1 device or communication failure (reason printed), 2 usage.
)";

void Print(const drivers::IoModuleState& state) {
  std::printf("approval %d  dead-man %d  E-stop chain %s  alive %5u  -> %s\n", state.approval_pressed,
              state.dead_man_pressed, state.estop_chain_closed ? "closed" : "OPEN  ", state.alive_counter,
              state.SafeToMove()    ? "safe to move"
              : state.EstopActive() ? "E-STOP"
                                    : "hold (dead-man released)");
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  tools::CommandLine cli(argc, argv, kUsage, {});
  hal::LibmodbusPortOptions options;
  options.unit_id = static_cast<int>(cli.Integer("--unit-id", 1, 1, 247));
  options.response_timeout = std::chrono::milliseconds(cli.Integer("--timeout-ms", 200, 1, 10000));
  std::unique_ptr<hal::LibmodbusPort> port;
  try {
    port = std::make_unique<hal::LibmodbusPort>(hal::ParseModbusEndpoint(cli.Require("--endpoint")), options);
  } catch (const std::invalid_argument& error) {
    cli.Fail(error.what());
  }
  if (const hal::HalStatus status = port->Connect(); !status.ok()) {
    std::cerr << "ioct-modbus-probe: " << status.ToString() << std::endl;
    return 1;
  }
  const auto& words = cli.positional();
  const std::string command = words.empty() ? "show" : words[0];
  if (command == "read") {
    if (words.size() != 4) cli.Fail("read needs TABLE ADDRESS COUNT");
    const auto address = static_cast<std::uint16_t>(cli.ParseInteger("ADDRESS", words[2], 0, 65535));
    const auto count = static_cast<std::size_t>(cli.ParseInteger("COUNT", words[3], 1, 125));
    std::vector<std::uint8_t> bits(count);
    std::vector<std::uint16_t> registers(count);
    hal::HalStatus status;
    const bool bit_table = words[1] == "coils" || words[1] == "inputs";
    if (words[1] == "coils")
      status = port->ReadCoils(address, bits);
    else if (words[1] == "inputs")
      status = port->ReadDiscreteInputs(address, bits);
    else if (words[1] == "holding")
      status = port->ReadHoldingRegisters(address, registers);
    else if (words[1] == "input-registers")
      status = port->ReadInputRegisters(address, registers);
    else
      cli.Fail("TABLE must be coils, inputs, holding or input-registers");
    if (!status.ok()) {
      std::cerr << "ioct-modbus-probe: " << status.ToString() << std::endl;
      return 1;
    }
    for (std::size_t i = 0; i < count; ++i) {
      std::printf("%5zu: %u\n", address + i, bit_table ? bits[i] : registers[i]);
    }
    return 0;
  }
  hal::PosixClock clock;
  drivers::IoModule module(*port, clock);
  if (const drivers::DriverStatus status = module.Open(); !status.ok()) {
    std::cerr << "ioct-modbus-probe: not the I/O module: " << status.ToString() << std::endl;
    return 1;
  }
  std::array<std::uint16_t, io_map::kInputRegisterCount> registers{};
  (void)port->ReadInputRegisters(0, registers);
  std::printf("I/O module on %s: device id 0x%04X, firmware %u.%u\n", std::string(port->Name()).c_str(),
              registers[io_map::kRegisterDeviceId], registers[io_map::kRegisterFirmwareVersion] >> 8,
              registers[io_map::kRegisterFirmwareVersion] & 0xFF);
  if (command == "set-coil") {
    if (words.size() != 3) cli.Fail("set-coil needs N 0|1");
    const auto coil = static_cast<std::uint16_t>(cli.ParseInteger("N", words[1], 0, io_map::kCoilCount - 1));
    const bool on = cli.ParseInteger("VALUE", words[2], 0, 1) != 0;
    if (const drivers::DriverStatus status = module.SetOutput(coil, on); !status.ok()) {
      std::cerr << "ioct-modbus-probe: " << status.ToString() << std::endl;
      return 1;
    }
    std::printf("coil %u = %d\n", coil, on);
    return 0;
  }
  drivers::IoModuleState state;
  if (command == "show") {
    const drivers::DriverStatus status = module.Poll(state);
    std::array<std::uint8_t, io_map::kCoilCount> coils{};
    (void)port->ReadCoils(0, coils);
    Print(state);
    std::printf("lamps: ready %d  moving %d  buzzer %d\n", coils[0], coils[1], coils[2]);
    if (!status.ok()) std::cerr << "ioct-modbus-probe: " << status.ToString() << std::endl;
    return status.ok() ? 0 : 1;
  }
  if (command == "watch") {
    std::signal(SIGINT, OnSignal);
    const auto period = std::chrono::milliseconds(cli.Integer("--period-ms", 50, 10, 10000));
    drivers::IoModuleState last;
    bool first = true;
    while (!g_stop) {
      const drivers::DriverStatus status = module.Poll(state);
      if (!status.ok()) std::cerr << "ioct-modbus-probe: " << status.ToString() << std::endl;
      if (first || state.approval_pressed != last.approval_pressed ||
          state.dead_man_pressed != last.dead_man_pressed ||
          state.estop_chain_closed != last.estop_chain_closed || state.valid != last.valid) {
        Print(state);
      }
      first = false;
      last = state;
      std::this_thread::sleep_for(period);
    }
    return 0;
  }
  cli.Fail("unknown command '" + command + "'");
}
