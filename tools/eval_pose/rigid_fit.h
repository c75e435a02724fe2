#pragma once
/// @file Rigid fit between robot poses and estimated needle tips (issue 5, robot-pose consistency on
/// the real needle volumes): p_VN_i = X_VR * (t_RF_i + R_RF_i * p_FN), with X_VR (the robot base in the
/// volume frame) and the tip offset p_FN in the robot's flange frame F unknown. Solved by alternating
/// Umeyama (Umeyama 1991, no scaling) for X_VR with a linear least-squares step for p_FN. Without
/// rotations (all R_RF_i equal) p_FN is not observable and is held at zero.
///
/// Frames and units: micrometres; R = robot base, F = flange (the moving platform), V = volume, N = tip.

#include <Eigen/Geometry>
#include <vector>

namespace ioct::eval {

struct RigidFitResult {
  Eigen::Isometry3d X_VR = Eigen::Isometry3d::Identity();
  Eigen::Vector3d p_FN_um = Eigen::Vector3d::Zero();
  double residual_rms_um = 0.0;
  int iterations = 0;
  bool offset_estimated = false;  ///< false when the rotations do not vary enough to observe p_FN
};

/// Fits the model above to N >= 3 pairs. `R_RF` may be empty (pure translations). Precondition: sizes
/// agree (checked by the caller).
RigidFitResult FitRobotToVolume(const std::vector<Eigen::Vector3d>& t_RF_um,
                                const std::vector<Eigen::Matrix3d>& R_RF,
                                const std::vector<Eigen::Vector3d>& p_VN_um);

}  // namespace ioct::eval
