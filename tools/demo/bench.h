#pragma once
/// @file What the closed loop acts on: a microscope that images the needle, a robot that executes
/// approved plans and reports where its encoders say it is, and (for scoring only) the simulator's truth.
/// ProcessBench (process_bench.h) is the demo's: the microscope, drive and Modbus simulators and the
/// motion controller as separate processes. InProcessBench (in_process_bench.h) renders and moves in
/// the calling process, for the interactive console.
///
/// Frames and units: R = robot base; V = the simulator's volume frame (the host sees optical depth in the
/// volumes; the truth is geometric). um, s.

#include <Eigen/Core>
#include <chrono>
#include <string>

#include "ioct/host/axial_projection.h"
#include "ioct/host/volume.h"
#include "ioct/proto/approval_token.h"
#include "ioct/v1/motion.pb.h"

namespace ioct::demo {

/// How long an approval given by the demo's or the console's operator lasts: the plan is sent at once, so
/// this only has to cover the link (the controller refuses more than its max_approval_validity_ms).
inline constexpr std::chrono::seconds kApprovalValidity{10};

/// Outcome of executing a plan.
struct ExecutionResult {
  bool ok = false;
  std::string message;         ///< why refused or stopped (not approved, replay, fault, timeout)
  double motion_time_s = 0.0;  ///< from sending the plan to the end of the motion
};

class Bench {
 public:
  virtual ~Bench() = default;
  /// A volume imaged after the end of the last motion. `projection` is filled when the bench assembles
  /// one on arrival (left empty otherwise: the estimator computes it). False with `why`.
  virtual bool Acquire(ioct::host::Volume* volume, ioct::host::AxialProjection* projection,
                       std::string* why) = 0;
  /// Where the robot says the tip is (encoders), R.
  virtual Eigen::Vector3d MeasuredTip_R() = 0;
  /// What an approval given now is bound to (ioct/proto/approval_token.h): the robot's current start and an
  /// expiry `validity` from now on its clock.
  virtual ioct::proto::ApprovalScope ApprovalScopeFor(std::chrono::nanoseconds validity) = 0;
  /// Executes an approved plan and waits for its end.
  virtual ExecutionResult Execute(const ioct::v1::Plan& plan) = 0;
  /// Truth for the scoring: the tip in R and in V (geometric), where it really is.
  virtual Eigen::Vector3d TrueTip_R() = 0;
  virtual Eigen::Vector3d TrueTip_V() = 0;
};

}  // namespace ioct::demo
