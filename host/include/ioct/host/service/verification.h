#pragma once
/// @file The verification after the plan's motion (DESIGN.md step 9; docs/planning.md): the tip measured at
/// rest, fused with the last stop's estimate carried there by the robot's measured motion when the two
/// agree (host/pose_fusion.h FuseByCovariance), and the decision on a corrective step
/// (host/correction_decision.h DecideCorrection).
///
/// Frames and units: V = volume frame (optical depth); G = geometric (refraction.h); R = robot base. um,
/// um^2.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <optional>

#include "ioct/host/correction_decision.h"
#include "ioct/host/needle_pose.h"
#include "ioct/host/refraction.h"
#include "ioct/host/service/navigation_options.h"

namespace ioct::host::service {

/// The last stop's estimate of the tip, to be carried forward by the robot's measured motion.
struct CarriedEstimate {
  Eigen::Affine3d T_RG = Eigen::Affine3d::Identity();  ///< the stop's registration, anchored at its tip
  Eigen::Matrix3d covariance_um2 = Eigen::Matrix3d::Identity();  ///< its tip's covariance
};

/// What the verification found.
struct Verification {
  ioct::host::VerificationMeasurement measurement;     ///< the verification's own, G, before any fusion
  Eigen::Vector3d tip_V_um = Eigen::Vector3d::Zero();  ///< after any fusion, V
  Eigen::Vector3d tip_G_um = Eigen::Vector3d::Zero();  ///< after any fusion, G
  Eigen::Matrix3d tip_covariance_um2 = Eigen::Matrix3d::Identity();  ///< after any fusion
  double tip_sigma_um = 0.0;       ///< sqrt of that covariance's largest eigenvalue
  double consistency_chi2 = -1.0;  ///< InnovationChi2 of the two; < 0: no carried estimate, not tested
  ioct::host::CorrectionDecision decision;
};

/// Verifies the tip of `pose` (estimated at rest, V) against the planned target `p_GT`: converted to G by
/// `correction`; with `carried` (and options.fuse_odometry) the carried estimate is p_G = T_RG^-1 p_R at the
/// robot's measured tip `p_R_measured_um`, its covariance plus options.robot_motion_sigma_um^2 per axis,
/// and the two are fused when their innovation chi2 <= options.correction.consistency_chi2 (when they
/// disagree one of them is wrong, and their weighted mean is no better than either).
Verification VerifyTip(const ioct::host::NeedlePose& pose, const ioct::host::RefractionCorrection& correction,
                       const std::optional<CarriedEstimate>& carried, const Eigen::Vector3d& p_R_measured_um,
                       const Eigen::Vector3d& p_GT, const NavigationOptions& options);

}  // namespace ioct::host::service
