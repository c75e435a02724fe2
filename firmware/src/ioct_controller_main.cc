// ioct-controller: the deterministic motion controller process (docs/controller.md).
//   ioct-controller --config FILE --listen tcp:127.0.0.1:PORT --can udp_multicast:GROUP:PORT
//                   (--modbus tcp:127.0.0.1:PORT | --simulated-safety-io)
//                   [--stats-json FILE] [--rt-priority N] [--run-seconds S]
// Fails closed: without the safety I/O module (--modbus) it refuses to start unless --simulated-safety-io
// says so explicitly, and it refuses that flag on a real bus (socketcan).
// Threads: the cyclic (real-time) thread owns the drives; the communication thread serves the host; the
// I/O thread polls the safety I/O module. They share only lock-free queues (controller_channels.h).

#include <atomic>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <thread>

#include "ioct/drivers/io_module.h"
#include "ioct/firmware/bus_load.h"
#include "ioct/firmware/canopen_joint_bus.h"
#include "ioct/firmware/controller_config.h"
#include "ioct/firmware/controller_threads.h"
#include "ioct/firmware/cyclic_loop.h"
#include "ioct/firmware/host_link.h"
#include "ioct/firmware/motion_controller.h"
#include "ioct/firmware/safety_io_poller.h"
#include "ioct/hal/can_endpoint.h"
#include "ioct/hal/clock.h"
#include "ioct/hal/command_line.h"
#include "ioct/hal/libmodbus_port.h"
#include "ioct/proto/approval_token.h"
#include "ioct/proto/connection.h"
#include "ioct/proto/frame_codec.h"

namespace {

constexpr const char* kUsage =
    R"(usage: ioct-controller --config FILE --listen ENDPOINT --can ENDPOINT
                       (--modbus ENDPOINT | --simulated-safety-io) [options]
  --config FILE        controller configuration (JSON, docs/controller.md)
  --listen ENDPOINT    where the host connects: tcp:HOST:PORT (PORT 0: any free port) or unix:PATH
  --can ENDPOINT       socketcan:IFACE | udp_multicast:GROUP:PORT | udp_multicast
  --modbus ENDPOINT    safety I/O module (E-stop chain, foot pedal): tcp:HOST:PORT or
                       rtu:DEVICE:BAUD:PARITY:DATA:STOP; required unless --simulated-safety-io
  --simulated-safety-io
                       run without a safety I/O module: E-stop and pedal NOT monitored (E-stop read
                       released, pedal pressed); simulated bus (udp_multicast) only, refused on socketcan
  --stats-json FILE    write tick compute time / wake-up latency / period jitter percentiles at exit
  --rt-priority N      SCHED_FIFO priority of the cyclic thread, 1..99 (default 80); the safety I/O
                       thread runs one below it
  --run-seconds S      exit after S seconds, 0.001..1e7 (default: run until SIGINT/SIGTERM)
)";

std::atomic<bool> g_stop{false};
static_assert(std::atomic<bool>::is_always_lock_free, "the signal handler needs a lock-free flag");

extern "C" void OnSignal(int) { g_stop.store(true); }

[[noreturn]] void Usage(const std::string& error) {
  std::cerr << "ioct-controller: " << error << "\n\n" << kUsage;
  std::exit(2);
}

struct Options {
  std::string config_path;
  std::string listen;
  std::string can;
  std::string modbus;
  bool simulated_safety_io = false;
  std::string stats_json;
  int rt_priority = 80;
  double run_seconds = 0.0;
};

Options ParseOptions(int argc, char** argv) {
  Options options;
  for (int i = 1; i < argc; ++i) {
    const std::string flag = argv[i];
    if (flag == "--help" || flag == "-h") {
      std::cout << kUsage;
      std::exit(0);
    }
    if (flag == "--simulated-safety-io") {  // the one flag without a value
      options.simulated_safety_io = true;
      continue;
    }
    if (i + 1 >= argc) Usage(flag + " needs a value (or is unknown)");
    const std::string value = argv[++i];
    if (flag == "--config") {
      options.config_path = value;
    } else if (flag == "--listen") {
      options.listen = value;
    } else if (flag == "--can") {
      options.can = value;
    } else if (flag == "--modbus") {
      options.modbus = value;
    } else if (flag == "--stats-json") {
      options.stats_json = value;
    } else if (flag == "--rt-priority") {
      options.rt_priority = ioct::hal::ParseInt(flag, value, 1, 99);
    } else if (flag == "--run-seconds") {
      options.run_seconds = ioct::hal::ParseNumber(flag, value, 1e-3, 1e7);
    } else {
      Usage("unknown option " + flag);
    }
  }
  if (options.config_path.empty()) Usage("--config is required");
  if (options.listen.empty()) Usage("--listen is required");
  if (options.can.empty()) Usage("--can is required (the controller always talks CAN; use ioct-drive-sim)");
  // Fail closed (docs/safety.md): no motion without the E-stop and the dead-man pedal, unless asked for.
  if (!options.modbus.empty() && options.simulated_safety_io)
    Usage("--modbus and --simulated-safety-io exclude each other: give the safety I/O module or neither");
  if (options.modbus.empty() && !options.simulated_safety_io) {
    Usage(
        "no safety I/O: --modbus ENDPOINT is required (the I/O module with the E-stop chain and the foot "
        "pedal: tcp:HOST:PORT or rtu:DEVICE:BAUD:PARITY:DATA:STOP). To run on the simulated bus with E-stop "
        "and pedal not monitored, pass --simulated-safety-io");
  }
  if (options.simulated_safety_io) {
    ioct::hal::CanEndpoint can;
    try {
      can = ioct::hal::ParseCanEndpoint(options.can);
    } catch (const std::exception& error) {
      Usage(std::string("--can: ") + error.what());
    }
    if (can.kind != ioct::hal::CanEndpoint::Kind::kUdpMulticast) {
      Usage("--simulated-safety-io is refused on " + can.ToString() +
            ": a real bus moves real drives, and needs the safety I/O module (--modbus ENDPOINT); the flag "
            "is for the simulated bus (udp_multicast) only");
    }
  }
  return options;
}

void Log(const char* level, const std::string& text) {
  std::fprintf(stderr, "ioct-controller: %s: %s\n", level, text.c_str());
  std::fflush(stderr);
}

int Run(const Options& options) {
  using namespace ioct;
  const firmware::ControllerConfig config = firmware::LoadControllerConfig(options.config_path);
  if (config.approval_key_file.empty()) {
    throw std::invalid_argument("ioct-controller: approval_key_file is required in " + options.config_path +
                                " (the key shared with the host, ioct/proto/approval_token.h)");
  }
  proto::ApprovalKey key = proto::ApprovalKey::FromFile(config.approval_key_file);
  const firmware::BusLoad load =
      firmware::ComputeBusLoad({.joint_count = static_cast<int>(config.joints.size()),
                                .period = config.period,
                                .bitrate_bit_per_s = config.can_bitrate_bit_per_s,
                                .drive_heartbeat_period = config.drive_heartbeat_period,
                                .controller_heartbeat_period = config.controller_heartbeat_period});
  char line[256];
  std::snprintf(line, sizeof line,
                "cycle %lld us, %d frames / %d bits per cycle, bus load %.1f %% of %u bit/s",
                static_cast<long long>(config.period.count()), load.frames_per_cycle, load.bits_per_cycle,
                100.0 * load.load, config.can_bitrate_bit_per_s);
  Log("info", line);
  std::snprintf(line, sizeof line,
                "heartbeat of node %u every %lld ms; the drives quick-stop after %lld ms without it "
                "(0x1016, 0x6007 = 3)",
                config.controller_node_id, static_cast<long long>(config.controller_heartbeat_period.count()),
                static_cast<long long>(config.drive_supervision_timeout.count()));
  Log("info", line);
  if (config.drive_rpdo_timeout.count() > 0) {
    std::snprintf(line, sizeof line,
                  "the drives quick-stop after %lld ms without an RPDO (0x1400:05, 0x6007 = 3)",
                  static_cast<long long>(config.drive_rpdo_timeout.count()));
  } else {
    std::snprintf(line, sizeof line, "drive_rpdo_timeout_ms = 0: the drives do not supervise the RPDOs");
  }
  Log("info", line);

  hal::PosixClock clock;
  std::unique_ptr<hal::CanBus> can = hal::OpenCanBus(hal::ParseCanEndpoint(options.can));
  firmware::CanopenJointBus joints(config, *can);

  std::unique_ptr<hal::LibmodbusPort> modbus_port;
  std::unique_ptr<drivers::IoModule> io_module;
  if (!options.simulated_safety_io) {  // ParseOptions: then --modbus is given
    modbus_port = std::make_unique<hal::LibmodbusPort>(hal::ParseModbusEndpoint(options.modbus));
    io_module = std::make_unique<drivers::IoModule>(*modbus_port, clock);
    if (const drivers::DriverStatus opened = io_module->Open(); !opened.ok()) {
      Log("warning", "safety I/O module on " + options.modbus + " not answering yet (" + opened.ToString() +
                         "): drives stay disabled until it does");
    }
    Log("info", "safety I/O on " + options.modbus + ", polled every " +
                    std::to_string(firmware::kSafetyIoPollInterval.count()) + " ms; a sample older than " +
                    std::to_string(config.safety_io_max_age.count()) + " ms is lost I/O");
  } else {
    Log("warning",
        "--simulated-safety-io: E-stop and foot pedal are NOT monitored by this controller "
        "(E-stop read released, pedal pressed); simulated bus only");
  }

  proto::LinkResult<proto::Endpoint> endpoint = proto::Endpoint::Parse(options.listen);
  if (!endpoint.ok()) Usage("--listen: " + endpoint.status().ToString());
  proto::LinkResult<proto::Listener> listener =
      proto::Listener::Listen(endpoint.value(), proto::kMaxMotionMessageBytes);
  if (!listener.ok()) {
    Log("error", "cannot listen on " + options.listen + ": " + listener.status().ToString());
    return 1;
  }

  auto channels = std::make_unique<firmware::ControllerChannels>();
  firmware::MotionController controller(
      config, joints, *channels,
      io_module ? firmware::SafetyIoSource::kModule : firmware::SafetyIoSource::kSimulated);
  firmware::HostLink link(std::move(listener.value()), config, std::move(key), *channels);

  // The cyclic thread owns the drives from their start-up to their release (controller_threads.h); the
  // I/O thread starts once they have started.
  firmware::CyclicLoop loop(clock, controller, config.period);
  std::optional<firmware::SafetyIoPoller> poller;
  if (io_module) poller.emplace(*io_module, *channels, clock);
  firmware::ControllerThreads threads(
      loop, poller ? &*poller : nullptr,
      {.rt_priority = options.rt_priority,
       .start_drives = [&] { return joints.Start(clock); },
       .release_drives =
           [&] {
             if (const drivers::DriverStatus released = joints.Shutdown(clock); !released.ok()) {
               Log("warning", "drive shutdown: " + released.ToString());
             } else {
               Log("info", "drives quick-stopped and released (their supervision of the controller ended)");
             }
           },
       .log = Log});
  if (const drivers::DriverStatus status = threads.Start(g_stop); !status.ok()) {
    Log("error", "drive start-up on " + options.can + " failed: " + status.ToString());
    return 1;
  }
  Log("info", "drives configured and started on " + options.can);
  Log("info", "listening on " + link.endpoint().ToString());

  std::thread communication([&] { link.Run(g_stop); });

  const auto start = std::chrono::steady_clock::now();
  while (!g_stop.load()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    if (options.run_seconds > 0.0 &&
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() >=
            options.run_seconds) {
      g_stop.store(true);
    }
  }
  threads.Join();
  communication.join();

  Log("info", "timing: " + loop.statistics().ToText());
  if (joints.send_failures() > 0) Log("info", "CAN send failures: " + std::to_string(joints.send_failures()));
  if (!options.stats_json.empty()) {
    std::ofstream out(options.stats_json);
    out << loop.statistics().ToJson(config.period) << "\n";
    if (!out) Log("error", "cannot write " + options.stats_json);
  }
  return 0;
}

// ParseOptions, a refused flag value (ioct/hal/command_line.h) ending in Usage.
Options ParseOptionsOrUsage(int argc, char** argv) {
  try {
    return ParseOptions(argc, argv);
  } catch (const ioct::hal::CommandLineError& error) {
    Usage(error.what());
  }
}

}  // namespace

int main(int argc, char** argv) {
  const Options options = ParseOptionsOrUsage(argc, argv);
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  try {
    return Run(options);
  } catch (const std::exception& error) {
    Log("error", error.what());
    return 1;
  }
}
