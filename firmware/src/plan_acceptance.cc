#include "ioct/firmware/plan_acceptance.h"

#include <sstream>
#include <stdexcept>

#include "ioct/proto/check.h"
#include "ioct/proto/motion_validation.h"

namespace ioct::firmware {
namespace {

static_assert(kMaxSegments == static_cast<std::size_t>(ioct::proto::kMaxSegmentsPerPlan),
              "the cyclic path's plan capacity must equal the protocol's maximum");

std::string Num(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

PlanVerdict Reject(ioct::v1::RejectCode code, std::string message) { return {code, std::move(message)}; }

const char* kAxisNames[3] = {"x", "y", "z"};

}  // namespace

ioct::v1::Phase ToProtoPhase(Phase phase) {
  switch (phase) {
    case Phase::kFreeSpace:
      return ioct::v1::PHASE_FREE_SPACE;
    case Phase::kApproach:
      return ioct::v1::PHASE_APPROACH;
    case Phase::kInsertion:
      return ioct::v1::PHASE_INSERTION;
    case Phase::kRetract:
      return ioct::v1::PHASE_RETRACT;
    case Phase::kHold:
      return ioct::v1::PHASE_HOLD;
  }
  return ioct::v1::PHASE_UNSPECIFIED;
}

Phase FromProtoPhase(ioct::v1::Phase phase) {
  switch (phase) {
    case ioct::v1::PHASE_FREE_SPACE:
      return Phase::kFreeSpace;
    case ioct::v1::PHASE_APPROACH:
      return Phase::kApproach;
    case ioct::v1::PHASE_INSERTION:
      return Phase::kInsertion;
    case ioct::v1::PHASE_RETRACT:
      return Phase::kRetract;
    case ioct::v1::PHASE_HOLD:
      return Phase::kHold;
    default:
      break;
  }
  IOCT_CHECK(false, "phase " + std::to_string(static_cast<int>(phase)) + " passed validation");
}

Segment ToSegment(const ioct::v1::TrajectorySegment& s) {
  Segment segment;
  segment.sequence_number = s.sequence_number();
  segment.phase = FromProtoPhase(s.phase());
  segment.start_R_um = Vec3(s.start_r_um().x_um(), s.start_r_um().y_um(), s.start_r_um().z_um());
  segment.end_R_um = Vec3(s.end_r_um().x_um(), s.end_r_um().y_um(), s.end_r_um().z_um());
  if (segment.phase == Phase::kHold) {
    segment.end_R_um = segment.start_R_um;  // validation allows a tiny difference; HOLD does not move
    segment.hold_duration = std::chrono::milliseconds(s.hold_duration_ms());
    return segment;
  }
  segment.max_speed_um_per_s = s.max_speed_um_per_s();
  segment.max_accel_um_per_s2 = s.max_accel_um_per_s2();
  segment.contact_arc_length_um = s.contact_arc_length_um() >= 0.0 ? s.contact_arc_length_um() : -1.0;
  segment.contact_speed_um_per_s = segment.expects_contact() ? s.contact_speed_um_per_s() : 0.0;
  if (segment.expects_contact()) {
    segment.contact_arc_length_um = std::min(segment.contact_arc_length_um, segment.length_um());
  }
  return segment;
}

PlanAcceptor::PlanAcceptor(const ControllerConfig& config, ioct::proto::ApprovalKey key, std::uint64_t nonce)
    : config_(config), key_(std::move(key)), nonce_(nonce) {
  if (nonce == 0) throw std::invalid_argument("PlanAcceptor: nonce 0 (the value of a plan that carries none)");
}

PlanVerdict PlanAcceptor::CheckLimits(const Segment& s) const {
  const std::string where =
      "segment " + std::to_string(s.sequence_number) + " (" + PhaseName(s.phase) + "): ";
  const Vec3* points[2] = {&s.start_R_um, &s.end_R_um};
  const char* point_names[2] = {"start_R_um", "end_R_um"};
  for (int which = 0; which < 2; ++which) {
    const Vec3& p = *points[which];
    for (int a = 0; a < 3; ++a) {
      if (p[a] < config_.workspace_min_R_um[a] || p[a] > config_.workspace_max_R_um[a]) {
        return Reject(ioct::v1::REJECT_CODE_OUT_OF_LIMITS,
                      where + point_names[which] + "." + kAxisNames[a] + " = " + Num(p[a]) +
                          " um lies outside the workspace [" + Num(config_.workspace_min_R_um[a]) + ", " +
                          Num(config_.workspace_max_R_um[a]) + "] um");
      }
    }
    double q_um[kMaxJoints];
    config_.TipToJoints(p, q_um);
    for (std::size_t i = 0; i < config_.joints.size(); ++i) {
      const JointConfig& joint = config_.joints[i];
      if (q_um[i] < joint.min_position_um || q_um[i] > joint.max_position_um) {
        return Reject(ioct::v1::REJECT_CODE_OUT_OF_LIMITS,
                      where + point_names[which] + " needs joint " + joint.name + " (node " +
                          std::to_string(joint.node_id) + ") at " + Num(q_um[i]) +
                          " um, outside its limits [" + Num(joint.min_position_um) + ", " +
                          Num(joint.max_position_um) + "] um");
      }
    }
  }
  if (s.phase == Phase::kHold) return {};
  const PhaseLimits& limits = config_.Limits(s.phase);
  if (s.max_speed_um_per_s > limits.max_speed_um_per_s) {
    return Reject(ioct::v1::REJECT_CODE_OUT_OF_LIMITS,
                  where + "max_speed_um_per_s = " + Num(s.max_speed_um_per_s) + " exceeds the " +
                      PhaseName(s.phase) + " limit of " + Num(limits.max_speed_um_per_s) + " um/s");
  }
  if (s.max_accel_um_per_s2 > limits.max_accel_um_per_s2) {
    return Reject(ioct::v1::REJECT_CODE_OUT_OF_LIMITS,
                  where + "max_accel_um_per_s2 = " + Num(s.max_accel_um_per_s2) + " exceeds the " +
                      PhaseName(s.phase) + " limit of " + Num(limits.max_accel_um_per_s2) + " um/s^2");
  }
  if (s.expects_contact() && s.contact_speed_um_per_s > config_.max_contact_speed_um_per_s) {
    return Reject(ioct::v1::REJECT_CODE_OUT_OF_LIMITS,
                  where + "contact_speed_um_per_s = " + Num(s.contact_speed_um_per_s) +
                      " exceeds max_contact_speed_um_per_s = " + Num(config_.max_contact_speed_um_per_s));
  }
  return {};
}

PlanVerdict PlanAcceptor::Accept(const ioct::v1::Plan& plan, TimePoint now, PlanSegments* out) {
  const std::string id = "plan " + std::to_string(plan.plan_id()) + ": ";
  if (plan.approval_token().empty()) {
    return Reject(ioct::v1::REJECT_CODE_NOT_APPROVED,
                  id + "carries no approval token; the surgeon must approve it");
  }
  if (const ioct::proto::LinkStatus valid = ioct::proto::ValidatePlan(plan); !valid.ok()) {
    return Reject(ioct::v1::REJECT_CODE_INVALID_MESSAGE, id + valid.message());
  }
  if (const ioct::proto::LinkStatus approved = ioct::proto::VerifyApprovalToken(plan, key_); !approved.ok()) {
    return Reject(ioct::v1::REJECT_CODE_NOT_APPROVED, approved.message());
  }
  const std::int64_t now_ns =
      std::chrono::duration_cast<std::chrono::nanoseconds>(now.time_since_epoch()).count();
  if (const ioct::proto::LinkStatus scoped = ioct::proto::CheckApprovalScope(
          plan, nonce_, now_ns, config_.max_approval_validity, "max_approval_validity_ms");
      !scoped.ok()) {
    // Another start's nonce is a replay; an expired or overlong approval is no approval.
    return Reject(scoped.code() == ioct::proto::LinkCode::kProtocol ? ioct::v1::REJECT_CODE_REPLAY
                                                                    : ioct::v1::REJECT_CODE_NOT_APPROVED,
                  scoped.message());
  }
  if (used_plan_ids_.contains(plan.plan_id())) {
    return Reject(ioct::v1::REJECT_CODE_REPLAY,
                  id + "this plan id was accepted before; a plan runs at most once");
  }
  if (used_tokens_.contains(plan.approval_token())) {
    return Reject(ioct::v1::REJECT_CODE_REPLAY, id + "this approval token was used before");
  }
  PlanSegments segments;
  segments.plan_id = plan.plan_id();
  segments.segment_count = static_cast<std::size_t>(plan.segments_size());
  for (int i = 0; i < plan.segments_size(); ++i) {
    segments.segments[i] = ToSegment(plan.segments(i));
    PlanVerdict verdict = CheckLimits(segments.segments[i]);
    if (!verdict.accepted()) {
      verdict.message = id + verdict.message;
      return verdict;
    }
  }
  used_plan_ids_.insert(plan.plan_id());
  used_tokens_.insert(plan.approval_token());
  *out = segments;
  return {};
}

}  // namespace ioct::firmware
