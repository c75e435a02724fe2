#include "ioct/host/pose_fusion.h"

#include <Eigen/Cholesky>
#include <algorithm>

namespace ioct::host {

int FuseRestingPoses(const std::vector<NeedlePose>& estimates, NeedlePose* fused) {
  std::vector<const NeedlePose*> ok;
  for (const NeedlePose& estimate : estimates) {
    if (estimate.ok()) ok.push_back(&estimate);
  }
  if (ok.empty()) return 0;
  Eigen::Vector3d median;
  std::vector<double> values(ok.size());
  for (int axis = 0; axis < 3; ++axis) {
    for (std::size_t i = 0; i < ok.size(); ++i) values[i] = ok[i]->p_VN_um[axis];
    std::sort(values.begin(), values.end());
    const std::size_t half = values.size() / 2;
    median[axis] = values.size() % 2 == 1 ? values[half] : 0.5 * (values[half - 1] + values[half]);
  }
  const NeedlePose* nearest = ok.front();
  for (const NeedlePose* estimate : ok) {
    if ((estimate->p_VN_um - median).norm() < (nearest->p_VN_um - median).norm()) nearest = estimate;
  }
  *fused = *nearest;
  const Eigen::Vector3d shift = median - nearest->p_VN_um;
  fused->p_VN_um = median;
  fused->p_VN_geometric_um += shift;
  return static_cast<int>(ok.size());
}

bool FuseByCovariance(const Eigen::Vector3d& a, const Eigen::Matrix3d& covariance_a, const Eigen::Vector3d& b,
                      const Eigen::Matrix3d& covariance_b, Eigen::Vector3d* fused,
                      Eigen::Matrix3d* fused_covariance) {
  if (!a.allFinite() || !b.allFinite() || !covariance_a.allFinite() || !covariance_b.allFinite())
    return false;
  const Eigen::LLT<Eigen::Matrix3d> llt_a(covariance_a), llt_b(covariance_b);
  if (llt_a.info() != Eigen::Success || llt_b.info() != Eigen::Success ||
      !covariance_a.isApprox(covariance_a.transpose()) || !covariance_b.isApprox(covariance_b.transpose()))
    return false;
  const Eigen::Matrix3d information =
      llt_a.solve(Eigen::Matrix3d::Identity()) + llt_b.solve(Eigen::Matrix3d::Identity());
  const Eigen::LLT<Eigen::Matrix3d> llt(information);
  if (llt.info() != Eigen::Success) return false;
  const Eigen::Matrix3d covariance = llt.solve(Eigen::Matrix3d::Identity());
  *fused = covariance * (llt_a.solve(a) + llt_b.solve(b));
  *fused_covariance = 0.5 * (covariance + covariance.transpose());
  return true;
}

}  // namespace ioct::host
