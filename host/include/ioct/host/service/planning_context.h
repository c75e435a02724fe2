#pragma once
/// @file What the planner needs from one volume, as the navigation session (navigation_session.h) builds
/// it before each plan: the layers near the target (the second virtual B-scan through the target along the
/// needle, layer_probe.h, and the layers the pose found along the needle) and the planning request with the
/// online registration anchored at the estimated tip and the robot's measured position there
/// (DESIGN.md steps 6-8).
///
/// Frames and units: V = volume frame (optical depth), G = geometric (refraction.h), R = robot base; um.

#include <Eigen/Core>
#include <cstdint>
#include <string>

#include "ioct/host/layer_probe.h"
#include "ioct/host/layer_profile.h"
#include "ioct/host/needle_pose.h"
#include "ioct/host/refraction.h"
#include "ioct/host/trajectory_planner.h"
#include "ioct/host/volume.h"

namespace ioct::host::service {

/// Layers and request of one plan. `request.layers` points at `layers`: not copyable.
struct PlanningContext {
  PlanningContext() = default;
  PlanningContext(const PlanningContext&) = delete;
  PlanningContext& operator=(const PlanningContext&) = delete;

  ioct::host::LayerMap layers{15.0};
  ioct::host::PlanningRequest request;
};

/// Confidence of a pose in [0, 1]: the smaller inlier fraction of its two line fits.
double PoseQuality(const ioct::host::NeedlePose& pose);

/// Adds to `context` the layers of `probe` through the target `p_VT` along the needle of `pose` in
/// `volume` (with the samples on the needle itself dropped: at J the needle lies in that slice;
/// `needle_layer_exclusion_um` as NeedlePoseOptions), then the layers `pose` found along the needle.
/// Returns a line for the log: what the probe saw, or why it saw nothing.
std::string AddLayersThroughTarget(ioct::host::LayerProbe& probe, const ioct::host::Volume& volume,
                                   const ioct::host::NeedlePose& pose, const Eigen::Vector3d& p_VT,
                                   double needle_layer_exclusion_um, PlanningContext* context);

/// Fills `context->request` for plan `plan_id` to `p_VT` from `pose`, with the registration anchored at
/// the tip (geometric by `context->layers` and `refraction`) and the robot's measured tip `p_R_measured_um`.
void FillPlanningRequest(const ioct::host::NeedlePose& pose, const Eigen::Vector3d& p_VT,
                         std::uint64_t plan_id, const Eigen::Vector3d& p_R_measured_um,
                         const ioct::host::RefractionOptions& refraction, PlanningContext* context);

}  // namespace ioct::host::service
