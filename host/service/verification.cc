#include "ioct/host/service/verification.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "ioct/host/pose_fusion.h"

namespace ioct::host::service {

Verification VerifyTip(const ioct::host::NeedlePose& pose, const ioct::host::RefractionCorrection& correction,
                       const std::optional<CarriedEstimate>& carried, const Eigen::Vector3d& p_R_measured_um,
                       const Eigen::Vector3d& p_GT, const NavigationOptions& options) {
  Verification result;
  result.measurement = {.p_N = correction.GeometricFromOptical(pose.p_VN_um),
                        .covariance_um2 = pose.tip_covariance_um2,
                        .inside_retina = pose.summary.tip_inserted};
  result.tip_V_um = pose.p_VN_um;
  result.tip_covariance_um2 = pose.tip_covariance_um2;
  if (options.fuse_odometry && carried) {
    // Two independent measurements of the same tip: the verification's estimate, and the last stop's
    // estimate carried here by the robot's measured motion (its covariance plus the robot's own error),
    // weighted by their covariances, in geometric G (the optical covariances are used for G: they
    // overstate the depth part below the ILM by up to the refractive index).
    const Eigen::Vector3d predicted_G = carried->T_RG.inverse() * p_R_measured_um;
    const Eigen::Matrix3d carried_um2 = carried->covariance_um2 + options.robot_motion_sigma_um *
                                                                      options.robot_motion_sigma_um *
                                                                      Eigen::Matrix3d::Identity();
    result.consistency_chi2 = ioct::host::InnovationChi2(
        result.measurement.p_N, result.measurement.covariance_um2, predicted_G, carried_um2);
    Eigen::Vector3d fused_G;
    Eigen::Matrix3d fused_um2;
    if (result.consistency_chi2 <= options.correction.consistency_chi2 &&
        ioct::host::FuseByCovariance(predicted_G, carried_um2, result.measurement.p_N,
                                     result.measurement.covariance_um2, &fused_G, &fused_um2)) {
      result.tip_V_um = correction.OpticalFromGeometric(fused_G);
      result.tip_covariance_um2 = fused_um2;
    }
  }
  result.tip_G_um = correction.GeometricFromOptical(result.tip_V_um);
  result.decision =
      ioct::host::DecideCorrection(result.tip_G_um, result.tip_covariance_um2, p_GT, result.consistency_chi2,
                                   options.correction, &result.measurement);
  result.tip_sigma_um = std::sqrt(std::max(
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(result.tip_covariance_um2).eigenvalues().maxCoeff(),
      0.0));
  return result;
}

}  // namespace ioct::host::service
