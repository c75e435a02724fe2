#include "ioct/host/service/planning_context.h"

#include <algorithm>

#include "ioct/host/registration.h"

namespace ioct::host::service {

double PoseQuality(const ioct::host::NeedlePose& pose) {
  auto fraction = [](const ioct::host::LineFitSummary& fit) {
    return fit.point_count > 0 ? static_cast<double>(fit.inlier_count) / fit.point_count : 0.0;
  };
  return std::min(fraction(pose.summary.projection_fit), fraction(pose.summary.bscan_fit));
}

std::string AddLayersThroughTarget(ioct::host::LayerProbe& probe, const ioct::host::Volume& volume,
                                   const ioct::host::NeedlePose& pose, const Eigen::Vector3d& p_VT,
                                   double needle_layer_exclusion_um, PlanningContext* context) {
  std::string line;
  ioct::host::LayerProfile profile;
  const ioct::host::LayerProbeStatus probed =
      probe.Probe(volume, p_VT.head<2>(), pose.direction_V.head<2>(), &profile);
  if (probed.ok) {
    // At J the needle lies in this slice (it points at the target): its reflection is no ILM.
    // (Below the axis only 30 um: the surfaces lie in the needle's shadow, not on it; the RPE under a
    // tip at the target is what the verification needs.)
    (void)ioct::host::DropLayerSamplesOnNeedle(pose.p_VN_um, pose.direction_V, needle_layer_exclusion_um,
                                               &profile, 30.0);
    context->layers.Add(profile);
    const auto& seen = probe.summary();
    line = "layers through the target: ILM seen in " + std::to_string(seen.ilm_confident) + ", RPE in " +
           std::to_string(seen.rpe_confident) + " of " + std::to_string(profile.column_count()) +
           " columns, " + std::to_string(probe.columns_from_neighbours()) +
           " filled from the neighbouring slices";
  } else {
    line = "layers through the target: " + probed.message;
  }
  if (pose.layers.column_count() > 0) context->layers.Add(pose.layers);
  return line;
}

void FillPlanningRequest(const ioct::host::NeedlePose& pose, const Eigen::Vector3d& p_VT,
                         std::uint64_t plan_id, const Eigen::Vector3d& p_R_measured_um,
                         const ioct::host::RefractionOptions& refraction, PlanningContext* context) {
  const ioct::host::RefractionCorrection correction(context->layers, refraction);
  const Eigen::Vector3d p_GN = correction.GeometricFromOptical(pose.p_VN_um);
  const double theta_z = ioct::host::ThetaZFromNeedleDirection(pose.direction_V);
  const Eigen::Isometry3d X_RG = ioct::host::OnlineRegistration_RG(theta_z, p_GN, p_R_measured_um);
  auto& request = context->request;
  request.plan_id = plan_id;
  request.needle = {pose.p_VN_um, pose.direction_V, PoseQuality(pose), pose.tip_covariance_um2};
  request.p_VT = p_VT;
  request.layers = &context->layers;
  request.T_RG = Eigen::Affine3d(X_RG.matrix());
}

}  // namespace ioct::host::service
