#include "ioct/hal/libmodbus_port.h"

#include <modbus.h>

#include <cerrno>
#include <charconv>
#include <stdexcept>
#include <vector>

namespace ioct::hal {
namespace {

constexpr const char* kForms =
    "accepted: tcp:HOST:PORT (PORT 1..65535) or rtu:DEVICE:BAUD:PARITY:DATA:STOP "
    "(BAUD 1200..4000000, PARITY N|E|O, DATA 5..8, STOP 1|2)";

[[noreturn]] void Fail(std::string_view text, const std::string& why) {
  throw std::invalid_argument("ParseModbusEndpoint: '" + std::string(text) + "': " + why + "; " + kForms);
}

bool ParseInt(std::string_view text, int low, int high, int& value) {
  const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
  return error == std::errc() && end == text.data() + text.size() && value >= low && value <= high;
}

std::vector<std::string_view> Split(std::string_view text, char separator) {
  std::vector<std::string_view> parts;
  std::size_t start = 0;
  while (true) {
    const auto next = text.find(separator, start);
    parts.push_back(
        text.substr(start, next == std::string_view::npos ? std::string_view::npos : next - start));
    if (next == std::string_view::npos) return parts;
    start = next + 1;
  }
}

}  // namespace

std::string ModbusEndpoint::ToString() const {
  if (kind == Kind::kTcp) return "tcp:" + host + ":" + std::to_string(port);
  return "rtu:" + device + ":" + std::to_string(baud_bit_per_s) + ":" + std::string(1, parity) + ":" +
         std::to_string(data_bits) + ":" + std::to_string(stop_bits);
}

ModbusEndpoint ParseModbusEndpoint(std::string_view text) {
  ModbusEndpoint endpoint;
  if (text.starts_with("tcp:")) {
    const std::string_view rest = text.substr(4);
    const auto colon = rest.rfind(':');
    if (colon == std::string_view::npos || colon == 0) Fail(text, "expected HOST:PORT");
    endpoint.kind = ModbusEndpoint::Kind::kTcp;
    endpoint.host = std::string(rest.substr(0, colon));
    int port = 0;
    if (!ParseInt(rest.substr(colon + 1), 1, 65535, port)) Fail(text, "port must be 1..65535");
    endpoint.port = static_cast<std::uint16_t>(port);
    return endpoint;
  }
  if (text.starts_with("rtu:")) {
    const auto parts = Split(text.substr(4), ':');
    if (parts.size() != 5 || parts[0].empty()) Fail(text, "expected 5 fields after rtu:");
    endpoint.kind = ModbusEndpoint::Kind::kRtu;
    endpoint.device = std::string(parts[0]);
    if (!ParseInt(parts[1], 1200, 4'000'000, endpoint.baud_bit_per_s))
      Fail(text, "baud outside 1200..4000000");
    if (parts[2].size() != 1 || std::string_view("NEO").find(parts[2][0]) == std::string_view::npos) {
      Fail(text, "parity must be N, E or O");
    }
    endpoint.parity = parts[2][0];
    if (!ParseInt(parts[3], 5, 8, endpoint.data_bits)) Fail(text, "data bits outside 5..8");
    if (!ParseInt(parts[4], 1, 2, endpoint.stop_bits)) Fail(text, "stop bits must be 1 or 2");
    return endpoint;
  }
  Fail(text, "unknown transport");
}

void LibmodbusPortOptions::Validate() const {
  if (unit_id < 1 || unit_id > 247) {
    throw std::invalid_argument("LibmodbusPortOptions: unit_id " + std::to_string(unit_id) +
                                " outside 1..247");
  }
  if (response_timeout.count() < 1 || response_timeout.count() > 10000) {
    throw std::invalid_argument("LibmodbusPortOptions: response_timeout " +
                                std::to_string(response_timeout.count()) + " ms outside 1..10000 ms");
  }
}

LibmodbusPort::LibmodbusPort(const ModbusEndpoint& endpoint, const LibmodbusPortOptions& options)
    : name_(endpoint.ToString()) {
  options.Validate();
  if (endpoint.kind == ModbusEndpoint::Kind::kTcp) {
    context_ = modbus_new_tcp_pi(endpoint.host.c_str(), std::to_string(endpoint.port).c_str());
  } else {
    context_ = modbus_new_rtu(endpoint.device.c_str(), endpoint.baud_bit_per_s, endpoint.parity,
                              endpoint.data_bits, endpoint.stop_bits);
  }
  if (context_ == nullptr) {
    throw std::runtime_error("LibmodbusPort: cannot create a context for " + name_ + ": " +
                             modbus_strerror(errno));
  }
  modbus_set_slave(context_, options.unit_id);
  const auto ms = options.response_timeout.count();
  modbus_set_response_timeout(context_, static_cast<std::uint32_t>(ms / 1000),
                              static_cast<std::uint32_t>((ms % 1000) * 1000));
}

LibmodbusPort::~LibmodbusPort() {
  Close();
  modbus_free(context_);
}

HalStatus LibmodbusPort::Connect() {
  if (connected_) return HalStatus::Ok();
  if (modbus_connect(context_) != 0) {
    return HalStatus::Format(HalCode::kIo, "connect %s: %s", name_.c_str(), modbus_strerror(errno));
  }
  connected_ = true;
  return HalStatus::Ok();
}

void LibmodbusPort::Close() {
  if (connected_) modbus_close(context_);
  connected_ = false;
}

HalStatus LibmodbusPort::Failure(const char* operation, std::uint16_t address) {
  const int error = errno;
  HalCode code = HalCode::kIo;
  if (error == ETIMEDOUT) {
    code = HalCode::kTimeout;
  } else if (error > MODBUS_ENOBASE && error < EMBBADCRC) {
    code = HalCode::kRemote;  // a Modbus exception (illegal address, ...) or bad response
  }
  if (code != HalCode::kRemote) Close();  // reconnect on the next call
  return HalStatus::Format(code, "%s at address %u on %s: %s", operation, address, name_.c_str(),
                           modbus_strerror(error));
}

HalStatus LibmodbusPort::ReadDiscreteInputs(std::uint16_t address, std::span<std::uint8_t> out) {
  if (!connected_) return HalStatus(HalCode::kClosed, "not connected: " + name_);
  if (modbus_read_input_bits(context_, address, static_cast<int>(out.size()), out.data()) < 0) {
    return Failure("read discrete inputs", address);
  }
  return HalStatus::Ok();
}

HalStatus LibmodbusPort::ReadCoils(std::uint16_t address, std::span<std::uint8_t> out) {
  if (!connected_) return HalStatus(HalCode::kClosed, "not connected: " + name_);
  if (modbus_read_bits(context_, address, static_cast<int>(out.size()), out.data()) < 0) {
    return Failure("read coils", address);
  }
  return HalStatus::Ok();
}

HalStatus LibmodbusPort::WriteCoil(std::uint16_t address, bool value) {
  if (!connected_) return HalStatus(HalCode::kClosed, "not connected: " + name_);
  if (modbus_write_bit(context_, address, value ? 1 : 0) < 0) return Failure("write coil", address);
  return HalStatus::Ok();
}

HalStatus LibmodbusPort::ReadInputRegisters(std::uint16_t address, std::span<std::uint16_t> out) {
  if (!connected_) return HalStatus(HalCode::kClosed, "not connected: " + name_);
  if (modbus_read_input_registers(context_, address, static_cast<int>(out.size()), out.data()) < 0) {
    return Failure("read input registers", address);
  }
  return HalStatus::Ok();
}

HalStatus LibmodbusPort::ReadHoldingRegisters(std::uint16_t address, std::span<std::uint16_t> out) {
  if (!connected_) return HalStatus(HalCode::kClosed, "not connected: " + name_);
  if (modbus_read_registers(context_, address, static_cast<int>(out.size()), out.data()) < 0) {
    return Failure("read holding registers", address);
  }
  return HalStatus::Ok();
}

HalStatus LibmodbusPort::WriteRegister(std::uint16_t address, std::uint16_t value) {
  if (!connected_) return HalStatus(HalCode::kClosed, "not connected: " + name_);
  if (modbus_write_register(context_, address, value) < 0) return Failure("write register", address);
  return HalStatus::Ok();
}

}  // namespace ioct::hal
