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

#include "ioct/host/service/devices.h"

namespace ioct::demo {

/// How long an approval given by the demo's or the console's operator lasts: the plan is sent at once, so
/// this only has to cover the link (the controller refuses more than its max_approval_validity_ms).
inline constexpr std::chrono::seconds kApprovalValidity{10};

using ExecutionResult = ioct::host::service::ExecutionResult;

/// A simulator bench: the service's devices (host/service/devices.h) plus, for the scoring only, where the
/// needle really is. The loop passes it on as its MicroscopeSource and RobotLink.
class Bench : public ioct::host::service::MicroscopeSource, public ioct::host::service::RobotLink {
 public:
  /// Truth for the scoring: the tip in R and in V (geometric), where it really is.
  virtual Eigen::Vector3d TrueTip_R() = 0;
  virtual Eigen::Vector3d TrueTip_V() = 0;
};

}  // namespace ioct::demo
