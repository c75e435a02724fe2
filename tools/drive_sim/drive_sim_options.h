#pragma once
// Command line of ioct-drive-sim: options, timed fault events, and the parser (docs/can.md).
#include <string>
#include <vector>

#include "simulated_drive.h"

namespace ioct::tools {

/// A fault scheduled on the command line (--fault-at, --silent-at, --busoff-at).
struct TimedEvent {
  enum class Kind { kFault, kSilent, kBusOff } kind;
  int node = 0;
  double at_s = 0;
  int value = 0;  ///< EMCY code or bus-off duration, ms
  bool done = false;
};

struct DriveSimOptions {
  std::string can;
  std::vector<int> nodes;
  std::vector<double> initial_um;
  SimulatedDriveOptions drive;
  int step_us = 1000;
  /// SCHED_FIFO priority of the step loop (1..99; 0 = normal scheduling). Real drives have processors
  /// of their own; on a shared host the simulator must not starve behind other work.
  int rt_priority = 70;
  std::string truth_file;
  double truth_hz = 100;
  int control_port = 0;
  bool read_stdin = true;
  double drop_percent = 0;
  int delay_ms = 0;
  std::vector<TimedEvent> events;
};

/// Parses the command line; prints the usage and exits 2 on any error, 0 for --help.
DriveSimOptions ParseDriveSimOptions(int argc, char** argv);

}  // namespace ioct::tools
