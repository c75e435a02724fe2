#include "ioct/hal/libmodbus_port.h"

#include <doctest/doctest.h>
#include <modbus.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <stdexcept>
#include <thread>

#include "test_ports.h"

using namespace ioct::hal;
using namespace std::chrono_literals;

namespace {

// A libmodbus TCP server on loopback in a thread: 16 entries per table, one client.
class Server {
 public:
  explicit Server(std::uint16_t port) : port_(port) {
    context_ = modbus_new_tcp("127.0.0.1", port);
    mapping_ = modbus_mapping_new(16, 16, 16, 16);
    listen_fd_ = modbus_tcp_listen(context_, 1);
    REQUIRE(listen_fd_ >= 0);
    mapping_->tab_input_bits[2] = 1;
    mapping_->tab_input_registers[1] = 0xBEEF;
    thread_ = std::thread([this] { Serve(); });
  }
  ~Server() {
    stop_ = true;
    ::shutdown(listen_fd_, SHUT_RDWR);
    thread_.join();
    ::close(listen_fd_);
    modbus_mapping_free(mapping_);
    modbus_free(context_);
  }
  modbus_mapping_t* mapping() { return mapping_; }

 private:
  void Serve() {
    int fd = listen_fd_;
    if (modbus_tcp_accept(context_, &fd) < 0) return;
    std::array<std::uint8_t, MODBUS_TCP_MAX_ADU_LENGTH> query{};
    while (!stop_) {
      const int length = modbus_receive(context_, query.data());
      if (length < 0) break;
      if (length > 0) modbus_reply(context_, query.data(), length, mapping_);
    }
    modbus_close(context_);
  }
  std::uint16_t port_;
  modbus_t* context_ = nullptr;
  modbus_mapping_t* mapping_ = nullptr;
  int listen_fd_ = -1;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace

TEST_CASE("ParseModbusEndpoint reads TCP and RTU endpoints") {
  const ModbusEndpoint tcp = ParseModbusEndpoint("tcp:127.0.0.1:1502");
  CHECK(tcp.kind == ModbusEndpoint::Kind::kTcp);
  CHECK(tcp.host == "127.0.0.1");
  CHECK(tcp.port == 1502);
  const ModbusEndpoint rtu = ParseModbusEndpoint("rtu:/dev/ttyUSB0:19200:E:8:1");
  CHECK(rtu.kind == ModbusEndpoint::Kind::kRtu);
  CHECK(rtu.device == "/dev/ttyUSB0");
  CHECK(rtu.baud_bit_per_s == 19200);
  CHECK(rtu.parity == 'E');
  CHECK(ParseModbusEndpoint(rtu.ToString()).ToString() == rtu.ToString());
}

TEST_CASE("ParseModbusEndpoint rejects bad fields with the accepted range") {
  for (const char* text :
       {"", "udp:1.2.3.4:5", "tcp:1502", "tcp:host:0", "tcp:host:99999", "rtu:/dev/x:9600:N:8",
        "rtu:/dev/x:100:N:8:1", "rtu:/dev/x:9600:X:8:1", "rtu:/dev/x:9600:N:9:1", "rtu:/dev/x:9600:N:8:3"}) {
    CAPTURE(text);
    CHECK_THROWS_AS(ParseModbusEndpoint(text), std::invalid_argument);
  }
}

TEST_CASE("LibmodbusPortOptions rejects unit ids and timeouts out of range") {
  LibmodbusPortOptions options;
  options.unit_id = 0;
  CHECK_THROWS_AS(options.Validate(), std::invalid_argument);
  options.unit_id = 1;
  options.response_timeout = 0ms;
  CHECK_THROWS_AS(options.Validate(), std::invalid_argument);
}

TEST_CASE("LibmodbusPort reads and writes every table of a libmodbus server") {
  const std::uint16_t port = ioct::testing::UniquePort();
  Server server(port);
  LibmodbusPort modbus(ParseModbusEndpoint("tcp:127.0.0.1:" + std::to_string(port)));
  std::array<std::uint8_t, 3> bits{};
  CHECK(modbus.ReadDiscreteInputs(0, bits).code() == HalCode::kClosed);
  REQUIRE(modbus.Connect().ok());
  REQUIRE(modbus.ReadDiscreteInputs(0, bits).ok());
  CHECK(bits[2] == 1);
  std::array<std::uint16_t, 2> registers{};
  REQUIRE(modbus.ReadInputRegisters(0, registers).ok());
  CHECK(registers[1] == 0xBEEF);
  REQUIRE(modbus.WriteCoil(3, true).ok());
  REQUIRE(modbus.ReadCoils(3, std::span<std::uint8_t>(bits.data(), 1)).ok());
  CHECK(bits[0] == 1);
  REQUIRE(modbus.WriteRegister(5, 4321).ok());
  REQUIRE(modbus.ReadHoldingRegisters(5, std::span<std::uint16_t>(registers.data(), 1)).ok());
  CHECK(registers[0] == 4321);
  // Beyond the server's 16 registers: a Modbus exception (illegal data address), connection kept.
  const HalStatus beyond = modbus.ReadHoldingRegisters(15, registers);
  CHECK(beyond.code() == HalCode::kRemote);
  CHECK(std::string(beyond.message()).find("address 15") != std::string::npos);
  CHECK(modbus.connected());
}

TEST_CASE("LibmodbusPort reports a refused connection and a silent server as failures") {
  LibmodbusPort refused(ParseModbusEndpoint("tcp:127.0.0.1:" + std::to_string(ioct::testing::UniquePort())));
  CHECK(refused.Connect().code() == HalCode::kIo);
  // A socket that accepts connections (backlog) but never answers.
  const int silent = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  const std::uint16_t port = ioct::testing::UniquePort();
  address.sin_port = htons(port);
  REQUIRE(::bind(silent, reinterpret_cast<sockaddr*>(&address), sizeof(address)) == 0);
  REQUIRE(::listen(silent, 1) == 0);
  LibmodbusPortOptions options;
  options.response_timeout = 50ms;
  LibmodbusPort port_to_silent(ParseModbusEndpoint("tcp:127.0.0.1:" + std::to_string(port)), options);
  REQUIRE(port_to_silent.Connect().ok());
  std::array<std::uint8_t, 1> bits{};
  CHECK(port_to_silent.ReadDiscreteInputs(0, bits).code() == HalCode::kTimeout);
  CHECK_FALSE(port_to_silent.connected());
  ::close(silent);
}
