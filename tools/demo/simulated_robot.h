#pragma once
/// @file The console's stand-in for the controller and drives when they run in-process (ioct-demo runs
/// the real ones, process_bench.h): a three-axis
/// Cartesian stage carrying the needle, with an unseen positioning error per move (default 5 +- 2 um,
/// the robot accuracy the issue asks the simulator for), the approval-token check and plan-id replay
/// refusal of the controller, and the hidden robot-to-volume transform that the microscope simulator
/// uses to place the needle. The host side never reads the truth.
///
/// Frames and units: R = robot base (z up, y along the needle's lateral direction by construction of
/// the mount); V = the simulator's volume frame with GEOMETRIC depth (scene_parameters.h); um, s.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <random>
#include <set>
#include <string>

#include "bench.h"
#include "ioct/proto/approval_token.h"
#include "ioct/v1/motion.pb.h"

namespace ioct::demo {

/// Options of the simulated robot. Validate() throws std::invalid_argument naming the field.
struct SimulatedRobotOptions {
  double error_mean_um = 5.0;  ///< mean magnitude of the unseen error per move, [0, 100]
  double error_sd_um = 2.0;    ///< its standard deviation, [0, 100]
  void Validate() const;
};

/// Not thread-safe.
class SimulatedRobot {
 public:
  /// `X_VR`: hidden pose of R in V (geometric). `needle_direction_R`: unit needle axis in R.
  SimulatedRobot(const Eigen::Isometry3d& X_VR, const Eigen::Vector3d& needle_direction_R,
                 const ioct::proto::ApprovalKey& key, const SimulatedRobotOptions& options,
                 std::uint64_t seed);

  /// Puts the tip exactly at p_RN (homing; no error).
  void Home(const Eigen::Vector3d& p_RN);
  /// Moves to p_RN with the unseen error (a jog, e.g. for the accuracy experiment).
  void MoveTo(const Eigen::Vector3d& p_RN);
  /// This robot's approval nonce (drawn at construction, like a controller start) and an expiry
  /// `validity` from now on the steady clock.
  ioct::proto::ApprovalScope ApprovalScopeFor(std::chrono::nanoseconds validity) const;
  /// Executes a plan like the controller: token must verify, nonce must be this robot's, the approval
  /// must not have expired (nor last more than 60 s, the controller's default), plan id must be new,
  /// segments must start at the commanded position (within 1 um). The tip ends at the last segment's end
  /// plus the error.
  ExecutionResult Execute(const ioct::v1::Plan& plan);
  /// The controller's Abort: a plan here runs to its end within Execute(), so nothing is moving when this
  /// comes; the abort is counted and the robot stays where it is. Always sent.
  ioct::host::service::AbortStatus Abort(const std::string& reason);
  /// Aborts received, the last one's reason.
  int aborts() const { return aborts_; }
  const std::string& last_abort_reason() const { return last_abort_reason_; }

  /// What the encoders report (the commanded position: the error is unseen), um in R.
  const Eigen::Vector3d& measured_cp_R() const { return commanded_R_; }
  /// Truth for the simulator and the scoring: tip in V, geometric um.
  Eigen::Vector3d TrueTip_V() const { return X_VR_ * true_R_; }
  /// Truth: unit needle axis in V.
  Eigen::Vector3d TrueDirection_V() const { return X_VR_.linear() * needle_direction_R_; }
  const Eigen::Isometry3d& X_VR() const { return X_VR_; }

 private:
  Eigen::Vector3d Error();

  Eigen::Isometry3d X_VR_;
  Eigen::Vector3d needle_direction_R_;
  ioct::proto::ApprovalKey key_;
  SimulatedRobotOptions options_;
  std::mt19937_64 rng_;
  Eigen::Vector3d commanded_R_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d true_R_ = Eigen::Vector3d::Zero();
  std::set<std::uint64_t> executed_plans_;
  std::uint64_t nonce_;
  int aborts_ = 0;
  std::string last_abort_reason_;
};

}  // namespace ioct::demo
