#include "process_bench.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <thread>

#include "demo_setup.h"
#include "ioct/sim/scene_json.h"

namespace ioct::demo {

namespace {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

std::string Join(const Eigen::Vector3d& v) {
  return std::to_string(v.x()) + "," + std::to_string(v.y()) + "," + std::to_string(v.z());
}

void WriteFile(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::trunc);
  out << text;
  if (!out) throw std::runtime_error("ProcessBench: cannot write " + path);
}

}  // namespace

std::string ExecutableDirectory() {
  char path[4096];
  const ssize_t length = ::readlink("/proc/self/exe", path, sizeof(path) - 1);
  if (length <= 0) throw std::runtime_error("cannot read /proc/self/exe to find the sibling programs");
  const std::string exe(path, static_cast<std::size_t>(length));
  return exe.substr(0, exe.find_last_of('/'));
}

void ProcessBenchOptions::Validate() const {
  auto reject = [](const std::string& what) { throw std::invalid_argument("ProcessBenchOptions: " + what); };
  if (bin_dir.empty()) reject("bin_dir is required");
  if (run_dir.empty()) reject("run_dir is required");
  if (!initial_R_um.allFinite() || initial_R_um.cwiseAbs().maxCoeff() > 15000.0) {
    reject("initial_R_um must be finite and within +-15000 um (the joint limits are +-20000 um)");
  }
  if (!(joint_error_mean_um >= 0.0 && joint_error_mean_um <= 100.0)) reject("joint_error_mean_um: 0..100 um");
  if (!(joint_error_sd_um >= 0.0 && joint_error_sd_um <= 100.0)) reject("joint_error_sd_um: 0..100 um");
  if (render_threads < 1 || render_threads > 64) reject("render_threads: 1..64");
  if (!(bscan_rate_hz > 0.0 && bscan_rate_hz <= 1000.0)) reject("bscan_rate_hz: (0, 1000]");
  if (acquire_timeout.count() < 1 || motion_timeout.count() < 1) reject("timeouts must be >= 1 ms");
}

std::string ProcessBench::Tail(const ioct::tools::ChildProcess& process) const {
  const std::string log = process.Log();
  const std::size_t keep = 1500;
  return "\n--- " + process.log_path() + " (last lines) ---\n" +
         (log.size() > keep ? log.substr(log.size() - keep) : log);
}

ProcessBench::ProcessBench(const ProcessBenchOptions& options, const ioct::proto::ApprovalKey& key)
    : options_(options), key_(key) {
  options_.Validate();
  std::error_code error;
  std::filesystem::create_directories(options_.run_dir, error);
  // Absolute: the controller resolves the key file relative to its configuration file.
  if (!error)
    options_.run_dir = std::filesystem::absolute(options_.run_dir, error).lexically_normal().string();
  if (error) {
    throw std::runtime_error("ProcessBench: cannot create the run directory " + options_.run_dir + ": " +
                             error.message());
  }
  const std::string& dir = options_.run_dir;
  const std::string& bin = options_.bin_dir + "/";
  truth_file_ = dir + "/robot_truth.json";
  std::remove(truth_file_.c_str());
  key_.WriteKeyFile(dir + "/approval.key");
  nlohmann::json joints = nlohmann::json::array();
  for (int axis = 0; axis < 3; ++axis) {
    const std::string name(1, "xyz"[axis]);
    joints.push_back({{"name", name},
                      {"axis", name},
                      {"node_id", axis + 1},
                      {"counts_per_um", 10},
                      {"min_position_um", -20000},
                      {"max_position_um", 20000}});
  }
  const nlohmann::json config = {
      {"joints", joints},
      {"period_us", 2000},
      // Generous: the simulators, the microscope's renderer and the host's
      // networks share one small machine (2 cores on CI); on the robot the
      // controller has its own.
      {"heartbeat_timeout_ms", 1000},
      {"tpdo_timeout_cycles", 100},
      {"following_error_limit_um", 300},
      // Cover the planner's speeds (PlannerOptions): INSERTION segments run at
      // the approach speed until the expected contact, then at the contact speed.
      {"phase_limits",
       {{"FREE_SPACE", {{"max_speed_um_per_s", 1000}, {"max_accel_um_per_s2", 5000}}},
        {"APPROACH", {{"max_speed_um_per_s", 300}, {"max_accel_um_per_s2", 5000}}},
        {"INSERTION", {{"max_speed_um_per_s", 300}, {"max_accel_um_per_s2", 5000}}},
        {"RETRACT",
         {{"max_speed_um_per_s", 1000},
          {"max_accel_um_per_s2", 5000}}}}},  // 200 ms at 2 ms, the most the controller accepts
      {"drive_heartbeat_period_ms", 100},
      // The drives quick-stop by themselves after this long without the controller's heartbeat:
      // generous here, like the TPDO timeout above, for the same shared machine.
      {"drive_supervision_timeout_ms", 500},
      {"drive_rpdo_timeout_ms", 500},  // the drives' RPDO deadline, as generous for the same reason
      // As generous as the TPDO timeout, for the same reason: on a loaded 2-core VM whole-process stalls
      // of 30-55 ms were seen (safety I/O samples that old latched IO_LOST); the default is 30 ms.
      {"safety_io_max_age_ms", 200},
      {"approval_key_file", dir + "/approval.key"}};
  WriteFile(dir + "/controller.json", config.dump(2) + "\n");

  // One multicast group and port per demo process, so two demos on a machine do not share a bus.
  const int pid = static_cast<int>(::getpid());
  const std::string can =
      "udp_multicast:239.74.165." + std::to_string(1 + pid % 250) + ":" + std::to_string(21000 + pid % 20000);
  const int controller_port = ioct::tools::FreeTcpPort();
  const int modbus_port = ioct::tools::FreeTcpPort();
  drives_ = std::make_unique<ioct::tools::ChildProcess>(
      bin + "ioct-drive-sim",
      std::vector<std::string>{"--can", can, "--nodes", "1,2,3", "--heartbeat-ms", "100",
                               "--initial-position-um", Join(options_.initial_R_um), "--error-mean-um",
                               std::to_string(options_.joint_error_mean_um), "--error-sd-um",
                               std::to_string(options_.joint_error_sd_um), "--seed",
                               std::to_string(options_.seed), "--truth-file", truth_file_, "--no-stdin"},
      dir + "/drive_sim.log");
  io_ = std::make_unique<ioct::tools::ChildProcess>(
      bin + "ioct-modbus-sim",
      std::vector<std::string>{"--endpoint", "tcp:127.0.0.1:" + std::to_string(modbus_port), "--deadman", "1",
                               "--approval", "1", "--no-stdin"},
      dir + "/modbus_sim.log");
  if (!drives_->WaitForLog("serving nodes", milliseconds(10000))) {
    throw std::runtime_error("ProcessBench: ioct-drive-sim did not start" + Tail(*drives_));
  }
  std::this_thread::sleep_for(milliseconds(300));
  controller_ = std::make_unique<ioct::tools::ChildProcess>(
      bin + "ioct-controller",
      std::vector<std::string>{"--config", dir + "/controller.json", "--listen",
                               "tcp:127.0.0.1:" + std::to_string(controller_port), "--can", can, "--modbus",
                               "tcp:127.0.0.1:" + std::to_string(modbus_port)},
      dir + "/controller.log");
  if (!controller_->WaitForLog("listening on", milliseconds(20000))) {
    throw std::runtime_error("ProcessBench: ioct-controller did not start" + Tail(*controller_));
  }
  ioct::host::service::ControllerRobotLinkOptions robot_options;
  robot_options.client.endpoint = "tcp:127.0.0.1:" + std::to_string(controller_port);
  robot_options.client.name = "ioct-demo host service";
  robot_options.client.connect_timeout = milliseconds(5000);
  robot_options.motion_timeout = options_.motion_timeout;
  // The drives redraw their unseen error once at rest; the truth file is rewritten at 100 Hz.
  robot_options.settle = milliseconds(100);
  robot_ = std::make_unique<ioct::host::service::ControllerRobotLink>(robot_options);
  ConnectToController();
  WaitUntilEnabled();
  ioct::host::MicroscopeReceiverOptions receiver_options;
  receiver_options.endpoint = "tcp:127.0.0.1:0";
  receiver_options.assembler.volume_timeout = milliseconds(3000);
  auto listening = ioct::host::MicroscopeReceiver::Listen(receiver_options);
  if (!listening.ok()) {
    throw std::runtime_error("ProcessBench: cannot listen for the microscope: " +
                             listening.status().ToString());
  }
  microscope_source_ = std::make_unique<ioct::host::service::ReceiverMicroscopeSource>(
      std::move(listening.value()), options_.acquire_timeout,
      [this] { return std::max(scene_start_, robot_->last_motion_end()); });
  // The truth file appears with the drive simulator's first write.
  for (int n = 0; n < 200 && ::access(truth_file_.c_str(), R_OK) != 0; ++n)
    std::this_thread::sleep_for(milliseconds(10));
}

void ProcessBench::ConnectToController() {
  if (robot_->client()) {
    // The controller serves one host at a time: wait until it has seen the old session end.
    const std::size_t mark = controller_->log_size();
    robot_->Disconnect();
    if (!controller_->WaitForLog("disconnected", milliseconds(5000), mark)) {
      throw std::runtime_error("ProcessBench: the controller did not end the old host session" +
                               Tail(*controller_));
    }
  }
  if (const ioct::proto::LinkStatus connected = robot_->Connect(); !connected.ok()) {
    throw std::runtime_error("ProcessBench: cannot connect to ioct-controller: " + connected.ToString() +
                             Tail(*controller_));
  }
}

void ProcessBench::WaitUntilEnabled() {
  const ioct::proto::LinkStatus enabled = robot_->client()->WaitForState(
      [](const ioct::v1::ControllerState& s) {
        return s.operating_state() == ioct::v1::OPERATING_STATE_ENABLED && s.faults_size() == 0;
      },
      0, milliseconds(20000));
  if (!enabled.ok()) {
    throw std::runtime_error("ProcessBench: the controller did not enable the drives: " + enabled.ToString() +
                             Tail(*controller_) + Tail(*drives_));
  }
}

std::string ProcessBench::AcknowledgeFaults() {
  const ioct::v1::ControllerState state = LatestState();
  if (state.operating_state() == ioct::v1::OPERATING_STATE_ENABLED && state.faults_size() == 0) return "";
  const std::string faults =
      state.faults_size() > 0 ? ioct::host::service::DescribeFaults(state) : "controller not enabled";
  // A new session resets nothing (docs/safety.md): reconnect only when the link itself is gone, then
  // reset deliberately, signed with the approval key.
  if (!robot_->link_status().ok()) ConnectToController();
  const auto client = robot_->client();
  if (!client->latest_state()) {
    (void)client->WaitForState([](const ioct::v1::ControllerState&) { return true; }, 0, milliseconds(5000));
  }
  // The controller refuses a reset while the cause persists (e.g. the safety I/O still silent): the
  // operator waits and tries again, for up to 10 s.
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  for (;;) {
    const ioct::proto::LinkStatus reset =
        client->ResetFaults(key_, "demo operator acknowledged: " + faults, milliseconds(5000));
    if (reset.ok()) break;
    if (std::chrono::steady_clock::now() > give_up) {
      throw std::runtime_error("ProcessBench: the fault reset failed for 10 s: " + reset.ToString() +
                               Tail(*controller_));
    }
    std::this_thread::sleep_for(milliseconds(250));
  }
  WaitUntilEnabled();
  return faults;
}

ProcessBench::~ProcessBench() {
  if (microscope_) (void)microscope_->Stop();
  robot_.reset();
  if (controller_) (void)controller_->Stop();
  if (drives_) (void)drives_->Stop();
  if (io_) (void)io_->Stop();
}

void ProcessBench::ShowScene(const ioct::sim::SceneParameters& scene, const ioct::sim::NeedleMount& mount) {
  mount.Validate();
  scene.Validate();
  if (microscope_) (void)microscope_->Stop();
  mount_ = mount;
  const std::string dir = options_.run_dir;
  const std::string scene_file = dir + "/scene.json";
  const std::string mount_file = dir + "/mount.json";
  WriteFile(scene_file, ioct::sim::SceneToJson(scene).dump(2) + "\n");
  WriteFile(mount_file, ioct::sim::NeedleMountToJson(mount).dump(2) + "\n");
  ++scenes_;
  // Niced: the renderer must not starve the drives and the controller of the CPU.
  microscope_ = std::make_unique<ioct::tools::ChildProcess>(
      "/usr/bin/nice",
      std::vector<std::string>{"-n", "10", options_.bin_dir + "/ioct-sim", "microscope", "--endpoint",
                               microscope_source_->receiver().endpoint(), "--scene-file", scene_file,
                               "--mount-file", mount_file, "--truth-file", truth_file_, "--threads",
                               std::to_string(options_.render_threads), "--rate-hz",
                               std::to_string(options_.bscan_rate_hz)},
      dir + "/microscope_" + std::to_string(scenes_) + ".log");
  scene_start_ = Clock::now();  // volumes of an earlier scene are not this one's
}

bool ProcessBench::Acquire(ioct::host::Volume* volume, ioct::host::AxialProjection* projection,
                           std::string* why) {
  if (!microscope_) {
    *why = "no scene shown (ShowScene first)";
    return false;
  }
  if (!microscope_source_->Acquire(volume, projection, why)) {
    *why += (microscope_->running() ? "" : " (ioct-sim exited)") + Tail(*microscope_);
    return false;
  }
  return true;
}

const ioct::v1::ControllerState ProcessBench::LatestState() const { return robot_->LatestState(); }

Eigen::Vector3d ProcessBench::MeasuredTip_R() { return robot_->MeasuredTip_R(); }

ioct::proto::ApprovalScope ProcessBench::ApprovalScopeFor(std::chrono::nanoseconds validity) {
  return robot_->ApprovalScopeFor(validity);
}

ExecutionResult ProcessBench::Execute(const ioct::v1::Plan& plan) {
  ExecutionResult result = robot_->Execute(plan);
  if (!result.ok && result.message.rfind("controller stopped the motion", 0) == 0)
    result.message += Tail(*controller_);
  return result;
}

ioct::host::service::AbortStatus ProcessBench::Abort(const std::string& reason) {
  return robot_->Abort(reason);
}

Eigen::Vector3d ProcessBench::TrueTip_R() {
  Eigen::Vector3d p_R;
  std::string message;
  for (int attempt = 0; attempt < 50; ++attempt) {
    if (ioct::sim::ReadRobotTruth(truth_file_, mount_.axis_nodes, &p_R, &message)) return p_R;
    std::this_thread::sleep_for(milliseconds(10));
  }
  throw std::runtime_error("ProcessBench: " + message);
}

}  // namespace ioct::demo
