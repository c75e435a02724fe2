#pragma once
/// @file LibmodbusPort: ModbusPort over libmodbus 3.1, TCP or RTU. Endpoint strings (`--endpoint`):
///   tcp:HOST:PORT                        e.g. tcp:127.0.0.1:1502
///   rtu:DEVICE:BAUD:PARITY:DATA:STOP     e.g. rtu:/dev/ttyUSB0:115200:N:8:1 (parity N, E or O)

#include <chrono>
#include <cstdint>
#include <string>
#include <string_view>

#include "ioct/hal/modbus_port.h"

typedef struct _modbus modbus_t;  // NOLINT: libmodbus's own opaque type

namespace ioct::hal {

/// A parsed Modbus endpoint.
struct ModbusEndpoint {
  enum class Kind { kTcp, kRtu };
  Kind kind = Kind::kTcp;
  std::string host = "127.0.0.1";  ///< kTcp
  std::uint16_t port = 502;        ///< kTcp: 1..65535
  std::string device;              ///< kRtu: serial device path
  int baud_bit_per_s = 115200;     ///< kRtu: 1200..4000000
  char parity = 'N';               ///< kRtu: 'N', 'E', 'O'
  int data_bits = 8;               ///< kRtu: 5..8
  int stop_bits = 1;               ///< kRtu: 1 or 2
  std::string ToString() const;
};

/// Parses "tcp:HOST:PORT" or "rtu:DEVICE:BAUD:PARITY:DATA:STOP". Throws std::invalid_argument naming
/// the text, the bad field and the accepted range.
ModbusEndpoint ParseModbusEndpoint(std::string_view text);

struct LibmodbusPortOptions {
  int unit_id = 1;                                  ///< Modbus unit / slave id, 1..247
  std::chrono::milliseconds response_timeout{100};  ///< 1..10000 ms
  /// Throws std::invalid_argument naming the field and its accepted range.
  void Validate() const;
};

class LibmodbusPort final : public ModbusPort {
 public:
  /// Creates the libmodbus context (does not connect). Throws std::invalid_argument for bad options and
  /// std::runtime_error when libmodbus refuses the context.
  LibmodbusPort(const ModbusEndpoint& endpoint, const LibmodbusPortOptions& options = {});
  ~LibmodbusPort() override;
  LibmodbusPort(const LibmodbusPort&) = delete;
  LibmodbusPort& operator=(const LibmodbusPort&) = delete;

  HalStatus Connect() override;
  void Close() override;
  bool connected() const override { return connected_; }
  HalStatus ReadDiscreteInputs(std::uint16_t address, std::span<std::uint8_t> out) override;
  HalStatus ReadCoils(std::uint16_t address, std::span<std::uint8_t> out) override;
  HalStatus WriteCoil(std::uint16_t address, bool value) override;
  HalStatus ReadInputRegisters(std::uint16_t address, std::span<std::uint16_t> out) override;
  HalStatus ReadHoldingRegisters(std::uint16_t address, std::span<std::uint16_t> out) override;
  HalStatus WriteRegister(std::uint16_t address, std::uint16_t value) override;
  std::string_view Name() const override { return name_; }

 private:
  HalStatus Failure(const char* operation, std::uint16_t address);

  modbus_t* context_ = nullptr;
  std::string name_;
  bool connected_ = false;
};

}  // namespace ioct::hal
