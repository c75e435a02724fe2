// ioct-modbus-sim: the safety I/O module (foot pedal, E-stop chain) as a libmodbus TCP server on
// loopback. Register map: docs/modbus_register_map.md (the same constants as drivers/io_module.h).
// Inputs are set at run time through the simulator's control holding registers 100..103 (any Modbus
// client can write them) or stdin lines: "approval 0|1", "deadman 0|1", "estop 0|1" (1 = pressed),
// "freeze 0|1" (stop the alive counter), "status", "quit".
#include <modbus.h>
#include <poll.h>
#include <sys/select.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "ioct/drivers/io_module.h"
#include "ioct/hal/command_line.h"
#include "ioct/hal/libmodbus_port.h"
#include "ioct/hal/realtime.h"

namespace {

namespace io_map = ioct::drivers::io_map;

// Simulator-only holding registers (not on the real module).
constexpr int kSimApproval = 100;
constexpr int kSimDeadMan = 101;
constexpr int kSimEstopPressed = 102;
constexpr int kSimFreezeCounter = 103;
constexpr int kHoldingRegisterCount = 104;
constexpr std::uint16_t kFirmwareVersion = 0x0102;

volatile std::sig_atomic_t g_stop = 0;
void OnSignal(int) { g_stop = 1; }

constexpr const char* kUsage = R"(usage: ioct-modbus-sim --endpoint tcp:HOST:PORT [options]
  --endpoint tcp:HOST:PORT   listen address (e.g. tcp:127.0.0.1:1502); RTU is not simulated
  --unit-id N                answer only this unit id 1..247 (default: any)
  --approval 0|1             initial pedal approval contact (default 0)
  --deadman 0|1              initial dead-man contact (default 0)
  --estop-pressed 0|1        initial E-stop (default 0: chain closed)
  --no-stdin                 do not read commands from stdin
  --rt-priority N            SCHED_FIFO priority of the server loop, 1..99, or 0 for normal scheduling
                             (default 0: at SCHED_FIFO it starved its Modbus clients beside background
                             load, docs/safety.md)
Control: write holding registers 100 approval, 101 dead-man, 102 E-stop pressed, 103 freeze alive counter
(0/1), or stdin lines "approval 1", "deadman 1", "estop 1", "freeze 1", "status", "quit".
)";

[[noreturn]] void Usage(const std::string& error) {
  std::cerr << "ioct-modbus-sim: " << error << "\n\n" << kUsage;
  std::exit(2);
}

}  // namespace

int main(int argc, char** argv) {
  std::string endpoint_text;
  int unit_id = -1;
  int approval = 0, deadman = 0, estop = 0;
  bool read_stdin = true;
  int rt_priority = 0;
  try {
    for (int i = 1; i < argc; ++i) {
      const std::string flag = argv[i];
      if (flag == "--help" || flag == "-h") {
        std::cout << kUsage;
        return 0;
      }
      if (flag == "--no-stdin") {
        read_stdin = false;
        continue;
      }
      if (i + 1 >= argc) Usage(flag + " needs a value (or is unknown)");
      const std::string value = argv[++i];
      if (flag == "--endpoint") {
        endpoint_text = value;
      } else if (flag == "--unit-id") {
        unit_id = ioct::hal::ParseInt(flag, value, 1, 247);
      } else if (flag == "--approval") {
        approval = ioct::hal::ParseInt(flag, value, 0, 1);
      } else if (flag == "--deadman") {
        deadman = ioct::hal::ParseInt(flag, value, 0, 1);
      } else if (flag == "--estop-pressed") {
        estop = ioct::hal::ParseInt(flag, value, 0, 1);
      } else if (flag == "--rt-priority") {
        rt_priority = ioct::hal::ParseInt(flag, value, 0, 99);
      } else {
        Usage("unknown option " + flag);
      }
    }
  } catch (const ioct::hal::CommandLineError& error) {
    Usage(error.what());
  }
  if (endpoint_text.empty()) Usage("--endpoint is required");
  ioct::hal::ModbusEndpoint endpoint;
  try {
    endpoint = ioct::hal::ParseModbusEndpoint(endpoint_text);
  } catch (const std::exception& error) {
    Usage(error.what());
  }
  if (endpoint.kind != ioct::hal::ModbusEndpoint::Kind::kTcp) Usage("only tcp: endpoints are simulated");

  modbus_t* context = modbus_new_tcp_pi(endpoint.host.c_str(), std::to_string(endpoint.port).c_str());
  modbus_mapping_t* mapping =
      modbus_mapping_new_start_address(0, io_map::kCoilCount, 0, io_map::kInputCount, 0,
                                       kHoldingRegisterCount, 0, io_map::kInputRegisterCount);
  if (context == nullptr || mapping == nullptr) {
    std::cerr << "ioct-modbus-sim: libmodbus: " << modbus_strerror(errno) << std::endl;
    return 1;
  }
  const int server = modbus_tcp_pi_listen(context, 4);
  if (server < 0) {
    std::cerr << "ioct-modbus-sim: listen on " << endpoint.ToString() << ": " << modbus_strerror(errno)
              << std::endl;
    return 1;
  }
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  std::signal(SIGPIPE, SIG_IGN);
  mapping->tab_registers[kSimApproval] = static_cast<std::uint16_t>(approval);
  mapping->tab_registers[kSimDeadMan] = static_cast<std::uint16_t>(deadman);
  mapping->tab_registers[kSimEstopPressed] = static_cast<std::uint16_t>(estop);
  mapping->tab_input_registers[io_map::kRegisterFirmwareVersion] = kFirmwareVersion;
  mapping->tab_input_registers[io_map::kRegisterDeviceId] = io_map::kDeviceId;
  // Real-time priority and locked memory before serving anyone (as ioct-drive-sim): a real I/O module
  // answers whatever the host does; a simulated one starved by other work makes the controller's
  // samples go stale, and it latches IO_LOST.
  ioct::hal::RealtimeStatus realtime;
  if (rt_priority > 0) realtime = ioct::hal::EnableRealtime(rt_priority);
  std::cout << "ioct-modbus-sim: serving the I/O module on " << endpoint.ToString() << std::endl;
  // Reported after the "serving" line, which peers wait for as the first line.
  if (rt_priority > 0 && realtime.warning.empty()) {
    std::cout << "ioct-modbus-sim: server loop at SCHED_FIFO priority " << rt_priority << ", memory locked"
              << std::endl;
  } else if (rt_priority > 0) {
    std::cerr << "ioct-modbus-sim: warning: " << realtime.warning
              << " (answers may be late when the machine is loaded)" << std::endl;
  }

  using Clock = std::chrono::steady_clock;
  auto next_tick = Clock::now();
  auto last_request = Clock::now();
  std::vector<int> clients;
  std::string stdin_buffer;
  std::uint8_t query[MODBUS_TCP_MAX_ADU_LENGTH];
  const auto apply_inputs = [&] {
    mapping->tab_input_bits[io_map::kInputPedalApproval] = mapping->tab_registers[kSimApproval] != 0;
    mapping->tab_input_bits[io_map::kInputPedalDeadMan] = mapping->tab_registers[kSimDeadMan] != 0;
    mapping->tab_input_bits[io_map::kInputEstopChainClosed] = mapping->tab_registers[kSimEstopPressed] == 0;
  };
  const auto status_line = [&] {
    std::ostringstream out;
    out << "approval " << int(mapping->tab_input_bits[0]) << " deadman " << int(mapping->tab_input_bits[1])
        << " estop_chain_closed " << int(mapping->tab_input_bits[2]) << " alive "
        << mapping->tab_input_registers[0] << " lamps " << int(mapping->tab_bits[0])
        << int(mapping->tab_bits[1]) << int(mapping->tab_bits[2]);
    return out.str();
  };
  apply_inputs();
  while (!g_stop) {
    fd_set read_set;
    FD_ZERO(&read_set);
    FD_SET(server, &read_set);
    int highest = server;
    for (int client : clients) {
      FD_SET(client, &read_set);
      highest = std::max(highest, client);
    }
    if (read_stdin) {
      FD_SET(STDIN_FILENO, &read_set);
      highest = std::max(highest, STDIN_FILENO);
    }
    timeval wait{0, 2000};
    const int ready = ::select(highest + 1, &read_set, nullptr, nullptr, &wait);
    if (ready < 0 && errno != EINTR) break;
    const auto now = Clock::now();
    while (now >= next_tick) {  // alive counter: +1 every 10 ms unless frozen
      if (mapping->tab_registers[kSimFreezeCounter] == 0)
        ++mapping->tab_input_registers[io_map::kRegisterAliveCounter];
      next_tick += std::chrono::milliseconds(10);
    }
    const std::uint16_t watchdog_ms = mapping->tab_registers[io_map::kRegisterWatchdogTimeoutMs];
    if (watchdog_ms != 0 && now - last_request > std::chrono::milliseconds(watchdog_ms)) {
      for (int coil = 0; coil < io_map::kCoilCount; ++coil) mapping->tab_bits[coil] = 0;  // outputs drop
    }
    if (ready <= 0) continue;
    if (FD_ISSET(server, &read_set)) {
      const int client = modbus_tcp_pi_accept(context, const_cast<int*>(&server));
      if (client >= 0) clients.push_back(client);
    }
    for (std::size_t i = 0; i < clients.size();) {
      if (!FD_ISSET(clients[i], &read_set)) {
        ++i;
        continue;
      }
      modbus_set_socket(context, clients[i]);
      const int length = modbus_receive(context, query);
      if (length > 0) {
        const int unit = query[6];  // MBAP header: unit identifier
        if (unit_id < 0 || unit == unit_id || unit == 0 || unit == 0xFF) {
          modbus_reply(context, query, length, mapping);
          last_request = Clock::now();
          apply_inputs();
        }
        ++i;
      } else if (length < 0) {
        ::close(clients[i]);
        clients.erase(clients.begin() + static_cast<std::ptrdiff_t>(i));
      } else {
        ++i;  // a request for another unit (ignored)
      }
    }
    if (read_stdin && FD_ISSET(STDIN_FILENO, &read_set)) {
      char buffer[256];
      const ssize_t size = ::read(STDIN_FILENO, buffer, sizeof(buffer));
      if (size <= 0) {
        read_stdin = false;  // EOF: keep serving
        continue;
      }
      stdin_buffer.append(buffer, static_cast<std::size_t>(size));
      for (auto end = stdin_buffer.find('\n'); end != std::string::npos; end = stdin_buffer.find('\n')) {
        std::istringstream line(stdin_buffer.substr(0, end));
        stdin_buffer.erase(0, end + 1);
        std::string command;
        int value = -1;
        line >> command >> value;
        const int registers[] = {kSimApproval, kSimDeadMan, kSimEstopPressed, kSimFreezeCounter};
        const char* names[] = {"approval", "deadman", "estop", "freeze"};
        bool known = false;
        for (int k = 0; k < 4; ++k) {
          if (command == names[k] && (value == 0 || value == 1)) {
            mapping->tab_registers[registers[k]] = static_cast<std::uint16_t>(value);
            known = true;
          }
        }
        apply_inputs();
        if (command == "quit") g_stop = 1;
        if (command == "status" || known) {
          std::cout << status_line() << std::endl;
        } else if (command != "quit" && !command.empty()) {
          std::cout << "error: expected approval|deadman|estop|freeze 0|1, status or quit" << std::endl;
        }
      }
    }
  }
  for (int client : clients) ::close(client);
  ::close(server);
  modbus_mapping_free(mapping);
  modbus_free(context);
  std::cout << "ioct-modbus-sim: stopped" << std::endl;
  return 0;
}
