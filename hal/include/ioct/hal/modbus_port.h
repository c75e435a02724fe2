#pragma once
/// @file ModbusPort: a Modbus client (master) port to one server (slave): the four data tables of the
/// Modbus Application Protocol v1.1b3 (coils, discrete inputs, input registers, holding registers),
/// 0-based protocol addresses. Implementations: LibmodbusPort (TCP and RTU over libmodbus) and
/// MockModbusPort (unit tests). Calls block up to the port's response timeout: keep them out of the
/// controller's cyclic path (poll from a separate thread).

#include <cstdint>
#include <span>
#include <string_view>

#include "ioct/hal/status.h"

namespace ioct::hal {

/// Thread safety: not thread-safe; one thread per port.
class ModbusPort {
 public:
  virtual ~ModbusPort() = default;

  /// Opens the connection (TCP connect / serial open). kIo saying why on failure.
  virtual HalStatus Connect() = 0;
  /// Closes it; safe to call when closed.
  virtual void Close() = 0;
  virtual bool connected() const = 0;

  /// Function 0x02: `out.size()` discrete inputs from `address`; each element 0 or 1.
  virtual HalStatus ReadDiscreteInputs(std::uint16_t address, std::span<std::uint8_t> out) = 0;
  /// Function 0x01: `out.size()` coils from `address`; each element 0 or 1.
  virtual HalStatus ReadCoils(std::uint16_t address, std::span<std::uint8_t> out) = 0;
  /// Function 0x05: one coil.
  virtual HalStatus WriteCoil(std::uint16_t address, bool value) = 0;
  /// Function 0x04: `out.size()` input registers from `address`.
  virtual HalStatus ReadInputRegisters(std::uint16_t address, std::span<std::uint16_t> out) = 0;
  /// Function 0x03: `out.size()` holding registers from `address`.
  virtual HalStatus ReadHoldingRegisters(std::uint16_t address, std::span<std::uint16_t> out) = 0;
  /// Function 0x06: one holding register.
  virtual HalStatus WriteRegister(std::uint16_t address, std::uint16_t value) = 0;

  /// The endpoint, e.g. "tcp:127.0.0.1:1502".
  virtual std::string_view Name() const = 0;
};

}  // namespace ioct::hal
