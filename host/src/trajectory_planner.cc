#include "ioct/host/trajectory_planner.h"

#include "option_range.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace ioct::host {

namespace {

// Segments shorter than this are left out of a plan (the controller needs no zero-length moves).
constexpr double kMinSegmentLengthUm = 0.05;

std::string Format(const Eigen::Vector3d& p) {
  std::ostringstream out;
  out << "(" << p.x() << ", " << p.y() << ", " << p.z() << ") um";
  return out.str();
}

PlanningResult Fail(PlanningCode code, std::string message) {
  PlanningResult result;
  result.code = code;
  result.message = std::move(message);
  return result;
}

// Whether point p_G lies at or below the ILM (geometric comparison); false where the ILM is unknown.
bool BelowIlm(const RefractionCorrection& correction, const Eigen::Vector3d& p_G) {
  const auto ilm = correction.IlmDepthAt(p_G.head<2>());
  if (!ilm) return false;
  return p_G.z() >= GeometricDepthFromOptical(*ilm, ilm, correction.options());
}

// Arc length from `from` towards `to` (straight) where the path first reaches the ILM; < 0 when never.
double FindContact(const RefractionCorrection& correction, const Eigen::Vector3d& from_G,
                   const Eigen::Vector3d& to_G, double step_um) {
  const double length = (to_G - from_G).norm();
  if (length <= 0.0) return BelowIlm(correction, from_G) ? 0.0 : -1.0;
  const Eigen::Vector3d unit = (to_G - from_G) / length;
  if (BelowIlm(correction, from_G)) return 0.0;
  double previous = 0.0;
  for (double s = step_um;; s += step_um) {
    const double clamped = std::min(s, length);
    if (BelowIlm(correction, from_G + clamped * unit)) {
      double low = previous;
      double high = clamped;
      for (int i = 0; i < 40 && high - low > 1e-4; ++i) {
        const double mid = 0.5 * (low + high);
        (BelowIlm(correction, from_G + mid * unit) ? high : low) = mid;
      }
      return high;
    }
    if (clamped >= length) return -1.0;
    previous = clamped;
  }
}

void AddSegment(ioct::v1::Plan* plan, ioct::v1::Phase phase, const Eigen::Affine3d& T_RG,
                const Eigen::Vector3d& start_G, const Eigen::Vector3d& end_G, double max_speed,
                double max_accel, double contact_arc_length_um, double contact_speed) {
  if ((end_G - start_G).norm() < kMinSegmentLengthUm) return;
  auto* segment = plan->add_segments();
  segment->set_sequence_number(static_cast<std::uint32_t>(plan->segments_size()));
  segment->set_phase(phase);
  const Eigen::Vector3d start_R = T_RG * start_G;
  const Eigen::Vector3d end_R = T_RG * end_G;
  *segment->mutable_start_r_um() = ToPoint3Um(start_R);
  *segment->mutable_end_r_um() = ToPoint3Um(end_R);
  segment->set_max_speed_um_per_s(max_speed);
  segment->set_max_accel_um_per_s2(max_accel);
  // The contact arc length travels in R: scale it with the map's stretch along this segment.
  const double stretch = (end_R - start_R).norm() / (end_G - start_G).norm();
  segment->set_contact_arc_length_um(contact_arc_length_um < 0.0 ? -1.0 : contact_arc_length_um * stretch);
  segment->set_contact_speed_um_per_s(contact_arc_length_um < 0.0 ? max_speed : contact_speed);
}

// Common checks; fills p_GN, p_GT, direction_G. Returns a failure or kOk.
PlanningResult Prepare(const PlanningRequest& request, const RefractionCorrection& correction) {
  if (request.plan_id == 0) return Fail(PlanningCode::kInvalidRequest, "plan_id 0 is reserved; expected > 0");
  const auto& needle = request.needle;
  if (!needle.p_VN.allFinite() || !needle.direction_V.allFinite() || !request.p_VT.allFinite() ||
      !request.T_RG.matrix().allFinite()) {
    return Fail(PlanningCode::kInvalidRequest, "non-finite tip, needle direction, target or registration");
  }
  if (std::abs(needle.direction_V.norm() - 1.0) > 1e-6) {
    return Fail(PlanningCode::kInvalidRequest, "needle direction has norm " +
                                                   std::to_string(needle.direction_V.norm()) +
                                                   "; expected a unit vector");
  }
  PlanningResult result;
  result.code = PlanningCode::kOk;
  result.p_GN = correction.GeometricFromOptical(needle.p_VN);
  result.p_GT = correction.GeometricFromOptical(request.p_VT);
  result.direction_G = correction.GeometricDirection(needle.p_VN, needle.direction_V);
  return result;
}

}  // namespace

void PlannerOptions::Validate() const {
  refraction.Validate();
  auto check = [](const char* name, double value, double low, double high, bool low_open) {
    options_internal::CheckOptionRange("PlannerOptions::Validate", name, value, low, high, low_open);
  };
  check("free_space_speed_um_per_s", free_space_speed_um_per_s, 0.0, 1e5, true);
  check("approach_speed_um_per_s", approach_speed_um_per_s, 0.0, 1e5, true);
  check("insertion_speed_um_per_s", insertion_speed_um_per_s, 0.0, approach_speed_um_per_s, true);
  check("max_accel_um_per_s2", max_accel_um_per_s2, 0.0, 1e7, true);
  check("contact_margin_um", contact_margin_um, 0.0, 1e4, false);
  check("contact_search_step_um", contact_search_step_um, 0.0, 100.0, true);
  check("min_needle_descent_rad", min_needle_descent_rad, 0.0, 1.5, false);
}

const char* PlanningCodeName(PlanningCode code) {
  switch (code) {
    case PlanningCode::kOk:
      return "ok";
    case PlanningCode::kInvalidRequest:
      return "invalid-request";
    case PlanningCode::kNeedleHorizontal:
      return "needle-horizontal";
    case PlanningCode::kTargetNotAhead:
      return "target-not-ahead";
  }
  return "unknown";
}

ioct::v1::Point3Um ToPoint3Um(const Eigen::Vector3d& p_um) {
  ioct::v1::Point3Um point;
  point.set_x_um(p_um.x());
  point.set_y_um(p_um.y());
  point.set_z_um(p_um.z());
  return point;
}

Eigen::Vector3d FromPoint3Um(const ioct::v1::Point3Um& p) { return {p.x_um(), p.y_um(), p.z_um()}; }

PlanningResult PlanTrajectory(const PlanningRequest& request, const PlannerOptions& options) {
  options.Validate();
  static const LayerMap kNoLayers;
  const RefractionCorrection correction(request.layers ? *request.layers : kNoLayers, options.refraction);
  PlanningResult result = Prepare(request, correction);
  if (!result.ok()) return result;
  const Eigen::Vector3d& d = result.direction_G;
  // The needle must point into the eye (+z in G) steeply enough for J to be well defined.
  const double descent_rad = std::asin(std::clamp(d.z(), -1.0, 1.0));
  if (descent_rad < options.min_needle_descent_rad) {
    return Fail(PlanningCode::kNeedleHorizontal, "needle points " + std::to_string(descent_rad) +
                                                     " rad below horizontal; planning needs >= " +
                                                     std::to_string(options.min_needle_descent_rad) + " rad");
  }
  // J = T + lambda d with J.z = N.z; t_B = -lambda d must point along the needle (lambda < 0).
  const double lambda = (result.p_GN.z() - result.p_GT.z()) / d.z();
  if (lambda >= 0.0) {
    return Fail(PlanningCode::kTargetNotAhead, "target " + Format(result.p_GT) +
                                                   " (geometric) is not deeper than the tip " +
                                                   Format(result.p_GN) + ": t_B would retract the needle");
  }
  result.p_GJ = result.p_GT + lambda * d;
  result.p_GJ.z() = result.p_GN.z();  // exact horizontal plane, no rounding drift
  result.p_VJ = correction.OpticalFromGeometric(result.p_GJ);
  result.t_A_G = result.p_GJ - result.p_GN;
  result.t_B_G = result.p_GT - result.p_GJ;
  result.contact_arc_length_um =
      FindContact(correction, result.p_GJ, result.p_GT, options.contact_search_step_um);

  auto& plan = result.plan;
  plan.set_plan_id(request.plan_id);
  *plan.mutable_target_r_um() = ToPoint3Um(request.T_RG * result.p_GT);
  const double accel = options.max_accel_um_per_s2;
  AddSegment(&plan, ioct::v1::PHASE_FREE_SPACE, request.T_RG, result.p_GN, result.p_GJ,
             options.free_space_speed_um_per_s, accel, -1.0, 0.0);
  const double contact = result.contact_arc_length_um;
  if (contact < 0.0) {
    AddSegment(&plan, ioct::v1::PHASE_APPROACH, request.T_RG, result.p_GJ, result.p_GT,
               options.approach_speed_um_per_s, accel, -1.0, 0.0);
  } else {
    const Eigen::Vector3d unit_B = result.t_B_G.normalized();
    const double approach_length = std::max(0.0, contact - options.contact_margin_um);
    const Eigen::Vector3d p_GP = result.p_GJ + approach_length * unit_B;
    if (approach_length >= kMinSegmentLengthUm) {
      AddSegment(&plan, ioct::v1::PHASE_APPROACH, request.T_RG, result.p_GJ, p_GP,
                 options.approach_speed_um_per_s, accel, -1.0, 0.0);
    }
    const Eigen::Vector3d start = approach_length >= kMinSegmentLengthUm ? p_GP : result.p_GJ;
    AddSegment(&plan, ioct::v1::PHASE_INSERTION, request.T_RG, start, result.p_GT,
               options.approach_speed_um_per_s, accel, contact - (start - result.p_GJ).norm(),
               options.insertion_speed_um_per_s);
  }
  if (plan.segments_size() == 0) {
    return Fail(PlanningCode::kTargetNotAhead, "the tip is already at the target " + Format(result.p_GT));
  }
  return result;
}

PlanningResult PlanCorrection(const PlanningRequest& request, const PlannerOptions& options) {
  options.Validate();
  static const LayerMap kNoLayers;
  const RefractionCorrection correction(request.layers ? *request.layers : kNoLayers, options.refraction);
  PlanningResult result = Prepare(request, correction);
  if (!result.ok()) return result;
  result.p_GJ = result.p_GN;
  result.p_VJ = request.needle.p_VN;
  result.t_B_G = result.p_GT - result.p_GN;
  if (result.t_B_G.norm() < kMinSegmentLengthUm) {
    return Fail(PlanningCode::kTargetNotAhead, "the tip is already at the target " + Format(result.p_GT));
  }
  auto& plan = result.plan;
  plan.set_plan_id(request.plan_id);
  *plan.mutable_target_r_um() = ToPoint3Um(request.T_RG * result.p_GT);
  const double contact = FindContact(correction, result.p_GN, result.p_GT, options.contact_search_step_um);
  result.contact_arc_length_um = contact;
  if (contact >= 0.0) {
    AddSegment(&plan, ioct::v1::PHASE_INSERTION, request.T_RG, result.p_GN, result.p_GT,
               options.insertion_speed_um_per_s, options.max_accel_um_per_s2, contact,
               options.insertion_speed_um_per_s);
  } else {
    AddSegment(&plan, ioct::v1::PHASE_APPROACH, request.T_RG, result.p_GN, result.p_GT,
               options.approach_speed_um_per_s, options.max_accel_um_per_s2, -1.0, 0.0);
  }
  return result;
}

}  // namespace ioct::host
