#include "drive_sim_options.h"

#include <cstdlib>
#include <iostream>
#include <sstream>
#include <stdexcept>

#include "ioct/hal/command_line.h"

namespace ioct::tools {
namespace {

constexpr const char* kUsage = R"(usage: ioct-drive-sim --can ENDPOINT --nodes LIST [options]

Serves CiA 402 servo drives (node ids LIST, e.g. 1,2,3) on ENDPOINT until killed (SIGINT/SIGTERM).
  --can ENDPOINT               socketcan:IFACE | udp_multicast:GROUP:PORT (required)
  --nodes LIST                 comma-separated node ids 1..127 (required)
  --seed N                     seed of the positioning error and frame drops (default 1)
  --counts-per-um X            encoder resolution (default 10 = 0.1 um/count)
  --max-speed-um-per-s X       stage speed limit (default 20000)
  --lag-ms X                   stage first-order lag (default 2)
  --error-mean-um X            unseen positioning error magnitude mean (default 5)
  --error-sd-um X              ... standard deviation (default 2)
  --heartbeat-ms N             initial 0x1017 (default 100; 0 = none)
  --initial-position-um LIST   per node, comma-separated (default 0)
  --step-us N                  simulation step (default 1000)
  --rt-priority N              SCHED_FIFO priority of the step loop, 1..99, or 0 for normal scheduling
                               (default 70, below the controller's 80); without the permission
                               (CAP_SYS_NICE) it runs normally and says so
  --truth-file PATH            rewrite PATH atomically at --truth-hz with true joint positions (JSON)
  --truth-hz X                 default 100
  --control-port N             accept run-time commands as UDP datagrams on 127.0.0.1:N (reply per datagram)
  --no-stdin                   do not read run-time commands from stdin
  --drop-percent P             drop P % of every node's outgoing frames
  --delay-ms N                 delay every node's outgoing frames by N ms
  --fault-at NODE:SECONDS[:CODE]   raise a drive fault (EMCY CODE, hex, default 1000) at SECONDS
  --silent-at NODE:SECONDS     node goes silent at SECONDS
  --busoff-at SECONDS[:MS]     bus-off episode of MS (default 1000) at SECONDS
Run-time commands (stdin lines or UDP datagrams): fault NODE [CODE] | silent NODE on|off |
  drop NODE PERCENT | delay NODE MS | busoff MS | status | quit   (NODE 0 = all nodes)
)";

[[noreturn]] void Usage(const std::string& error) {
  std::cerr << "ioct-drive-sim: " << error << "\n\n" << kUsage;
  std::exit(2);
}

std::vector<std::string> Split(const std::string& text, char separator) {
  std::vector<std::string> parts;
  std::stringstream stream(text);
  std::string part;
  while (std::getline(stream, part, separator)) parts.push_back(part);
  return parts;
}

}  // namespace

DriveSimOptions ParseDriveSimOptions(int argc, char** argv) {
  DriveSimOptions o;
  try {
    for (int i = 1; i < argc; ++i) {
      const std::string flag = argv[i];
      if (flag == "--help" || flag == "-h") {
        std::cout << kUsage;
        std::exit(0);
      }
      if (flag == "--no-stdin") {
        o.read_stdin = false;
        continue;
      }
      if (i + 1 >= argc) Usage(flag + " needs a value (or is unknown)");
      const std::string value = argv[++i];
      if (flag == "--can") {
        o.can = value;
      } else if (flag == "--nodes") {
        for (const std::string& part : Split(value, ','))
          o.nodes.push_back(hal::ParseInt(flag, part, 1, 127));
      } else if (flag == "--seed") {
        o.drive.seed = hal::ParseUnsigned(flag, value);
      } else if (flag == "--counts-per-um") {
        o.drive.counts_per_um = hal::ParseNumber(flag, value, 1e-3, 1e4);
      } else if (flag == "--max-speed-um-per-s") {
        o.drive.max_speed_um_per_s = hal::ParseNumber(flag, value, 1, 1e7);
      } else if (flag == "--lag-ms") {
        o.drive.lag_ms = hal::ParseNumber(flag, value, 0.01, 1000);
      } else if (flag == "--error-mean-um") {
        o.drive.position_error_mean_um = hal::ParseNumber(flag, value, 0, 1000);
      } else if (flag == "--error-sd-um") {
        o.drive.position_error_sd_um = hal::ParseNumber(flag, value, 0, 1000);
      } else if (flag == "--heartbeat-ms") {
        o.drive.heartbeat_ms = static_cast<std::uint16_t>(hal::ParseInt(flag, value, 0, 65535));
      } else if (flag == "--initial-position-um") {
        for (const std::string& part : Split(value, ','))
          o.initial_um.push_back(hal::ParseNumber(flag, part, -1e7, 1e7));
      } else if (flag == "--step-us") {
        o.step_us = hal::ParseInt(flag, value, 100, 100000);
      } else if (flag == "--rt-priority") {
        o.rt_priority = hal::ParseInt(flag, value, 0, 99);
      } else if (flag == "--truth-file") {
        o.truth_file = value;
      } else if (flag == "--truth-hz") {
        o.truth_hz = hal::ParseNumber(flag, value, 0.1, 1000);
      } else if (flag == "--control-port") {
        o.control_port = hal::ParseInt(flag, value, 1, 65535);
      } else if (flag == "--drop-percent") {
        o.drop_percent = hal::ParseNumber(flag, value, 0, 100);
      } else if (flag == "--delay-ms") {
        o.delay_ms = hal::ParseInt(flag, value, 0, 60000);
      } else if (flag == "--fault-at" || flag == "--silent-at") {
        const auto parts = Split(value, ':');
        if (parts.size() < 2 || parts.size() > (flag == "--fault-at" ? 3u : 2u))
          Usage(flag + " '" + value + "': expected NODE:SECONDS");
        TimedEvent event{flag == "--fault-at" ? TimedEvent::Kind::kFault : TimedEvent::Kind::kSilent,
                         hal::ParseInt(flag, parts[0], 1, 127), hal::ParseNumber(flag, parts[1], 0, 1e6),
                         0x1000};
        if (parts.size() == 3) event.value = hal::ParseInt(flag, "0x" + parts[2], 0, 0xFFFF);
        o.events.push_back(event);
      } else if (flag == "--busoff-at") {
        const auto parts = Split(value, ':');
        TimedEvent event{TimedEvent::Kind::kBusOff, 0, hal::ParseNumber(flag, parts[0], 0, 1e6), 1000};
        if (parts.size() == 2) event.value = hal::ParseInt(flag, parts[1], 1, 600000);
        o.events.push_back(event);
      } else {
        Usage("unknown option " + flag);
      }
    }
  } catch (const hal::CommandLineError& error) {
    Usage(error.what());
  }
  if (o.can.empty()) Usage("--can is required");
  if (o.nodes.empty()) Usage("--nodes is required");
  if (!o.initial_um.empty() && o.initial_um.size() != o.nodes.size()) {
    Usage("--initial-position-um needs one value per node (" + std::to_string(o.nodes.size()) + ")");
  }
  return o;
}

}  // namespace ioct::tools
