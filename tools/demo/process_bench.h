#pragma once
/// @file The demo's bench as separate processes, the way the system runs on the robot: ioct-drive-sim
/// (three CiA 402 joints x, y, z on the simulated CAN bus, with their unseen positioning error and a truth
/// file of the true joint positions), ioct-modbus-sim (foot pedal and dead-man switch), ioct-controller
/// (CAN master, plan acceptance with the approval token, trajectory execution) and, per scene, ioct-sim
/// microscope (images the needle where the truth file says the robot is and streams the B-scans). The host
/// side here is the service's real devices: a ControllerRobotLink (the controller client over TCP) and a
/// ReceiverMicroscopeSource (the receiver that assembles the B-scan stream), as ioct-hostd uses them.
/// Only the scoring reads the truth file.
///
/// Frames and units: R = robot base = the joints' axes (x, y, z; um); V = the simulator's volume frame.

#include <Eigen/Geometry>
#include <chrono>
#include <cstdint>
#include <memory>
#include <string>

#include "bench.h"
#include "ioct/host/service/controller_robot_link.h"
#include "ioct/host/service/receiver_microscope_source.h"
#include "ioct/sim/robot_microscope.h"
#include "ioct/sim/scene_parameters.h"
#include "ioct/tools/child_process.h"

namespace ioct::demo {

/// Options of the bench. Validate() throws std::invalid_argument naming the field.
struct ProcessBenchOptions {
  std::string bin_dir;  ///< where ioct-drive-sim, ioct-modbus-sim, ioct-controller and ioct-sim are
  std::string run_dir;  ///< created; configurations, the truth file and every process's log
  std::uint64_t seed = 1;
  Eigen::Vector3d initial_R_um{2000.0, -3000.0, 1500.0};  ///< joint positions at power-on
  /// Unseen positioning error of each joint, redrawn after every move: |N(mean, sd)| with a random sign.
  /// The defaults give a 3-D error of about 5 +- 2 um (the robot accuracy of the issue).
  double joint_error_mean_um = 2.5;
  double joint_error_sd_um = 1.5;
  int render_threads = 1;       ///< of the microscope, 1..64
  double bscan_rate_hz = 20.0;  ///< volumes' B-scans streamed over 1 / rate, (0, 1000]
  std::chrono::milliseconds acquire_timeout{30000};
  std::chrono::milliseconds motion_timeout{120000};
  void Validate() const;
};

/// Not thread-safe (one workflow drives it).
class ProcessBench : public Bench {
 public:
  /// Starts the drive simulator, the Modbus simulator and the controller, connects to the controller and
  /// waits until it has enabled the drives. Throws std::runtime_error saying which process failed, with
  /// the tail of its log.
  /// `key` is the approval key the host signs with; the controller reads it from the run directory's
  /// approval.key, written with mode 0600.
  ProcessBench(const ProcessBenchOptions& options, const ioct::proto::ApprovalKey& key);
  ~ProcessBench() override;

  /// (Re)starts the microscope on `scene` with the needle hung on the robot by `mount`.
  void ShowScene(const ioct::sim::SceneParameters& scene, const ioct::sim::NeedleMount& mount);

  bool Acquire(ioct::host::Volume* volume, ioct::host::AxialProjection* projection,
               std::string* why) override;
  Eigen::Vector3d MeasuredTip_R() override;
  /// ControllerRobotLink::ApprovalScopeFor.
  ioct::proto::ApprovalScope ApprovalScopeFor(std::chrono::nanoseconds validity) override;
  /// ControllerRobotLink::Execute (a stop by the controller adds the tail of its log).
  ExecutionResult Execute(const ioct::v1::Plan& plan) override;
  /// ControllerRobotLink::Abort.
  ioct::host::service::AbortStatus Abort(const std::string& reason) override;
  Eigen::Vector3d TrueTip_R() override;
  Eigen::Vector3d TrueTip_V() override { return mount_.X_VR * TrueTip_R(); }

  /// When the controller has latched a fault: the operator acknowledges it with the authenticated fault
  /// reset (ControllerClient::ResetFaults, signed with the run's approval key; a new session would
  /// reset nothing) and waits until the drives are enabled with no fault. A reset refused while the cause
  /// persists is tried again every 250 ms for up to 10 s. Returns the faults acknowledged ("" when there
  /// were none); throws std::runtime_error when the reset is still refused after that or the controller
  /// does not enable again.
  std::string AcknowledgeFaults();

  const std::string& run_dir() const { return options_.run_dir; }
  const ioct::v1::ControllerState LatestState() const;

 private:
  std::string Tail(const ioct::tools::ChildProcess& process) const;
  void ConnectToController();
  /// Waits until the controller is ENABLED without faults; throws std::runtime_error otherwise.
  void WaitUntilEnabled();

  ProcessBenchOptions options_;
  ioct::proto::ApprovalKey key_;
  std::string truth_file_;
  std::unique_ptr<ioct::tools::ChildProcess> drives_;
  std::unique_ptr<ioct::tools::ChildProcess> io_;
  std::unique_ptr<ioct::tools::ChildProcess> controller_;
  std::unique_ptr<ioct::tools::ChildProcess> microscope_;
  std::unique_ptr<ioct::host::service::ControllerRobotLink> robot_;
  std::unique_ptr<ioct::host::service::ReceiverMicroscopeSource> microscope_source_;
  ioct::sim::NeedleMount mount_;
  std::chrono::steady_clock::time_point scene_start_{};  ///< volumes of an earlier scene are not this one's
  int scenes_ = 0;
};

/// The directory of the running executable (/proc/self/exe), where the demo finds its sibling programs.
std::string ExecutableDirectory();

}  // namespace ioct::demo
