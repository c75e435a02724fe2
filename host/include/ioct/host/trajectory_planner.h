#pragma once
/// @file Trajectory planning to a surgeon-picked target (DESIGN.md steps 7-8; Dehghani et al.,
/// "trajectory planning"). In the geometric volume frame G:
///   insertion line = the line through the target T parallel to the needle direction d;
///   J = its intersection with the horizontal plane through the tip N (normal k);
///   t_A = J - N (lateral, no vertical component, above the tissue), then t_B = T - J along the needle.
/// Depths are corrected for refraction first (refraction.h): the target's and the tip's optical depths
/// become geometric ones with the ILM under them, taken from the virtual B-scan through the target
/// along the needle direction. The expected tissue contact is where the insertion line crosses the ILM.
/// Segments: FREE_SPACE along t_A, then APPROACH along t_B up to contact_margin_um before the contact
/// and INSERTION from there (contact arc length and contact speed set), or APPROACH alone when the
/// insertion line meets no tissue. The plan is expressed in the robot frame through the registration.
///
/// Frames and units: V = volume frame, optical depth; G = same axes, geometric depth; R = robot base;
/// N = needle tip; all positions in um, speeds um/s, accelerations um/s^2.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <string>

#include "ioct/host/layer_profile.h"
#include "ioct/host/refraction.h"
#include "ioct/v1/motion.pb.h"

namespace ioct::host {

/// The needle as the pose estimate sees it (DESIGN.md step 5).
struct NeedleObservation {
  Eigen::Vector3d p_VN = Eigen::Vector3d::Zero();          ///< tip, V (optical depth), um
  Eigen::Vector3d direction_V = Eigen::Vector3d::UnitY();  ///< unit, along the shaft towards the tip, V
  double quality = 1.0;  ///< confidence of the estimate in [0, 1] (e.g. inlier fraction of the line fits)
  /// Covariance of p_VN in V, um^2 (NeedlePose::tip_covariance_um2); all zero = unknown (not checked).
  Eigen::Matrix3d tip_covariance_um2 = Eigen::Matrix3d::Zero();
};

/// Planner configuration. Aggregate with defaults; Validate() throws std::invalid_argument naming the
/// field and the accepted range.
struct PlannerOptions {
  RefractionOptions refraction;
  double free_space_speed_um_per_s = 1000.0;  ///< t_A, in (0, 1e5]
  double approach_speed_um_per_s = 300.0;     ///< t_B before contact, in (0, 1e5]
  double insertion_speed_um_per_s = 50.0;     ///< t_B at and after contact, in (0, approach speed]
  double max_accel_um_per_s2 = 5000.0;        ///< every segment, in (0, 1e7]
  double contact_margin_um = 50.0;            ///< APPROACH ends this arc length before contact, [0, 1e4]
  double contact_search_step_um = 1.0;        ///< sampling step of the ILM crossing search, (0, 100]
  double min_needle_descent_rad = 0.03;       ///< needle must point at least this far below horizontal
  void Validate() const;
};

/// Everything the planner needs for one plan.
struct PlanningRequest {
  std::uint64_t plan_id = 0;                           ///< > 0, unique per plan
  NeedleObservation needle;                            ///< current tip and direction
  Eigen::Vector3d p_VT = Eigen::Vector3d::Zero();      ///< target, V (optical depth), um
  const LayerMap* layers = nullptr;                    ///< ILM/RPE near the target; may be empty (air)
  Eigen::Affine3d T_RG = Eigen::Affine3d::Identity();  ///< registration: p_R = T_RG * p_G
};

/// Why planning failed (or kOk).
enum class PlanningCode { kOk, kInvalidRequest, kNeedleHorizontal, kTargetNotAhead };

/// Stable text of a PlanningCode, e.g. "needle-horizontal".
const char* PlanningCodeName(PlanningCode code);

/// A plan with the geometry it came from (for drawing, the safety checks and the logs).
struct [[nodiscard]] PlanningResult {
  PlanningCode code = PlanningCode::kInvalidRequest;
  std::string message;  ///< why not ok
  bool ok() const { return code == PlanningCode::kOk; }

  Eigen::Vector3d p_GN = Eigen::Vector3d::Zero();          ///< tip, geometric
  Eigen::Vector3d p_GJ = Eigen::Vector3d::Zero();          ///< J, geometric
  Eigen::Vector3d p_GT = Eigen::Vector3d::Zero();          ///< target, geometric
  Eigen::Vector3d p_VJ = Eigen::Vector3d::Zero();          ///< J, optical (to draw on the volume's images)
  Eigen::Vector3d direction_G = Eigen::Vector3d::UnitY();  ///< needle direction, geometric, unit
  Eigen::Vector3d t_A_G = Eigen::Vector3d::Zero();         ///< J - N
  Eigen::Vector3d t_B_G = Eigen::Vector3d::Zero();         ///< T - J
  double contact_arc_length_um = -1.0;  ///< from J along t_B to the ILM crossing; < 0: no contact
  ioct::v1::Plan plan;                  ///< in R, approval token still empty
};

/// Plans t_A then t_B per the paper. Never throws on bad geometry: returns a code and message (a
/// horizontal needle, a target behind or above the tip, non-finite input). Throws std::invalid_argument
/// only for invalid `options`. Thread-safe (no shared state).
PlanningResult PlanTrajectory(const PlanningRequest& request, const PlannerOptions& options);

/// Plans one corrective step after execution: a straight segment from the re-estimated tip to the
/// target: INSERTION at the insertion speed when the step meets the ILM (contact arc length from the
/// tip, 0 when the tip is already in tissue), APPROACH at the approach speed otherwise.
/// t_A is zero and J is the tip. Same error contract as PlanTrajectory.
PlanningResult PlanCorrection(const PlanningRequest& request, const PlannerOptions& options);

/// Converts an Eigen point (um) to the wire type.
ioct::v1::Point3Um ToPoint3Um(const Eigen::Vector3d& p_um);
/// Converts the wire type to an Eigen point (um).
Eigen::Vector3d FromPoint3Um(const ioct::v1::Point3Um& p);

}  // namespace ioct::host
