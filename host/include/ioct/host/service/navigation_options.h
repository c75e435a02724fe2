#pragma once
/// @file Options of the host service's navigation (navigation_session.h): the planner, the safety checks,
/// the corrective-step decision, the retries and the staged execution with its fusion of resting volumes.
///
/// Frames and units: N = needle frame (x_N along the needle); um.

#include <Eigen/Core>

#include "ioct/host/correction_decision.h"
#include "ioct/host/plan_safety.h"
#include "ioct/host/trajectory_planner.h"

namespace ioct::host::service {

/// Options of a navigation. Validate() throws std::invalid_argument naming the field and the accepted range.
struct NavigationOptions {
  ioct::host::PlannerOptions planner;
  ioct::host::PlanSafetyOptions safety;
  /// When a corrective step is taken (tolerance, significance, consistency with the robot's motion).
  ioct::host::CorrectionOptions correction;
  int max_corrections = 1;  ///< corrective steps verify may ask for, [0, 10] (the session takes at most one)
  int pose_retries = 2;     ///< extra volumes when the pose fails, >= 0
  /// Staged execution: stop after the free-space part t_A, re-acquire at J (the needle above the
  /// tissue, near the target, more of it in view), and plan t_B again from the tip measured there.
  /// false: the paper's single two-part plan.
  bool staged = true;
  /// Staged execution also stops at the end of the approach, just before the needle meets the ILM (the
  /// contact margin before it), measures the tip there and plans the insertion as a straight step to the
  /// target (PlanCorrection) through the safety checks.
  bool stop_before_contact = true;
  /// Volumes whose estimates are fused (NavigationSession::AcquireAndEstimateAtRest) where the next motion
  /// depends on the tip: at each stop and at verification; [1, 9]. The first estimate, before t_A, uses one.
  int volumes_at_rest = 3;
  /// Staged execution: the verification's tip fuses its own estimate and the last stop's estimate carried
  /// forward by the robot's measured motion (the stop's registration), weighted by their covariances
  /// (host/pose_fusion.h FuseByCovariance).
  bool fuse_odometry = true;
  /// Standard deviation of the robot's motion per axis, um (the paper's robot: 5 +- 2 um), added to the
  /// carried estimate's covariance in that fusion. Finite, >= 0.
  double robot_motion_sigma_um = 5.0;
  /// Physical tip relative to the tip the pose pipeline reports, in the needle frame N (x_N along the
  /// needle), um: p_VN += R_VN * tip_offset_N_um after every estimate (a bench calibration of the needle
  /// type). Finite.
  Eigen::Vector3d tip_offset_N_um = Eigen::Vector3d::Zero();

  /// Validates these options and the planner's and safety's.
  void Validate() const;
};

}  // namespace ioct::host::service
