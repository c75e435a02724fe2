#include "ioct/host/service/approval.h"

#include <stdexcept>

namespace ioct::host::service {

Approver::Approver(const ioct::proto::ApprovalKey& key, std::chrono::nanoseconds validity)
    : key_(key), validity_(validity) {
  if (validity <= std::chrono::nanoseconds::zero() || validity > std::chrono::seconds(60)) {
    throw std::invalid_argument("Approver: validity = " + std::to_string(validity.count()) +
                                " ns; expected (0, 60 s]");
  }
}

ApprovalResult Approver::Seek(OperatorLink& operator_link, RobotLink& robot, PlanStage stage,
                              const ioct::host::SafetyVerdict& verdict, ioct::v1::Plan* plan,
                              const PlanBasis* basis) {
  ApprovalResult result;
  const std::uint64_t id = plan->plan_id();
  const std::string name = std::string("plan ") + std::to_string(id) + " (" + PlanStageName(stage) + ")";
  plan->clear_approval_token();
  if (id == 0) {
    result.reason = "approval refused: plan id 0; expected a new id > 0";
    return result;
  }
  if (signed_.contains(id)) {
    result.reason = "approval refused: " + name + " was approved before; ids are never reused";
    return result;
  }
  if (plan->segments_size() == 0) {
    result.reason = "approval refused: " + name + " has no segments";
    return result;
  }
  if (!verdict.accepted()) {
    result.reason = "approval refused: " + name + " was refused by the safety checks: " + verdict.Summary();
    return result;
  }
  const OperatorDecision decision = operator_link.Decide(PlanPreview{*plan, verdict, stage, basis});
  switch (decision.kind) {
    case OperatorDecision::Kind::kAbort:
      result.kind = ApprovalResult::Kind::kAborted;
      result.reason = decision.reason;
      return result;
    case OperatorDecision::Kind::kReject:
      result.reason = decision.reason.empty() ? "operator rejected " + name : decision.reason;
      return result;
    case OperatorDecision::Kind::kApprove:
      break;
  }
  if (decision.plan_id != id) {
    result.reason =
        "approval refused: the operator approved plan " + std::to_string(decision.plan_id) + ", not " + name;
    return result;
  }
  ioct::proto::SignPlan(plan, robot.ApprovalScopeFor(validity_), key_);
  signed_.insert(id);
  result.kind = ApprovalResult::Kind::kApproved;
  return result;
}

}  // namespace ioct::host::service
