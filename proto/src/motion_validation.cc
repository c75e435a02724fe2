#include "ioct/proto/motion_validation.h"

#include <cmath>
#include <string>

#include "ioct/proto/protocol_version.h"
#include "ioct/v1/motion.pb.h"

namespace ioct::proto {
namespace {

LinkStatus Invalid(const std::string& message) { return {LinkCode::kInvalid, message}; }

bool Finite(const ioct::v1::Point3Um& p) {
  return std::isfinite(p.x_um()) && std::isfinite(p.y_um()) && std::isfinite(p.z_um());
}

double Distance(const ioct::v1::Point3Um& a, const ioct::v1::Point3Um& b) {
  return std::hypot(a.x_um() - b.x_um(), a.y_um() - b.y_um(), a.z_um() - b.z_um());
}

std::string Num(double value) { return std::to_string(value); }

}  // namespace

LinkStatus ValidateHello(const ioct::v1::Hello& hello, ioct::v1::Role expected_role) {
  if (hello.protocol_version() != kProtocolVersion) {
    return {LinkCode::kVersion, "peer speaks protocol version " + std::to_string(hello.protocol_version()) +
                                    "; this build speaks only version " + std::to_string(kProtocolVersion)};
  }
  if (hello.role() != expected_role) {
    return {LinkCode::kProtocol, "peer announced role " + ioct::v1::Role_Name(hello.role()) +
                                     "; this endpoint accepts only " + ioct::v1::Role_Name(expected_role)};
  }
  return LinkStatus::Ok();
}

LinkStatus ValidateSegment(const ioct::v1::TrajectorySegment& s) {
  const std::string where = "segment " + std::to_string(s.sequence_number()) + ": ";
  const int phase = static_cast<int>(s.phase());
  if (phase == ioct::v1::PHASE_UNSPECIFIED || !ioct::v1::Phase_IsValid(phase)) {
    return Invalid(where + "phase " + std::to_string(phase) +
                   " is not one of FREE_SPACE, APPROACH, INSERTION, RETRACT, HOLD");
  }
  if (!s.has_start_r_um() || !s.has_end_r_um())
    return Invalid(where + "start_R_um and end_R_um are required");
  if (!Finite(s.start_r_um()) || !Finite(s.end_r_um())) {
    return Invalid(where + "start_R_um / end_R_um must be finite");
  }
  const double length_um = Distance(s.start_r_um(), s.end_r_um());
  if (s.phase() == ioct::v1::PHASE_HOLD) {
    if (length_um > kSegmentContinuityToleranceUm) {
      return Invalid(where + "HOLD must not move; start and end differ by " + Num(length_um) + " um");
    }
    if (s.hold_duration_ms() == 0 || s.hold_duration_ms() > 600000) {
      return Invalid(where + "hold_duration_ms = " + std::to_string(s.hold_duration_ms()) +
                     "; expected 1..600000");
    }
    return LinkStatus::Ok();
  }
  if (!std::isfinite(s.max_speed_um_per_s()) || s.max_speed_um_per_s() <= 0.0) {
    return Invalid(where + "max_speed_um_per_s = " + Num(s.max_speed_um_per_s()) +
                   "; expected a finite value > 0");
  }
  if (!std::isfinite(s.max_accel_um_per_s2()) || s.max_accel_um_per_s2() <= 0.0) {
    return Invalid(where + "max_accel_um_per_s2 = " + Num(s.max_accel_um_per_s2()) +
                   "; expected a finite value > 0");
  }
  if (!std::isfinite(s.contact_arc_length_um())) {
    return Invalid(where + "contact_arc_length_um must be finite (negative for no contact)");
  }
  if (s.contact_arc_length_um() >= 0.0) {
    if (s.phase() != ioct::v1::PHASE_APPROACH && s.phase() != ioct::v1::PHASE_INSERTION) {
      return Invalid(where + "only APPROACH and INSERTION segments may expect tissue contact");
    }
    if (s.contact_arc_length_um() > length_um + kSegmentContinuityToleranceUm) {
      return Invalid(where + "contact_arc_length_um = " + Num(s.contact_arc_length_um()) +
                     " lies beyond the segment's length of " + Num(length_um) + " um");
    }
    if (!std::isfinite(s.contact_speed_um_per_s()) || s.contact_speed_um_per_s() <= 0.0 ||
        s.contact_speed_um_per_s() > s.max_speed_um_per_s()) {
      return Invalid(where + "contact_speed_um_per_s = " + Num(s.contact_speed_um_per_s()) +
                     "; expected 0 < contact speed <= max_speed_um_per_s (" + Num(s.max_speed_um_per_s()) +
                     ")");
    }
  }
  return LinkStatus::Ok();
}

LinkStatus ValidatePlan(const ioct::v1::Plan& plan) {
  if (plan.plan_id() == 0) return Invalid("plan_id 0 is reserved; expected a non-zero id");
  if (plan.approval_token().empty()) {
    return {LinkCode::kInvalid, "plan " + std::to_string(plan.plan_id()) + " carries no approval token"};
  }
  const int count = plan.segments_size();
  if (count < 1 || count > kMaxSegmentsPerPlan) {
    return Invalid("plan " + std::to_string(plan.plan_id()) + " has " + std::to_string(count) +
                   " segments; expected 1.." + std::to_string(kMaxSegmentsPerPlan));
  }
  std::uint32_t previous_sequence = 0;
  for (int n = 0; n < count; ++n) {
    const ioct::v1::TrajectorySegment& segment = plan.segments(n);
    if (LinkStatus status = ValidateSegment(segment); !status.ok()) return status;
    if (segment.sequence_number() <= previous_sequence) {
      return Invalid("segment sequence numbers must strictly increase from 1; got " +
                     std::to_string(segment.sequence_number()) + " after " +
                     std::to_string(previous_sequence));
    }
    previous_sequence = segment.sequence_number();
    if (n > 0) {
      const double gap_um = Distance(plan.segments(n - 1).end_r_um(), segment.start_r_um());
      if (gap_um > kSegmentContinuityToleranceUm) {
        return Invalid("segment " + std::to_string(segment.sequence_number()) + " starts " + Num(gap_um) +
                       " um away from where the previous segment ends; segments must be contiguous");
      }
    }
  }
  if (plan.has_target_r_um() && !Finite(plan.target_r_um())) return Invalid("target_R_um must be finite");
  return LinkStatus::Ok();
}

LinkStatus HeartbeatSequence::Accept(const ioct::v1::Heartbeat& heartbeat) {
  if (seen_any_ && heartbeat.counter() <= last_counter_) {
    return Invalid("heartbeat counter " + std::to_string(heartbeat.counter()) + " does not increase (last " +
                   std::to_string(last_counter_) + ")");
  }
  seen_any_ = true;
  last_counter_ = heartbeat.counter();
  return LinkStatus::Ok();
}

namespace {

LinkStatus ValidateReason(const std::string& reason, const char* command) {
  if (reason.size() > 1024) return Invalid(std::string(command) + " reason longer than 1024 bytes");
  return LinkStatus::Ok();
}

}  // namespace

LinkStatus ValidateHostToController(const ioct::v1::HostToController& message,
                                    HeartbeatSequence* heartbeats) {
  switch (message.body_case()) {
    case ioct::v1::HostToController::kHello:
      return ValidateHello(message.hello(), ioct::v1::ROLE_HOST);
    case ioct::v1::HostToController::kPlan:
      return ValidatePlan(message.plan());
    case ioct::v1::HostToController::kHeartbeat:
      return heartbeats->Accept(message.heartbeat());
    case ioct::v1::HostToController::kAbort:
      return ValidateReason(message.abort().reason(), "abort");
    case ioct::v1::HostToController::kFaultReset:
      return ValidateReason(message.fault_reset().reason(), "fault reset");  // signature: fault_reset.h
    case ioct::v1::HostToController::BODY_NOT_SET:
      break;
  }
  return Invalid("message has no body (expected hello, plan, heartbeat, abort or fault_reset)");
}

}  // namespace ioct::proto
