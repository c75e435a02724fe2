#pragma once
/// @file The approval component of the host service (issue 13): the only holder of the approval key.
/// It shows a plan to the operator (OperatorLink::Decide) and signs it (ioct::proto::SignPlan, bound to the
/// robot's current controller start and an expiry, RobotLink::ApprovalScopeFor) only when the operator's
/// answer approves that plan's id. The navigation session, the planner and the demo never hold the key:
/// approval is the surgeon's act, not the planning code's.
/// It refuses, without asking, a plan whose safety verdict is a refusal, a plan without segments, plan id
/// 0 and any id it signed before (the controller refuses replays; ids are never reused).
///
/// Frames and units: the plan's, R um (motion.proto).

#include <chrono>
#include <cstdint>
#include <set>
#include <string>

#include "ioct/host/plan_safety.h"
#include "ioct/host/service/devices.h"
#include "ioct/host/service/operator_link.h"
#include "ioct/proto/approval_token.h"
#include "ioct/v1/motion.pb.h"

namespace ioct::host::service {

/// Outcome of Approver::Seek.
struct [[nodiscard]] ApprovalResult {
  enum class Kind {
    kApproved,  ///< the plan is signed
    kRejected,  ///< the operator declined, or the approver refused the plan (reason says which)
    kAborted,   ///< the operator aborted (reason)
  };
  Kind kind = Kind::kRejected;
  std::string reason;
  bool approved() const { return kind == Kind::kApproved; }
};

/// Not thread-safe: one session drives it.
class Approver {
 public:
  /// `validity`: how long an approval lasts on the controller's clock, (0, 60 s] (the controller refuses
  /// more than its max_approval_validity_ms). Throws std::invalid_argument otherwise.
  Approver(const ioct::proto::ApprovalKey& key, std::chrono::nanoseconds validity);

  /// Shows `plan` (unsigned) with `verdict`, `stage` and `basis` (may be null: PlanPreview::basis) to
  /// `operator_link`; when the decision approves plan->plan_id(), signs `plan` for `robot`'s current scope.
  /// `plan` is left unsigned otherwise.
  ApprovalResult Seek(OperatorLink& operator_link, RobotLink& robot, PlanStage stage,
                      const ioct::host::SafetyVerdict& verdict, ioct::v1::Plan* plan,
                      const PlanBasis* basis = nullptr);

  /// Plan ids signed so far.
  const std::set<std::uint64_t>& signed_plan_ids() const { return signed_; }

 private:
  ioct::proto::ApprovalKey key_;
  std::chrono::nanoseconds validity_;
  std::set<std::uint64_t> signed_;
};

}  // namespace ioct::host::service
