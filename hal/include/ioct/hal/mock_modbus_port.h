#pragma once
/// @file MockModbusPort: an in-memory Modbus server image for unit tests: 65536 entries per table,
/// settable by the test, with forced failures (timeout, exception, disconnect) per call. Not thread-safe.

#include <cstdint>
#include <span>
#include <vector>

#include "ioct/hal/modbus_port.h"

namespace ioct::hal {

class MockModbusPort final : public ModbusPort {
 public:
  MockModbusPort();
  HalStatus Connect() override;
  void Close() override { connected_ = false; }
  bool connected() const override { return connected_; }
  HalStatus ReadDiscreteInputs(std::uint16_t address, std::span<std::uint8_t> out) override;
  HalStatus ReadCoils(std::uint16_t address, std::span<std::uint8_t> out) override;
  HalStatus WriteCoil(std::uint16_t address, bool value) override;
  HalStatus ReadInputRegisters(std::uint16_t address, std::span<std::uint16_t> out) override;
  HalStatus ReadHoldingRegisters(std::uint16_t address, std::span<std::uint16_t> out) override;
  HalStatus WriteRegister(std::uint16_t address, std::uint16_t value) override;
  std::string_view Name() const override { return "mock"; }

  /// The server's tables; tests read and write them directly.
  std::vector<std::uint8_t> discrete_inputs;
  std::vector<std::uint8_t> coils;
  std::vector<std::uint16_t> input_registers;
  std::vector<std::uint16_t> holding_registers;

  /// The next `count` calls (any function) fail with `code`.
  void FailNextCalls(int count, HalCode code = HalCode::kTimeout) {
    failing_calls_ = count;
    fail_code_ = code;
  }
  /// Connect() fails with kIo while true.
  bool refuse_connect = false;
  int calls() const { return calls_; }

 private:
  HalStatus Begin(const char* operation, std::uint32_t address, std::size_t count);

  bool connected_ = false;
  int failing_calls_ = 0;
  HalCode fail_code_ = HalCode::kTimeout;
  int calls_ = 0;
};

}  // namespace ioct::hal
