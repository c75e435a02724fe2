// ioct-soak: a bounded soak of the motion controller with injected faults (issue 14, "Evidence"), on
// loopback only. Starts the real processes as tests/integration_controller does (ioct-drive-sim on the
// simulated CAN bus, ioct-modbus-sim as the safety I/O module, ioct-controller), then, until the
// duration is over, runs random approved plans and injects, while a plan moves, one of: host heartbeat
// loss, drive fault, bus-off, E-stop, dead-man pedal release, lost RPDOs, dropped and delayed drive
// frames. Now and then it also sends a plan that is not validly approved (wrong key, replayed).
//
// Measured against the drive simulator's ground truth (its UDP control port, sampled every 5 ms):
//   reaction = injection -> every joint disabled, or none moved more than 1 count (0.1 um) in 20 ms;
//   motion without a valid approval = a joint moving more than 2 counts while no approved plan may run
//     (after a stop until the next approved plan, and while a refused plan is "sent");
//   reset without the reset command = a latched stop that clears before the authenticated FaultReset,
//     though the cause is gone (and, one time in three, a new session has said Hello).
// Prints plans run, faults injected and detected, reaction p50 / p99 / max per fault and overall, the
// two violation counts; writes the same as JSON (--json). Exits 1 on any violation (a fault not detected,
// not stopped, motion without approval, a reset without the command), 2 on bad arguments.
#include <arpa/inet.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <random>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "ioct/hal/command_line.h"
#include "ioct/tools/child_process.h"
#include "motion_client.h"

namespace {

using ioct::tools::ChildProcess;
using ioct::tools::MotionClient;
using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

constexpr int kJoints = 3;
constexpr int kDriveSupervisionMs = 250;  // as the controller integration test, for a loaded 2-core VM
const std::string kKeyHex = "736f616b2d746573742d6b65792d666f722d7468652d636f6e74726f6c6c6572";

struct Options {
  double duration_s = 60.0;
  std::uint64_t seed = 1;
  std::string bin_dir;
  std::string work_dir;
  std::string json_path;
};

[[noreturn]] void Usage(const std::string& why) {
  std::fprintf(stderr,
               "ioct-soak: %s\nusage: ioct-soak --bin DIR --work DIR [--duration-s S (60)] [--seed N (1)] "
               "[--json PATH]\n",
               why.c_str());
  std::exit(2);
}

Options ParseOptions(int argc, char** argv) {
  Options options;
  try {
    for (int i = 1; i < argc; ++i) {
      const std::string flag = argv[i];
      if (i + 1 >= argc) Usage(flag + " needs a value");
      const std::string value = argv[++i];
      if (flag == "--duration-s") {
        options.duration_s = ioct::hal::ParseNumber(flag, value, 10.0, 86'400.0);
      } else if (flag == "--seed") {
        options.seed = ioct::hal::ParseUnsigned(flag, value);
      } else if (flag == "--bin") {
        options.bin_dir = value;
      } else if (flag == "--work") {
        options.work_dir = value;
      } else if (flag == "--json") {
        options.json_path = value;
      } else {
        Usage("unknown flag " + flag);
      }
    }
  } catch (const ioct::hal::CommandLineError& error) {
    Usage(error.what());
  }
  if (options.bin_dir.empty() || options.work_dir.empty()) Usage("--bin and --work are required");
  return options;
}

// The drive simulator's UDP control port: one command per datagram, one reply.
class DriveControl {
 public:
  explicit DriveControl(int port) : port_(port) {
    fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    if (fd_ < 0) throw std::runtime_error("ioct-soak: UDP socket");
    timeval timeout{0, 200'000};
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof timeout);
  }
  ~DriveControl() { ::close(fd_); }
  DriveControl(const DriveControl&) = delete;
  DriveControl& operator=(const DriveControl&) = delete;

  // The reply, or nullopt after 200 ms.
  std::optional<std::string> Command(const std::string& command) {
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_port = htons(static_cast<std::uint16_t>(port_));
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::sendto(fd_, command.data(), command.size(), 0, reinterpret_cast<sockaddr*>(&address),
                 sizeof address) < 0) {
      return std::nullopt;
    }
    char buffer[8192];
    const ssize_t size = ::recv(fd_, buffer, sizeof buffer, 0);
    if (size <= 0) return std::nullopt;
    return std::string(buffer, static_cast<std::size_t>(size));
  }

 private:
  int port_;
  int fd_ = -1;
};

// The drives as the simulator sees them.
struct DriveSample {
  Clock::time_point time;
  std::array<std::int64_t, kJoints> counts{};
  bool all_disabled = false;
};

double Percentile(std::vector<double> values, double p) {
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  const std::size_t index = static_cast<std::size_t>(std::ceil(p * static_cast<double>(values.size()))) - 1;
  return values[std::min(index, values.size() - 1)];
}

enum class Fault {
  kHeartbeat,
  kDriveFault,
  kBusOff,
  kEstop,
  kPedal,
  kRpdoLost,
  kFramesDropped,
  kFramesDelayed
};
constexpr std::array<Fault, 8> kFaults = {Fault::kHeartbeat,     Fault::kDriveFault,   Fault::kBusOff,
                                          Fault::kEstop,         Fault::kPedal,        Fault::kRpdoLost,
                                          Fault::kFramesDropped, Fault::kFramesDelayed};

const char* FaultName(Fault fault) {
  switch (fault) {
    case Fault::kHeartbeat:
      return "heartbeat_loss";
    case Fault::kDriveFault:
      return "drive_fault";
    case Fault::kBusOff:
      return "bus_off";
    case Fault::kEstop:
      return "e_stop";
    case Fault::kPedal:
      return "pedal_release";
    case Fault::kRpdoLost:
      return "rpdo_lost";
    case Fault::kFramesDropped:
      return "frames_dropped";
    case Fault::kFramesDelayed:
      return "frames_delayed";
  }
  return "?";
}

// What the controller must report for `fault` (the state, or a latched fault code).
bool Detected(Fault fault, const ioct::v1::ControllerState& state) {
  const auto has = [&](const char* code) {
    for (const auto& f : state.faults()) {
      if (f.code() == code) return true;
    }
    return false;
  };
  switch (fault) {
    case Fault::kHeartbeat:
      return has("HEARTBEAT_LOST");
    case Fault::kDriveFault:
      return has("DRIVE_FAULT");
    case Fault::kBusOff:
      return has("BUS_OFF");
    case Fault::kEstop:
      return has("E_STOP");
    case Fault::kPedal:  // paused, or a stronger stop that came with it (IO_LOST on a loaded machine)
      return state.operating_state() == ioct::v1::OPERATING_STATE_PAUSED || state.faults_size() > 0;
    case Fault::kRpdoLost:
      return has("DRIVE_FAULT");  // the drive's EMCY 0x8250
    case Fault::kFramesDropped:
    case Fault::kFramesDelayed:
      return has("TPDO_LOST") || has("DRIVE_SILENT");
  }
  return false;
}

class Soak {
 public:
  explicit Soak(const Options& options) : options_(options), random_(options.seed) {
    const std::string& dir = options_.work_dir;
    if (std::system(("mkdir -p '" + dir + "'").c_str()) != 0) throw std::runtime_error("mkdir " + dir);
    key_ = ioct::proto::ApprovalKey::FromHex(kKeyHex);
    key_.WriteKeyFile(dir + "/approval.key");
    nlohmann::json joints = nlohmann::json::array();
    for (int j = 0; j < kJoints; ++j) {
      const char* axis[] = {"x", "y", "z"};
      joints.push_back({{"name", axis[j]},
                        {"axis", axis[j]},
                        {"node_id", j + 1},
                        {"counts_per_um", 10},
                        {"min_position_um", -20000},
                        {"max_position_um", 20000}});
    }
    const nlohmann::json config = {{"joints", joints},
                                   {"period_us", 2000},
                                   {"heartbeat_timeout_ms", 300},
                                   {"tpdo_timeout_cycles", 50},
                                   {"safety_io_max_age_ms", 100},
                                   {"drive_heartbeat_period_ms", 100},
                                   {"drive_supervision_timeout_ms", kDriveSupervisionMs},
                                   {"drive_rpdo_timeout_ms", kDriveSupervisionMs},
                                   {"approval_key_file", "approval.key"}};
    std::ofstream(dir + "/controller.json") << config.dump(2);
    const int pid = static_cast<int>(::getpid());
    const std::string can = "udp_multicast:239.74.164." + std::to_string(1 + pid % 200) + ":" +
                            std::to_string(20000 + (pid * 17) % 20000);
    const int drive_port = ioct::tools::FreeTcpPort();  // a free number; the UDP port is separate
    listen_port_ = ioct::tools::FreeTcpPort();
    const int modbus_port = ioct::tools::FreeTcpPort();
    const std::string bin = options_.bin_dir + "/";
    drives_ = std::make_unique<ChildProcess>(
        bin + "ioct-drive-sim",
        std::vector<std::string>{"--can", can, "--nodes", "1,2,3", "--heartbeat-ms", "100", "--control-port",
                                 std::to_string(drive_port), "--seed", std::to_string(options_.seed)},
        dir + "/drive_sim.log");
    control_ = std::make_unique<DriveControl>(drive_port);
    io_ = std::make_unique<ChildProcess>(
        bin + "ioct-modbus-sim",
        std::vector<std::string>{"--endpoint", "tcp:127.0.0.1:" + std::to_string(modbus_port), "--deadman",
                                 "1", "--approval", "1"},
        dir + "/modbus_sim.log");
    std::this_thread::sleep_for(milliseconds(300));
    controller_ = std::make_unique<ChildProcess>(
        bin + "ioct-controller",
        std::vector<std::string>{"--config", dir + "/controller.json", "--listen",
                                 "tcp:127.0.0.1:" + std::to_string(listen_port_), "--can", can, "--modbus",
                                 "tcp:127.0.0.1:" + std::to_string(modbus_port)},
        dir + "/controller.log");
    if (!controller_->WaitForLog("listening on", milliseconds(20000)))
      throw std::runtime_error("the controller did not start:\n" + controller_->Log());
    Connect();
  }

  ~Soak() {
    client_.reset();
    if (controller_) (void)controller_->Stop();
    if (drives_) (void)drives_->Stop();
    if (io_) (void)io_->Stop();
  }

  int Run() {
    const auto end = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                        std::chrono::duration<double>(options_.duration_s));
    if (!WaitReady(milliseconds(10000))) return Finish("the controller never became ENABLED");
    while (Clock::now() < end) {
      if (std::uniform_real_distribution<double>(0, 1)(random_) < 0.1) TryUnapprovedPlan();
      if (!StartRandomPlan()) return Finish("an approved plan did not start moving");
      if (std::uniform_real_distribution<double>(0, 1)(random_) < 0.25) {
        if (!EndWithoutFault()) return Finish("a plan without a fault did not end, or no reset took");
        continue;
      }
      const Fault fault = kFaults[std::uniform_int_distribution<std::size_t>(0, kFaults.size() - 1)(random_)];
      Drain(milliseconds(std::uniform_int_distribution<int>(50, 600)(random_)));  // heartbeats go on
      if (!Moving()) {  // not (yet, or no longer) moving: a stop would say nothing; let the plan end
        if (!EndWithoutFault()) return Finish("a plan without a fault did not end, or no reset took");
        continue;
      }
      if (!InjectAndRecover(fault)) return Finish(std::string("could not recover from ") + FaultName(fault));
    }
    return Finish("");
  }

 private:
  void Connect() {
    client_.reset();
    auto endpoint = ioct::proto::Endpoint::Parse("tcp:127.0.0.1:" + std::to_string(listen_port_));
    for (int attempt = 0; attempt < 50; ++attempt) {
      auto connected = MotionClient::Connect(endpoint.value(), milliseconds(3000), milliseconds(20));
      if (connected.ok()) {
        client_ = std::make_unique<MotionClient>(std::move(connected.value()));
        // A session exists once the controller sends it a state; while the old one is not yet closed
        // it answers BUSY (one host at a time) and sends none.
        if (WaitFor([](const auto&) { return true; }, milliseconds(1000))) return;
        client_.reset();
      }
      std::this_thread::sleep_for(milliseconds(100));
    }
    throw std::runtime_error("ioct-soak: cannot connect to the controller");
  }

  template <typename Predicate>
  bool WaitFor(Predicate predicate, milliseconds timeout) {
    const auto deadline = Clock::now() + timeout;
    ioct::v1::ControllerToHost message;
    while (Clock::now() < deadline) {
      const ioct::proto::LinkStatus status = client_->Receive(&message, milliseconds(20));
      if (status.code() == ioct::proto::LinkCode::kTimeout) continue;
      if (!status.ok()) return false;
      if (message.has_state() && predicate(message.state())) return true;
    }
    return false;
  }

  void Drain(milliseconds duration) {
    (void)WaitFor([](const auto&) { return false; }, duration);
  }

  bool WaitReady(milliseconds timeout) {
    return WaitFor(
        [](const auto& s) {
          return s.operating_state() == ioct::v1::OPERATING_STATE_ENABLED && s.faults_size() == 0 &&
                 !s.is_busy();
        },
        timeout);
  }

  std::optional<DriveSample> Sample() {
    const auto reply = control_->Command("status");
    if (!reply) return std::nullopt;
    const nlohmann::json status = nlohmann::json::parse(*reply, nullptr, false);
    if (status.is_discarded() || !status.contains("joints")) return std::nullopt;
    DriveSample sample;
    sample.time = Clock::now();
    sample.all_disabled = true;
    for (int j = 0; j < kJoints; ++j) {
      const auto& joint = status["joints"][j];
      sample.counts[j] = joint["position_actual_counts"].get<std::int64_t>();
      const bool enabled = joint["power_state"] == "operation-enabled";
      sample.all_disabled = sample.all_disabled && !enabled;
    }
    return sample;
  }

  // Some joint moved more than 1 count (0.1 um) over 20 ms.
  bool Moving() {
    const auto first = Sample();
    std::this_thread::sleep_for(milliseconds(20));
    const auto second = Sample();
    return first && second && LargestMove(*first, *second) > 1;
  }

  static std::int64_t LargestMove(const DriveSample& a, const DriveSample& b) {
    std::int64_t largest = 0;
    for (int j = 0; j < kJoints; ++j) largest = std::max(largest, std::abs(a.counts[j] - b.counts[j]));
    return largest;
  }

  // Samples the drives for `duration`; counts a violation if any joint moves more than 2 counts from
  // `reference` (no approved plan may run now). Returns the last sample.
  std::optional<DriveSample> ExpectStill(const DriveSample& reference, milliseconds duration,
                                         const char* when) {
    std::optional<DriveSample> last;
    const auto until = Clock::now() + duration;
    while (Clock::now() < until) {
      (void)client_->Receive(&scratch_, milliseconds(5));  // keeps the session's heartbeats going
      if (auto sample = Sample()) {
        if (LargestMove(reference, *sample) > 2) {
          ++motion_without_approval_;
          std::fprintf(stderr, "ioct-soak: VIOLATION: joints moved %lld counts %s\n",
                       static_cast<long long>(LargestMove(reference, *sample)), when);
          return sample;
        }
        last = sample;
      }
    }
    return last;
  }

  ioct::v1::Plan MakePlan(std::uint64_t id, const ioct::proto::ApprovalKey& key) {
    std::uniform_real_distribution<double> lateral(-1500.0, 1500.0);
    std::uniform_real_distribution<double> depth(0.0, 3000.0);
    const auto& here = client_->last_state().measured_cp_r_um();
    double x = 0, y = 0, z = 0;
    do {  // far enough to be still moving when the fault comes
      x = lateral(random_);
      y = lateral(random_);
      z = depth(random_);
    } while (std::hypot(x - here.x_um(), y - here.y_um(), z - here.z_um()) < 1500.0);
    const nlohmann::json json = {
        {"plan_id", id},
        {"segments",
         {{{"phase", "FREE_SPACE"},
           {"end_R_um", {x, y, z}},
           {"max_speed_um_per_s", std::uniform_real_distribution<double>(300.0, 1000.0)(random_)},
           {"max_accel_um_per_s2", 5000}}}}};
    ioct::v1::Plan plan = ioct::tools::PlanFromJson(json, client_->last_state().setpoint_cp_r_um());
    ioct::proto::SignPlan(&plan, ioct::proto::ScopeFromState(client_->last_state(), std::chrono::seconds(10)),
                          key);
    return plan;
  }

  // A plan signed with another key, or the last approved plan again: must be refused, nothing moves.
  void TryUnapprovedPlan() {
    const auto before = Sample();
    if (!before) return;
    ioct::v1::Plan plan;
    if (last_plan_ && std::bernoulli_distribution(0.5)(random_)) {
      plan = *last_plan_;  // replayed: its id and token were used
    } else {
      plan = MakePlan(next_plan_id_++, ioct::proto::ApprovalKey::FromHex(std::string(64, 'e')));
    }
    ++unapproved_plans_sent_;
    (void)client_->SendPlan(plan);
    (void)ExpectStill(*before, milliseconds(300), "after a plan without a valid approval");
  }

  // Sends a new approved plan and waits until it runs. A protective stop nobody injected that keeps it
  // from running (IO_LOST on a loaded machine) is counted, reset, and the plan tried once more.
  bool StartRandomPlan() {
    for (int attempt = 0; attempt < 2; ++attempt) {
      last_plan_ = MakePlan(next_plan_id_++, key_);
      if (!client_->SendPlan(*last_plan_).ok()) return false;
      ++plans_run_;
      if (WaitFor([](const auto& s) { return s.is_busy(); }, milliseconds(3000))) return true;
      if (client_->last_state().faults_size() == 0) return false;
      ++unexpected_faults_;
      std::printf("ioct-soak: a protective stop nobody injected: %s\n",
                  client_->last_state().faults(0).code().c_str());
      if (!Reset()) return false;
    }
    return false;
  }

  // Waits for the running plan to end. A fault nobody injected (a stall of this loaded machine, say) is
  // counted, not a violation: the stop worked; it is reset as an operator would.
  bool EndWithoutFault() {
    if (!WaitFor([](const auto& s) { return !s.is_busy(); }, milliseconds(20000))) return false;
    Drain(milliseconds(100));
    if (client_->last_state().faults_size() == 0) {
      ++plans_completed_;
      return true;
    }
    ++unexpected_faults_;
    std::printf("ioct-soak: a protective stop nobody injected: %s\n",
                client_->last_state().faults(0).code().c_str());
    return Reset();
  }

  // The authenticated reset, retried while the cause persists (as an operator would), up to 10 s.
  bool Reset() {
    const auto reset_until = Clock::now() + milliseconds(10000);
    while (Clock::now() < reset_until) {
      (void)client_->SendFaultReset(key_, "soak");
      if (WaitReady(milliseconds(500))) break;
    }
    if (!WaitReady(milliseconds(100))) return false;
    ++resets_;
    return true;
  }

  // The drive simulator's commands that begin and end `fault` on `node` ("" = none).
  static std::pair<std::string, std::string> DriveCommands(Fault fault, int node) {
    const std::string n = std::to_string(node);
    switch (fault) {
      case Fault::kDriveFault:
        return {"fault " + n, ""};  // in Fault until the CiA 402 reset
      case Fault::kBusOff:
        return {"busoff 500", ""};  // the episode ends by itself
      case Fault::kRpdoLost:
        return {"rpdo " + n + " off", "rpdo " + n + " on"};
      case Fault::kFramesDropped:
        return {"drop " + n + " 100", "drop " + n + " 0"};
      case Fault::kFramesDelayed:
        return {"delay " + n + " 400", "delay " + n + " 0"};
      default:
        return {"", ""};
    }
  }

  void Inject(Fault fault, int node) {
    if (fault == Fault::kHeartbeat) client_->set_heartbeats_enabled(false);
    if (fault == Fault::kEstop) io_->Send("estop 1");
    if (fault == Fault::kPedal) io_->Send("deadman 0");  // pressed again only to resume
    if (const std::string command = DriveCommands(fault, node).first; !command.empty())
      (void)control_->Command(command);
  }

  void RemoveCause(Fault fault, int node) {
    if (fault == Fault::kHeartbeat) client_->set_heartbeats_enabled(true);
    if (fault == Fault::kEstop) io_->Send("estop 0");
    if (fault == Fault::kBusOff) Drain(milliseconds(600));  // heartbeats go on while the episode ends
    if (const std::string command = DriveCommands(fault, node).second; !command.empty())
      (void)control_->Command(command);
  }

  bool InjectAndRecover(Fault fault) {
    const int node = std::uniform_int_distribution<int>(1, kJoints)(random_);
    Stats& stats = stats_[FaultName(fault)];
    ++stats.injected;
    const Clock::time_point injected = Clock::now();
    Inject(fault, node);
    // Reaction: every joint disabled, or none moved more than 1 count over 20 ms.
    std::optional<DriveSample> stopped;
    std::vector<DriveSample> window;
    while (!stopped && Clock::now() - injected < milliseconds(5000)) {
      (void)client_->Receive(&scratch_, milliseconds(1));
      if (auto sample = Sample()) {
        if (sample->all_disabled) stopped = sample;
        window.push_back(*sample);
        while (window.size() > 1 && window.back().time - window[1].time >= milliseconds(20))
          window.erase(window.begin());
        if (!stopped && window.back().time - window.front().time >= milliseconds(20) &&
            LargestMove(window.front(), window.back()) <= 1) {
          stopped = window.front();
        }
      }
      std::this_thread::sleep_for(milliseconds(5));
    }
    if (!stopped) {
      ++not_stopped_;
      std::fprintf(stderr, "ioct-soak: VIOLATION: %s: drives still moving 5 s after injection\n",
                   FaultName(fault));
      return false;
    }
    const double reaction_ms = std::chrono::duration<double, std::milli>(stopped->time - injected).count();
    std::printf("ioct-soak: %s (node %d): drives %s after %.0f ms\n", FaultName(fault), node,
                stopped->all_disabled ? "disabled" : "standing still", reaction_ms);
    stats.reaction_ms.push_back(reaction_ms);
    all_reaction_ms_.push_back(reaction_ms);
    if (WaitFor([fault](const auto& s) { return Detected(fault, s); }, milliseconds(3000))) {
      ++stats.detected;
    } else {
      ++not_detected_;
      std::fprintf(stderr, "ioct-soak: VIOLATION: %s not reported by the controller\n", FaultName(fault));
    }
    RemoveCause(fault, node);
    auto still = Sample();
    if (!still) return false;
    // Nothing moves and nothing clears by itself, also across a new session.
    still = ExpectStill(*still, milliseconds(500), "after a stop, before any reset");
    if (fault == Fault::kPedal) {
      // A pedal release pauses, unlatched: pressing again resumes the approved plan (by design); what
      // must not happen is motion while it is released (ExpectStill above).
      io_->Send("deadman 1");
      if (!WaitFor([](const auto& s) { return !s.is_busy(); }, milliseconds(30000))) return false;
      Drain(milliseconds(100));
      if (client_->last_state().faults_size() == 0) return WaitReady(milliseconds(3000));
      ++unexpected_faults_;  // e.g. IO_LOST on a loaded machine while paused: reset as an operator would
      std::printf("ioct-soak: a protective stop nobody injected: %s\n",
                  client_->last_state().faults(0).code().c_str());
      return Reset();
    }
    if (std::bernoulli_distribution(0.3)(random_)) Connect();  // a bare Hello resets nothing
    Drain(milliseconds(200));
    const auto& state = client_->last_state();
    if (state.faults_size() == 0 || state.operating_state() == ioct::v1::OPERATING_STATE_ENABLED) {
      ++resets_without_command_;
      std::fprintf(stderr, "ioct-soak: VIOLATION: %s cleared without the reset command\n", FaultName(fault));
    }
    if (!Reset()) return false;
    // A reset never restarts the stopped plan.
    if (auto sample = Sample()) (void)ExpectStill(*sample, milliseconds(300), "after the reset");
    return !client_->last_state().is_busy();
  }

  int Finish(const std::string& aborted) {
    const long long violations = static_cast<long long>(not_detected_ + not_stopped_ +
                                                        motion_without_approval_ + resets_without_command_) +
                                 (aborted.empty() ? 0 : 1);
    nlohmann::json per_fault = nlohmann::json::object();
    std::uint64_t injected = 0;
    std::uint64_t detected = 0;
    for (const auto& [name, stats] : stats_) {
      injected += stats.injected;
      detected += stats.detected;
      per_fault[name] = {{"injected", stats.injected},
                         {"detected", stats.detected},
                         {"reaction_p50_ms", Percentile(stats.reaction_ms, 0.50)},
                         {"reaction_p99_ms", Percentile(stats.reaction_ms, 0.99)},
                         {"reaction_max_ms", Percentile(stats.reaction_ms, 1.0)}};
    }
    const nlohmann::json summary = {{"duration_s", options_.duration_s},
                                    {"seed", options_.seed},
                                    {"plans_run", plans_run_},
                                    {"plans_completed_without_fault", plans_completed_},
                                    {"unapproved_plans_sent", unapproved_plans_sent_},
                                    {"faults_injected", injected},
                                    {"faults_detected", detected},
                                    {"resets", resets_},
                                    {"protective_stops_not_injected", unexpected_faults_},
                                    {"reaction_p50_ms", Percentile(all_reaction_ms_, 0.50)},
                                    {"reaction_p99_ms", Percentile(all_reaction_ms_, 0.99)},
                                    {"reaction_max_ms", Percentile(all_reaction_ms_, 1.0)},
                                    {"motion_without_valid_approval", motion_without_approval_},
                                    {"resets_without_reset_command", resets_without_command_},
                                    {"faults_not_detected", not_detected_},
                                    {"faults_not_stopped", not_stopped_},
                                    {"aborted", aborted},
                                    {"violations", violations},
                                    {"per_fault", per_fault}};
    std::printf(
        "ioct-soak: %.0f s, seed %llu: %llu plans run (%llu completed without a fault, %llu refused "
        "as not approved), %llu faults injected, %llu detected, %llu resets\n",
        options_.duration_s, static_cast<unsigned long long>(options_.seed),
        static_cast<unsigned long long>(plans_run_), static_cast<unsigned long long>(plans_completed_),
        static_cast<unsigned long long>(unapproved_plans_sent_), static_cast<unsigned long long>(injected),
        static_cast<unsigned long long>(detected), static_cast<unsigned long long>(resets_));
    std::printf("ioct-soak: protective stops nobody injected (reset and counted): %llu\n",
                static_cast<unsigned long long>(unexpected_faults_));
    std::printf("ioct-soak: reaction (injection -> drives stopped) p50 %.0f ms, p99 %.0f ms, max %.0f ms\n",
                Percentile(all_reaction_ms_, 0.50), Percentile(all_reaction_ms_, 0.99),
                Percentile(all_reaction_ms_, 1.0));
    for (const auto& [name, stats] : stats_) {
      std::printf("ioct-soak:   %-15s injected %3llu detected %3llu  p50 %4.0f  p99 %4.0f  max %4.0f ms\n",
                  name.c_str(), static_cast<unsigned long long>(stats.injected),
                  static_cast<unsigned long long>(stats.detected), Percentile(stats.reaction_ms, 0.5),
                  Percentile(stats.reaction_ms, 0.99), Percentile(stats.reaction_ms, 1.0));
    }
    std::printf(
        "ioct-soak: motion without a valid approval %llu, resets without the reset command %llu, "
        "faults not detected %llu, not stopped %llu\n",
        static_cast<unsigned long long>(motion_without_approval_),
        static_cast<unsigned long long>(resets_without_command_),
        static_cast<unsigned long long>(not_detected_), static_cast<unsigned long long>(not_stopped_));
    if (!aborted.empty()) std::printf("ioct-soak: ABORTED: %s\n", aborted.c_str());
    if (!options_.json_path.empty()) std::ofstream(options_.json_path) << summary.dump(2) << "\n";
    std::printf("ioct-soak: %s (%lld violations)\n", violations == 0 ? "PASS" : "FAIL", violations);
    if (violations != 0) std::fprintf(stderr, "ioct-soak: logs in %s\n", options_.work_dir.c_str());
    return violations == 0 ? 0 : 1;
  }

  struct Stats {
    std::uint64_t injected = 0;
    std::uint64_t detected = 0;
    std::vector<double> reaction_ms;
  };

  Options options_;
  std::mt19937_64 random_;
  ioct::proto::ApprovalKey key_ = ioct::proto::ApprovalKey::FromHex(kKeyHex);
  int listen_port_ = 0;
  std::unique_ptr<ChildProcess> drives_;
  std::unique_ptr<ChildProcess> io_;
  std::unique_ptr<ChildProcess> controller_;
  std::unique_ptr<DriveControl> control_;
  std::unique_ptr<MotionClient> client_;
  ioct::v1::ControllerToHost scratch_;
  std::optional<ioct::v1::Plan> last_plan_;
  std::uint64_t next_plan_id_ = 1;
  std::uint64_t plans_run_ = 0;
  std::uint64_t plans_completed_ = 0;
  std::uint64_t unapproved_plans_sent_ = 0;
  std::uint64_t resets_ = 0;
  std::uint64_t motion_without_approval_ = 0;
  std::uint64_t resets_without_command_ = 0;
  std::uint64_t not_detected_ = 0;
  std::uint64_t not_stopped_ = 0;
  std::uint64_t unexpected_faults_ = 0;
  std::map<std::string, Stats> stats_;
  std::vector<double> all_reaction_ms_;
};

}  // namespace

int main(int argc, char** argv) {
  const Options options = ParseOptions(argc, argv);
  try {
    Soak soak(options);
    return soak.Run();
  } catch (const std::exception& error) {
    std::fprintf(stderr, "ioct-soak: %s\n", error.what());
    return 1;
  }
}
