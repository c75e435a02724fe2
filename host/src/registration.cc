#include "ioct/host/registration.h"

#include <cmath>
#include <string>

#include "ioct/proto/check.h"

namespace ioct::host {

double ThetaZFromNeedleDirection(const Eigen::Vector3d& needle_direction) {
  IOCT_CHECK(needle_direction.head<2>().norm() > 0.0,
             std::string("ThetaZFromNeedleDirection: the direction has no lateral component"));
  return std::atan2(needle_direction.x(), needle_direction.y());
}

Eigen::Matrix3d OnlineRotation_GR(double theta_z_rad) {
  IOCT_CHECK(std::isfinite(theta_z_rad), "OnlineRotation_GR: theta_z_rad = " + std::to_string(theta_z_rad));
  const Eigen::Vector3d v_z(0.0, 0.0, -1.0);
  const Eigen::Vector3d v_y(std::sin(theta_z_rad), std::cos(theta_z_rad), 0.0);
  const Eigen::Vector3d v_x = v_y.cross(v_z);
  Eigen::Matrix3d C;
  C.col(0) = v_x;
  C.col(1) = v_y;
  C.col(2) = v_z;
  return C;
}

Eigen::Isometry3d OnlineRegistration_RG(double theta_z_rad, const Eigen::Vector3d& p_GN,
                                        const Eigen::Vector3d& p_RN) {
  IOCT_CHECK(p_GN.allFinite() && p_RN.allFinite(),
             std::string("OnlineRegistration_RG: non-finite tip position"));
  // C is orthonormal with det +1 by construction, so C^-1 = C^T.
  const Eigen::Matrix3d R_RG = OnlineRotation_GR(theta_z_rad).transpose();
  Eigen::Isometry3d X_RG = Eigen::Isometry3d::Identity();
  X_RG.linear() = R_RG;
  X_RG.translation() = p_RN - R_RG * p_GN;
  return X_RG;
}

Eigen::Affine3d AnchoredRegistration_RG(const Eigen::Matrix3d& A_RG, const Eigen::Vector3d& p_GN,
                                        const Eigen::Vector3d& p_RN) {
  IOCT_CHECK(A_RG.allFinite() && p_GN.allFinite() && p_RN.allFinite(),
             std::string("AnchoredRegistration_RG: non-finite input"));
  Eigen::Affine3d T_RG = Eigen::Affine3d::Identity();
  T_RG.linear() = A_RG;
  T_RG.translation() = p_RN - A_RG * p_GN;
  return T_RG;
}

}  // namespace ioct::host
