#pragma once
/// @file Safety checks of a planned trajectory before it is shown for approval (issue 7). A plan is
/// refused, with every reason that applies, when: the needle pose or the layers are of low quality, the
/// tip's uncertainty ellipsoid is larger than allowed, the
/// target is not between the ILM and the RPE (tissue scenes), the target is closer to the RPE than the
/// margin, the lateral move t_A would touch tissue, or any plan point leaves the robot workspace.
///
/// Frames and units: V = volume frame, optical depth; G = geometric depth (refraction.h); R = robot
/// base. Margins and clearances are geometric um; the workspace is an axis-aligned box in R, um.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "ioct/host/trajectory_planner.h"

namespace ioct::host {

/// What the checks require. Aggregate with defaults; Validate() throws std::invalid_argument naming the
/// field and the accepted range.
struct PlanSafetyOptions {
  bool require_subretinal_target = true;   ///< tissue scenes: target between ILM and RPE; air: false
  double rpe_margin_um = 10.0;             ///< min geometric distance of the target above the RPE, [0, 1000]
  double free_space_clearance_um = 20.0;   ///< t_A must stay this far above the ILM (geometric), [0, 1000]
  double free_space_sample_step_um = 5.0;  ///< sampling of t_A for the clearance check, (0, 100]
  double min_pose_quality = 0.5;           ///< needle estimate quality, [0, 1]
  /// Largest semi-axis of the tip's 95 % uncertainty ellipsoid (from NeedleObservation::
  /// tip_covariance_um2) that a plan may start from, um; [0, 1e4] (0 = any uncertainty refused).
  double max_tip_uncertainty_um = 60.0;
  /// Of the target profile's columns near the target, the share that must have ILM and RPE with at least
  /// min_layer_confidence each (seen, or interpolated across a short shadow), [0, 1].
  double min_layer_found_fraction = 0.8;
  double min_layer_confidence = 0.2;      ///< [0, 1] (layer_surfaces.h: interpolated samples carry <= 0.6)
  double layer_window_um = 100.0;         ///< half width of that neighbourhood (lateral um), (0, 1e4]
  double max_plan_length_um = 5000.0;     ///< total path length, (0, 1e5]
  Eigen::Vector3d workspace_min_R_um = Eigen::Vector3d::Constant(-10000.0);  ///< per axis < max
  Eigen::Vector3d workspace_max_R_um = Eigen::Vector3d::Constant(10000.0);
  void Validate() const;
};

/// Why a plan was refused.
enum class RefusalCode {
  kLowPoseQuality,
  kUncertainTip,
  kLowLayerQuality,
  kTargetNotSubretinal,
  kTooCloseToRpe,
  kFreeSpaceCrossesTissue,
  kOutsideWorkspace,
  kTooLong,
  kPlanningFailed,
};

/// Stable text of a RefusalCode, e.g. "too-close-to-rpe".
const char* RefusalCodeName(RefusalCode code);

/// One reason for refusing.
struct Refusal {
  RefusalCode code;
  std::string message;  ///< with the measured value and the accepted range
};

/// The verdict on a plan: accepted when there are no refusals.
struct [[nodiscard]] SafetyVerdict {
  std::vector<Refusal> refusals;
  bool accepted() const { return refusals.empty(); }
  bool Has(RefusalCode code) const;
  /// "accepted" or "refused: code: message; code: message".
  std::string Summary() const;
};

/// Checks `planned` (from PlanTrajectory or PlanCorrection for `request`); a corrective step has no t_A,
/// so its clearance check is void. A failed plan yields the single refusal kPlanningFailed.
/// Thread-safe (no shared state). Throws std::invalid_argument only for invalid `options`.
SafetyVerdict CheckPlanSafety(const PlanningRequest& request, const PlanningResult& planned,
                              const PlannerOptions& planner_options, const PlanSafetyOptions& options);

}  // namespace ioct::host
