#include "ioct/host/pose_fusion.h"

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

}  // namespace ioct::host
