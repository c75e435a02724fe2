#pragma once
/// @file What the host service (issue 13) acts on, as interfaces that carry no ground truth: a microscope
/// that delivers volumes, a robot that executes approved plans and reports where its encoders say the tip
/// is. Implementations: the demo's simulator benches (tools/demo/bench.h), a recorded-volume replay
/// (ioct-hostd --replay), the microscope receiver and the controller client of a real bench. Nothing here
/// can see where the needle really is: only a demo's scoring reads the simulator's truth, through its own
/// interface.
///
/// Frames and units: R = robot base; V = volume frame (optical depth in the volumes). um, s.

#include <Eigen/Core>
#include <chrono>
#include <string>

#include "ioct/host/axial_projection.h"
#include "ioct/host/volume.h"
#include "ioct/proto/approval_token.h"
#include "ioct/v1/motion.pb.h"

namespace ioct::host::service {

/// Volumes of the eye with the needle in it.
class MicroscopeSource {
 public:
  virtual ~MicroscopeSource() = default;
  /// The next volume imaged after the end of the robot's last motion. `projection` is filled when the
  /// source assembles one on arrival (left empty otherwise: the pose estimator computes it). False with
  /// `why` (the microscope stopped, the link is down, no volume within the source's timeout).
  virtual bool Acquire(ioct::host::Volume* volume, ioct::host::AxialProjection* projection,
                       std::string* why) = 0;
};

/// Outcome of executing a plan.
struct ExecutionResult {
  bool ok = false;
  std::string message;         ///< why refused or stopped (not approved, replay, fault, timeout)
  double motion_time_s = 0.0;  ///< from sending the plan to the end of the motion
  /// Not ok, and the plan was sent but its end was not seen (a timeout, the link lost): the robot may
  /// still be moving, and the caller sends RobotLink::Abort. False when the controller refused the plan
  /// or stopped it itself (a fault).
  bool may_be_moving = false;
};

/// Outcome of sending an Abort: sent, or why it could not be (the link is down).
struct [[nodiscard]] AbortStatus {
  bool sent = false;
  std::string message;  ///< why not sent
};

/// The motion controller and its robot.
class RobotLink {
 public:
  virtual ~RobotLink() = default;
  /// Where the robot says the tip is (encoders), R.
  virtual Eigen::Vector3d MeasuredTip_R() = 0;
  /// What an approval given now is bound to (ioct/proto/approval_token.h): the controller's current
  /// start and an expiry `validity` from now on its clock.
  virtual ioct::proto::ApprovalScope ApprovalScopeFor(std::chrono::nanoseconds validity) = 0;
  /// Sends an approved (signed) plan and waits for the end of its motion.
  virtual ExecutionResult Execute(const ioct::v1::Plan& plan) = 0;
  /// Stops any motion under control (the controller's Abort, motion.proto; it stays stopped until the
  /// next approved plan). Sent on the operator's abort and when an execution failed while the robot may
  /// be moving. Returns without waiting for the stop; not sent when the link is down (the controller's
  /// host-heartbeat watchdog stops a motion whose host is gone).
  virtual AbortStatus Abort(const std::string& reason) = 0;
};

}  // namespace ioct::host::service
