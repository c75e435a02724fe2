#include "ioct/hal/mock_modbus_port.h"

#include <algorithm>

namespace ioct::hal {

MockModbusPort::MockModbusPort()
    : discrete_inputs(65536, 0), coils(65536, 0), input_registers(65536, 0), holding_registers(65536, 0) {}

HalStatus MockModbusPort::Connect() {
  if (refuse_connect) return HalStatus(HalCode::kIo, "mock: connection refused");
  connected_ = true;
  return HalStatus::Ok();
}

HalStatus MockModbusPort::Begin(const char* operation, std::uint32_t address, std::size_t count) {
  ++calls_;
  if (!connected_) return HalStatus::Format(HalCode::kClosed, "mock: %s while not connected", operation);
  if (failing_calls_ > 0) {
    --failing_calls_;
    if (fail_code_ != HalCode::kRemote) connected_ = false;  // as LibmodbusPort: reconnect after I/O errors
    return HalStatus::Format(fail_code_, "mock: forced failure of %s", operation);
  }
  if (count == 0 || address + count > 65536) {
    return HalStatus::Format(HalCode::kRemote, "mock: %s at %u count %zu: illegal data address", operation,
                             address, count);
  }
  return HalStatus::Ok();
}

HalStatus MockModbusPort::ReadDiscreteInputs(std::uint16_t address, std::span<std::uint8_t> out) {
  if (HalStatus s = Begin("read discrete inputs", address, out.size()); !s.ok()) return s;
  std::copy_n(discrete_inputs.begin() + address, out.size(), out.begin());
  return HalStatus::Ok();
}

HalStatus MockModbusPort::ReadCoils(std::uint16_t address, std::span<std::uint8_t> out) {
  if (HalStatus s = Begin("read coils", address, out.size()); !s.ok()) return s;
  std::copy_n(coils.begin() + address, out.size(), out.begin());
  return HalStatus::Ok();
}

HalStatus MockModbusPort::WriteCoil(std::uint16_t address, bool value) {
  if (HalStatus s = Begin("write coil", address, 1); !s.ok()) return s;
  coils[address] = value ? 1 : 0;
  return HalStatus::Ok();
}

HalStatus MockModbusPort::ReadInputRegisters(std::uint16_t address, std::span<std::uint16_t> out) {
  if (HalStatus s = Begin("read input registers", address, out.size()); !s.ok()) return s;
  std::copy_n(input_registers.begin() + address, out.size(), out.begin());
  return HalStatus::Ok();
}

HalStatus MockModbusPort::ReadHoldingRegisters(std::uint16_t address, std::span<std::uint16_t> out) {
  if (HalStatus s = Begin("read holding registers", address, out.size()); !s.ok()) return s;
  std::copy_n(holding_registers.begin() + address, out.size(), out.begin());
  return HalStatus::Ok();
}

HalStatus MockModbusPort::WriteRegister(std::uint16_t address, std::uint16_t value) {
  if (HalStatus s = Begin("write register", address, 1); !s.ok()) return s;
  holding_registers[address] = value;
  return HalStatus::Ok();
}

}  // namespace ioct::hal
