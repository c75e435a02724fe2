#include "ioct/host/plan_safety.h"

#include "option_range.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "ioct/host/needle_tip_fit.h"

namespace ioct::host {

namespace {

std::string Um(double value) {
  std::ostringstream out;
  out.precision(1);
  out << std::fixed << value << " um";
  return out.str();
}

// The profile whose line passes nearest to the lateral point, within the map's tolerance.
const LayerProfile* NearestProfile(const LayerMap& layers, const Eigen::Vector2d& p_V_um) {
  const LayerProfile* best = nullptr;
  double best_distance = std::numeric_limits<double>::infinity();
  for (const auto& profile : layers.profiles()) {
    const double distance = profile.DistanceFromLine(p_V_um);
    if (distance <= layers.max_line_distance_um() && distance < best_distance) {
      best = &profile;
      best_distance = distance;
    }
  }
  return best;
}

void CheckLayers(const PlanningRequest& request, const PlanningResult& planned,
                 const RefractionCorrection& correction, const PlanSafetyOptions& options,
                 SafetyVerdict* verdict) {
  const LayerMap& layers = correction.layers();
  const Eigen::Vector2d target_lateral = request.p_VT.head<2>();
  const LayerProfile* profile = NearestProfile(layers, target_lateral);
  if (profile == nullptr) {
    verdict->refusals.push_back(
        {RefusalCode::kLowLayerQuality, "no virtual B-scan with ILM/RPE passes within " +
                                            Um(layers.max_line_distance_um()) + " of the target"});
    return;
  }
  const double column = profile->ColumnOf(target_lateral);
  const double found = profile->FoundFraction(column, options.layer_window_um / profile->column_spacing_um,
                                              options.min_layer_confidence);
  if (found < options.min_layer_found_fraction) {
    verdict->refusals.push_back({RefusalCode::kLowLayerQuality,
                                 "ILM and RPE found with confidence >= " +
                                     std::to_string(options.min_layer_confidence) + " in " + std::to_string(found) +
                                     " of the columns within " + Um(options.layer_window_um) +
                                     " of the target; need >= " + std::to_string(options.min_layer_found_fraction)});
  }
  const auto depths = layers.DepthsAt(target_lateral);
  if (!depths) {
    verdict->refusals.push_back({RefusalCode::kLowLayerQuality, "ILM/RPE not found under the target"});
    return;
  }
  const double z = request.p_VT.z();
  if (z < depths->ilm_depth_um || z > depths->rpe_depth_um) {
    verdict->refusals.push_back(
        {RefusalCode::kTargetNotSubretinal, "target at optical depth " + Um(z) + " is not between the ILM (" +
                                                Um(depths->ilm_depth_um) + ") and the RPE (" +
                                                Um(depths->rpe_depth_um) + ")"});
    return;
  }
  const auto& refraction = correction.options();
  const double rpe_G = GeometricDepthFromOptical(depths->rpe_depth_um, depths->ilm_depth_um, refraction);
  const double above_rpe_um = rpe_G - planned.p_GT.z();
  if (above_rpe_um < options.rpe_margin_um) {
    verdict->refusals.push_back(
        {RefusalCode::kTooCloseToRpe, "target is " + Um(above_rpe_um) +
                                          " (geometric) above the RPE; the margin is " +
                                          Um(options.rpe_margin_um)});
  }
}

void CheckFreeSpace(const PlanningResult& planned, const RefractionCorrection& correction,
                    const PlanSafetyOptions& options, SafetyVerdict* verdict) {
  const double length = planned.t_A_G.norm();
  const int steps = std::max(1, static_cast<int>(std::ceil(length / options.free_space_sample_step_um)));
  for (int i = 0; i <= steps; ++i) {
    const Eigen::Vector3d p_G = planned.p_GN + (static_cast<double>(i) / steps) * planned.t_A_G;
    const auto ilm = correction.IlmDepthAt(p_G.head<2>());
    if (!ilm) continue;  // no tissue known there
    const double ilm_G = GeometricDepthFromOptical(*ilm, ilm, correction.options());
    const double clearance = ilm_G - p_G.z();
    if (clearance < options.free_space_clearance_um) {
      verdict->refusals.push_back({RefusalCode::kFreeSpaceCrossesTissue,
                                   "t_A passes " + Um(clearance) + " above the ILM at (" + Um(p_G.x()) +
                                       ", " + Um(p_G.y()) +
                                       "); the clearance must be >= " + Um(options.free_space_clearance_um)});
      return;
    }
  }
}

void CheckWorkspace(const PlanningResult& planned, const PlanSafetyOptions& options, SafetyVerdict* verdict) {
  double total_um = 0.0;
  for (const auto& segment : planned.plan.segments()) {
    const Eigen::Vector3d start = FromPoint3Um(segment.start_r_um());
    const Eigen::Vector3d end = FromPoint3Um(segment.end_r_um());
    total_um += (end - start).norm();
    for (const Eigen::Vector3d& p : {start, end}) {
      const bool inside = (p.array() >= options.workspace_min_R_um.array()).all() &&
                          (p.array() <= options.workspace_max_R_um.array()).all();
      if (!inside) {
        std::ostringstream out;
        out << "segment " << segment.sequence_number() << " reaches (" << p.x() << ", " << p.y() << ", "
            << p.z() << ") um in R, outside the workspace [" << options.workspace_min_R_um.transpose()
            << "] .. [" << options.workspace_max_R_um.transpose() << "] um";
        verdict->refusals.push_back({RefusalCode::kOutsideWorkspace, out.str()});
        return;
      }
    }
  }
  if (total_um > options.max_plan_length_um) {
    verdict->refusals.push_back({RefusalCode::kTooLong, "path length " + Um(total_um) + " exceeds " +
                                                            Um(options.max_plan_length_um)});
  }
}

}  // namespace

void PlanSafetyOptions::Validate() const {
  auto check = [](const char* name, double value, double low, double high, bool low_open) {
    options_internal::CheckOptionRange("PlanSafetyOptions::Validate", name, value, low, high, low_open);
  };
  check("rpe_margin_um", rpe_margin_um, 0.0, 1000.0, false);
  check("free_space_clearance_um", free_space_clearance_um, 0.0, 1000.0, false);
  check("free_space_sample_step_um", free_space_sample_step_um, 0.0, 100.0, true);
  check("min_pose_quality", min_pose_quality, 0.0, 1.0, false);
  check("max_tip_uncertainty_um", max_tip_uncertainty_um, 0.0, 1e4, false);
  check("min_layer_found_fraction", min_layer_found_fraction, 0.0, 1.0, false);
  check("min_layer_confidence", min_layer_confidence, 0.0, 1.0, false);
  check("layer_window_um", layer_window_um, 0.0, 1e4, true);
  check("max_plan_length_um", max_plan_length_um, 0.0, 1e5, true);
  if (!workspace_min_R_um.allFinite() || !workspace_max_R_um.allFinite() ||
      !(workspace_min_R_um.array() < workspace_max_R_um.array()).all()) {
    std::ostringstream out;
    out << "PlanSafetyOptions::Validate: workspace [" << workspace_min_R_um.transpose() << "] .. ["
        << workspace_max_R_um.transpose() << "] um; expected finite bounds with min < max on every axis";
    throw std::invalid_argument(out.str());
  }
}

const char* RefusalCodeName(RefusalCode code) {
  switch (code) {
    case RefusalCode::kLowPoseQuality:
      return "low-pose-quality";
    case RefusalCode::kLowLayerQuality:
      return "low-layer-quality";
    case RefusalCode::kTargetNotSubretinal:
      return "target-not-subretinal";
    case RefusalCode::kTooCloseToRpe:
      return "too-close-to-rpe";
    case RefusalCode::kFreeSpaceCrossesTissue:
      return "free-space-crosses-tissue";
    case RefusalCode::kOutsideWorkspace:
      return "outside-workspace";
    case RefusalCode::kTooLong:
      return "too-long";
    case RefusalCode::kUncertainTip:
      return "uncertain-tip";
    case RefusalCode::kPlanningFailed:
      return "planning-failed";
  }
  return "unknown";
}

bool SafetyVerdict::Has(RefusalCode code) const {
  for (const auto& refusal : refusals) {
    if (refusal.code == code) return true;
  }
  return false;
}

std::string SafetyVerdict::Summary() const {
  if (accepted()) return "accepted";
  std::string text = "refused";
  for (std::size_t i = 0; i < refusals.size(); ++i) {
    text += (i == 0 ? ": " : "; ");
    text += RefusalCodeName(refusals[i].code);
    text += ": " + refusals[i].message;
  }
  return text;
}

SafetyVerdict CheckPlanSafety(const PlanningRequest& request, const PlanningResult& planned,
                              const PlannerOptions& planner_options, const PlanSafetyOptions& options) {
  options.Validate();
  planner_options.Validate();
  SafetyVerdict verdict;
  if (!planned.ok()) {
    verdict.refusals.push_back(
        {RefusalCode::kPlanningFailed, std::string(PlanningCodeName(planned.code)) + ": " + planned.message});
    return verdict;
  }
  if (!(request.needle.quality >= options.min_pose_quality)) {
    verdict.refusals.push_back(
        {RefusalCode::kLowPoseQuality, "needle pose quality " + std::to_string(request.needle.quality) +
                                           " is below " + std::to_string(options.min_pose_quality)});
  }
  const Eigen::Matrix3d& covariance = request.needle.tip_covariance_um2;
  if (!covariance.isZero()) {
    // The 95 % ellipsoid's largest semi-axis.
    const double lambda_max =
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(covariance).eigenvalues().maxCoeff();
    const double semi_axis_um = std::sqrt(kChiSquare95ThreeDof * std::max(lambda_max, 0.0));
    if (!covariance.allFinite() || !(semi_axis_um <= options.max_tip_uncertainty_um)) {
      verdict.refusals.push_back(
          {RefusalCode::kUncertainTip, "the tip's 95 % uncertainty reaches " + Um(semi_axis_um) +
                                           "; at most " + Um(options.max_tip_uncertainty_um) + " accepted"});
    }
  }
  static const LayerMap kNoLayers;
  const RefractionCorrection correction(request.layers ? *request.layers : kNoLayers,
                                        planner_options.refraction);
  if (options.require_subretinal_target) CheckLayers(request, planned, correction, options, &verdict);
  if (planned.t_A_G.norm() > 0.0) CheckFreeSpace(planned, correction, options, &verdict);
  CheckWorkspace(planned, options, &verdict);
  return verdict;
}

}  // namespace ioct::host
