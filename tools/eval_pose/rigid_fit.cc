#include "rigid_fit.h"

#include <Eigen/Dense>
#include <cmath>

namespace ioct::eval {

RigidFitResult FitRobotToVolume(const std::vector<Eigen::Vector3d>& t_RF_um,
                                const std::vector<Eigen::Matrix3d>& R_RF,
                                const std::vector<Eigen::Vector3d>& p_VN_um) {
  const std::size_t n = p_VN_um.size();
  RigidFitResult result;
  double rotation_spread = 0.0;
  for (std::size_t i = 0; i < R_RF.size(); ++i)
    rotation_spread = std::max(rotation_spread, (R_RF[i] - R_RF[0]).norm());
  result.offset_estimated = rotation_spread > 1e-3;
  Eigen::Matrix3Xd source(3, static_cast<Eigen::Index>(n)), target(3, static_cast<Eigen::Index>(n));
  for (std::size_t i = 0; i < n; ++i) target.col(static_cast<Eigen::Index>(i)) = p_VN_um[i];
  for (result.iterations = 1; result.iterations <= 200; ++result.iterations) {
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Matrix3d R = R_RF.empty() ? Eigen::Matrix3d::Identity() : R_RF[i];
      source.col(static_cast<Eigen::Index>(i)) = t_RF_um[i] + R * result.p_FN_um;
    }
    result.X_VR.matrix() = Eigen::umeyama(source, target, false);
    if (!result.offset_estimated) break;
    // p_FN minimising sum |X_VR (t_i + R_i p) - p_i|^2: each term's Jacobian R_VR R_i is orthonormal.
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Matrix3d A = result.X_VR.linear() * R_RF[i];
      sum += A.transpose() * (p_VN_um[i] - result.X_VR.translation() - result.X_VR.linear() * t_RF_um[i]);
    }
    const Eigen::Vector3d next = sum / static_cast<double>(n);
    const double change = (next - result.p_FN_um).norm();
    result.p_FN_um = next;
    if (change < 1e-4) break;
  }
  double sum_sq = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Matrix3d R = R_RF.empty() ? Eigen::Matrix3d::Identity() : R_RF[i];
    sum_sq += (result.X_VR * (t_RF_um[i] + R * result.p_FN_um) - p_VN_um[i]).squaredNorm();
  }
  result.residual_rms_um = n > 0 ? std::sqrt(sum_sq / static_cast<double>(n)) : 0.0;
  return result;
}

}  // namespace ioct::eval
