// ioct-drive-sim: CiA 402 servo drives on a CAN bus (simulated or real), for tests, the demo and
// bring-up rehearsal. See docs/can.md ("Drive simulator") for every option and run-time command.
#include <arpa/inet.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <condition_variable>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "drive_sim_options.h"
#include "fault_injector.h"
#include "ioct/drivers/cia402.h"
#include "ioct/hal/can_endpoint.h"
#include "ioct/hal/command_line.h"
#include "ioct/hal/realtime.h"
#include "simulated_drive.h"

namespace {

using ioct::hal::TimePoint;
using Clock = std::chrono::steady_clock;

volatile std::sig_atomic_t g_stop = 0;
void OnSignal(int) { g_stop = 1; }

using ioct::tools::DriveSimOptions;
using ioct::tools::TimedEvent;

class Simulator {
 public:
  explicit Simulator(const DriveSimOptions& options)
      : options_(options),
        bus_(ioct::hal::OpenCanBus(ioct::hal::ParseCanEndpoint(options.can))),
        faults_(*bus_, options.drive.seed) {
    faults_.SetDropPercent(0, options.drop_percent);
    faults_.SetDelay(0, std::chrono::milliseconds(options.delay_ms));
    for (std::size_t i = 0; i < options.nodes.size(); ++i) {
      ioct::tools::SimulatedDriveOptions drive = options.drive;
      drive.node_id = static_cast<std::uint8_t>(options.nodes[i]);
      if (!options.initial_um.empty()) drive.initial_position_um = options.initial_um[i];
      const std::uint8_t node = drive.node_id;
      drives_.push_back(std::make_unique<ioct::tools::SimulatedDrive>(
          drive, [this, node](const ioct::hal::CanFrame& frame) { faults_.Emit(node, frame, now_); }));
    }
    if (options.control_port > 0) OpenControlSocket();
  }

  int Run() {
    // Real-time priority and locked memory before the drives answer anyone: mlockall and the stack's
    // pre-faulting take a moment, which must not fall inside a master's configuration or enabling.
    // The drives' step loop at real-time priority: real drives keep their feedback going whatever the
    // host does; a simulated one starved by other work makes the controller latch TPDO_LOST.
    ioct::hal::RealtimeStatus realtime;
    if (options_.rt_priority > 0) realtime = ioct::hal::EnableRealtime(options_.rt_priority);
    start_ = now_ = Clock::now();
    for (auto& drive : drives_) drive->Boot(now_);
    std::cout << "ioct-drive-sim: serving nodes";
    for (int node : options_.nodes) std::cout << ' ' << node;
    std::cout << " on " << bus_->Name() << std::endl;
    // Reported after the "serving" line, which peers wait for as the first line.
    if (options_.rt_priority > 0 && realtime.warning.empty()) {
      std::cout << "ioct-drive-sim: step loop at SCHED_FIFO priority " << options_.rt_priority
                << ", memory locked" << std::endl;
    } else if (options_.rt_priority > 0) {
      std::cerr << "ioct-drive-sim: warning: " << realtime.warning
                << " (feedback may be late when the machine is loaded)" << std::endl;
    }
    const auto step = std::chrono::microseconds(options_.step_us);
    const auto truth_period =
        std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / options_.truth_hz));
    TimePoint next_step = now_ + step;
    TimePoint next_truth = now_;
    while (!g_stop) {
      ioct::hal::CanFrame frame;
      const auto wait = std::chrono::duration_cast<std::chrono::microseconds>(next_step - Clock::now());
      const ioct::hal::HalStatus status = bus_->Receive(frame, std::max(wait, std::chrono::microseconds(0)));
      now_ = Clock::now();
      if (status.ok()) {
        for (auto& drive : drives_) {
          if (!faults_.silent(drive->node_id()) && !faults_.bus_off() && !RpdoLost(*drive, frame))
            drive->OnFrame(frame, now_);
        }
      } else if (status.code() != ioct::hal::HalCode::kTimeout) {
        std::cerr << "ioct-drive-sim: receive: " << status.ToString() << std::endl;
      }
      if (now_ < next_step) continue;
      next_step += step;
      if (next_step < now_) next_step = now_ + step;  // overrun: do not try to catch up
      for (auto& drive : drives_) drive->Step(now_);
      faults_.Flush(now_);
      RunTimedEvents();
      PollCommands();
      if (!options_.truth_file.empty() && now_ >= next_truth) {
        truth_writer_.Post(Status().dump());
        next_truth += truth_period;
        if (next_truth < now_) next_truth = now_ + truth_period;
      }
    }
    std::cout << "ioct-drive-sim: stopped (" << faults_.dropped() << " frames dropped, "
              << faults_.send_failures() << " send failures)" << std::endl;
    return 0;
  }

 private:
  // An RPDO (1..4, COB-ID 0x200/0x300/0x400/0x500 + node) to a node whose RPDOs are lost ("rpdo NODE off").
  bool RpdoLost(const ioct::tools::SimulatedDrive& drive, const ioct::hal::CanFrame& frame) const {
    const std::uint32_t function = frame.id >> 7;
    const bool rpdo = function == 4 || function == 6 || function == 8 || function == 10;
    return rpdo && (frame.id & 0x7F) == drive.node_id() && rpdo_lost_[drive.node_id()];
  }

  ioct::tools::SimulatedDrive* Find(int node) {
    for (auto& drive : drives_) {
      if (drive->node_id() == node) return drive.get();
    }
    return nullptr;
  }

  nlohmann::json Status() const {
    nlohmann::json joints = nlohmann::json::array();
    for (const auto& drive : drives_) {
      joints.push_back(
          {{"node_id", drive->node_id()},
           {"true_position_um", drive->true_position_um()},
           {"encoder_position_um", drive->position_actual_counts() / options_.drive.counts_per_um},
           {"position_actual_counts", drive->position_actual_counts()},
           {"position_error_um", drive->position_error_um()},
           {"power_state", ioct::drivers::PowerStateName(drive->power_state())},
           {"nmt_state", ioct::drivers::NmtStateName(drive->nmt_state())},
           {"mode", drive->mode()},
           {"statusword", drive->statusword()},
           {"master_heartbeat_events", drive->heartbeat_events()},
           {"rpdo_timeouts", drive->rpdo_timeouts()},
           {"rpdos_lost", rpdo_lost_[drive->node_id()]},
           {"silent", faults_.silent(drive->node_id())}});
    }
    return {{"time_s", std::chrono::duration<double>(now_ - start_).count()},
            {"counts_per_um", options_.drive.counts_per_um},
            {"bus_off", faults_.bus_off()},
            {"joints", joints}};
  }

  // The truth file is written by a thread of its own: file I/O (open, write, rename) can block for
  // hundreds of ms on a loaded machine, and the step loop must not (the controller would latch TPDO_LOST).
  // The loop posts the latest snapshot; the writer writes the newest it has, older ones are skipped.
  class TruthWriter {
   public:
    explicit TruthWriter(std::string path) : path_(std::move(path)) {
      if (!path_.empty()) thread_ = std::thread([this] { Loop(); });
    }
    ~TruthWriter() {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        stop_ = true;
      }
      changed_.notify_one();
      if (thread_.joinable()) thread_.join();
    }
    void Post(std::string text) {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        pending_ = std::move(text);
        have_ = true;
      }
      changed_.notify_one();
    }

   private:
    void Loop() {
      std::unique_lock<std::mutex> lock(mutex_);
      while (true) {
        changed_.wait(lock, [this] { return have_ || stop_; });
        if (have_) {
          std::string text = std::move(pending_);
          have_ = false;
          lock.unlock();
          Write(text);
          lock.lock();
        }
        if (stop_ && !have_) return;
      }
    }
    // Atomically: PATH.tmp, then rename.
    void Write(const std::string& text) const {
      const std::string temporary = path_ + ".tmp";
      {
        std::ofstream out(temporary, std::ios::trunc);
        out << text << '\n';
        if (!out) {
          std::cerr << "ioct-drive-sim: cannot write " << temporary << std::endl;
          return;
        }
      }
      if (std::rename(temporary.c_str(), path_.c_str()) != 0) {
        std::cerr << "ioct-drive-sim: rename to " << path_ << ": " << std::strerror(errno)
                  << std::endl;
      }
    }
    std::string path_;
    std::mutex mutex_;
    std::condition_variable changed_;
    std::string pending_;
    bool have_ = false;
    bool stop_ = false;
    std::thread thread_;
  };

  void RunTimedEvents() {
    const double elapsed_s = std::chrono::duration<double>(now_ - start_).count();
    for (TimedEvent& event : events_) {
      if (event.done || elapsed_s < event.at_s) continue;
      event.done = true;
      if (event.kind == TimedEvent::Kind::kBusOff) {
        faults_.BusOff(std::chrono::milliseconds(event.value), now_);
      } else if (auto* drive = Find(event.node)) {
        if (event.kind == TimedEvent::Kind::kFault)
          drive->InjectFault(static_cast<std::uint16_t>(event.value));
        if (event.kind == TimedEvent::Kind::kSilent)
          faults_.SetSilent(static_cast<std::uint8_t>(event.node), true);
      }
    }
  }

  std::string Execute(const std::string& line) {
    std::istringstream in(line);
    std::string command;
    in >> command;
    if (command.empty()) return "";
    std::string a;
    std::string b;
    in >> a >> b;
    try {
      if (command == "status") return Status().dump();
      if (command == "quit") {
        g_stop = 1;
        return "ok";
      }
      if (command == "busoff") {
        faults_.BusOff(
            std::chrono::milliseconds(a.empty() ? 1000 : ioct::hal::ParseInt("busoff MS", a, 1, 600000)),
            now_);
        return "ok";
      }
      const int node = ioct::hal::ParseInt("NODE", a, 0, 127);
      if (node != 0 && Find(node) == nullptr) return "error: no node " + a;
      const auto id = static_cast<std::uint8_t>(node);
      if (command == "fault") {
        for (auto& drive : drives_) {
          if (node == 0 || drive->node_id() == node) {
            drive->InjectFault(static_cast<std::uint16_t>(
                b.empty()
                    ? 0x1000
                    : ioct::hal::ParseInt("fault CODE", b.starts_with("0x") ? b : "0x" + b, 0, 0xFFFF)));
          }
        }
        return "ok";
      }
      if (command == "silent") {
        if (b != "on" && b != "off") return "error: silent NODE on|off";
        faults_.SetSilent(id, b == "on");
        return "ok";
      }
      if (command == "rpdo") {
        // "off": the node's RPDOs are lost on the way (the master's heartbeat and SYNC still arrive).
        if (b != "on" && b != "off") return "error: rpdo NODE on|off";
        for (auto& drive : drives_) {
          if (node == 0 || drive->node_id() == node) rpdo_lost_[drive->node_id()] = b == "off";
        }
        return "ok";
      }
      if (command == "drop") {
        faults_.SetDropPercent(id, ioct::hal::ParseNumber("drop PERCENT", b, 0, 100));
        return "ok";
      }
      if (command == "delay") {
        faults_.SetDelay(id, std::chrono::milliseconds(ioct::hal::ParseInt("delay MS", b, 0, 60000)));
        return "ok";
      }
    } catch (const ioct::hal::CommandLineError& error) {
      return "error: bad arguments for '" + command + "': " + error.what();
    } catch (const std::exception&) {
      return "error: bad arguments for '" + command + "'";
    }
    return "error: unknown command '" + command + "' (fault|silent|rpdo|drop|delay|busoff|status|quit)";
  }

  void OpenControlSocket() {
    control_fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_port = htons(static_cast<std::uint16_t>(options_.control_port));
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (control_fd_ < 0 || ::bind(control_fd_, reinterpret_cast<sockaddr*>(&address), sizeof(address)) != 0) {
      throw std::runtime_error("ioct-drive-sim: cannot bind control port 127.0.0.1:" +
                               std::to_string(options_.control_port) + ": " + std::strerror(errno));
    }
  }

  void PollCommands() {
    if (options_.read_stdin && stdin_open_) {
      pollfd descriptor{STDIN_FILENO, POLLIN, 0};
      while (::poll(&descriptor, 1, 0) > 0 && (descriptor.revents & (POLLIN | POLLHUP))) {
        char buffer[512];
        const ssize_t size = ::read(STDIN_FILENO, buffer, sizeof(buffer));
        if (size <= 0) {
          stdin_open_ = false;  // EOF: keep running (started in the background)
          break;
        }
        stdin_buffer_.append(buffer, static_cast<std::size_t>(size));
        for (auto end = stdin_buffer_.find('\n'); end != std::string::npos; end = stdin_buffer_.find('\n')) {
          const std::string reply = Execute(stdin_buffer_.substr(0, end));
          stdin_buffer_.erase(0, end + 1);
          if (!reply.empty()) std::cout << reply << std::endl;
        }
      }
    }
    if (control_fd_ >= 0) {
      char buffer[512];
      sockaddr_in source{};
      socklen_t length = sizeof(source);
      ssize_t size = 0;
      while ((size = ::recvfrom(control_fd_, buffer, sizeof(buffer) - 1, 0,
                                reinterpret_cast<sockaddr*>(&source), &length)) > 0) {
        buffer[size] = '\0';
        const std::string reply = Execute(std::string(buffer, static_cast<std::size_t>(size)));
        ::sendto(control_fd_, reply.data(), reply.size(), 0, reinterpret_cast<sockaddr*>(&source), length);
        length = sizeof(source);
      }
    }
  }

  DriveSimOptions options_;
  std::unique_ptr<ioct::hal::CanBus> bus_;
  ioct::tools::FaultInjector faults_;
  std::vector<std::unique_ptr<ioct::tools::SimulatedDrive>> drives_;
  std::vector<TimedEvent>& events_ = options_.events;
  TimePoint start_{};
  TimePoint now_{};
  std::array<bool, 128> rpdo_lost_{};
  int control_fd_ = -1;
  bool stdin_open_ = true;
  std::string stdin_buffer_;
  TruthWriter truth_writer_{options_.truth_file};
};

}  // namespace

int main(int argc, char** argv) {
  const DriveSimOptions options = ioct::tools::ParseDriveSimOptions(argc, argv);
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  try {
    Simulator simulator(options);
    return simulator.Run();
  } catch (const std::exception& error) {
    std::cerr << "ioct-drive-sim: " << error.what() << std::endl;
    return 1;
  }
}
