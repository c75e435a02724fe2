#include "ioct/host/service/operator_link.h"

#include <utility>

namespace ioct::host::service {

namespace {

using ioct::host::OperatorAction;

const char* ActionName(OperatorAction::Kind kind) {
  switch (kind) {
    case OperatorAction::Kind::kTarget:
      return "a target";
    case OperatorAction::Kind::kApprove:
      return "an approval";
    case OperatorAction::Kind::kReject:
      return "a rejection";
    case OperatorAction::Kind::kAbort:
      return "an abort";
  }
  return "an unknown action";
}

}  // namespace

const char* PlanStageName(PlanStage stage) {
  switch (stage) {
    case PlanStage::kPlan:
      return "plan";
    case PlanStage::kTransfer:
      return "t_A";
    case PlanStage::kApproachAtJ:
      return "t_B_at_J";
    case PlanStage::kInsertionBeforeContact:
      return "insertion_before_contact";
    case PlanStage::kCorrectiveStep:
      return "corrective_step";
    case PlanStage::kRetract:
      return "retract";
    case PlanStage::kJog:
      return "jog";
  }
  return "unknown";
}

ScriptedOperatorLink::ScriptedOperatorLink(std::vector<OperatorAction> actions,
                                           const ioct::host::RefractionOptions& refraction)
    : actions_(std::move(actions)), refraction_(refraction) {}

TargetDecision ScriptedOperatorLink::PickTarget(const TargetView& view) {
  TargetDecision decision;
  if (position_ >= actions_.size()) {
    decision.reason = "operator script: no action left for the target";
    return decision;
  }
  const OperatorAction& action = actions_[position_++];
  if (action.kind == OperatorAction::Kind::kAbort) {
    decision.reason = action.reason;
    return decision;
  }
  if (action.kind != OperatorAction::Kind::kTarget) {
    decision.reason = std::string("operator script: expected a target, found ") + ActionName(action.kind);
    return decision;
  }
  ioct::host::LayerMap layers;
  if (action.above_rpe_um && view.layers_through)
    layers = view.layers_through(action.target_xy_V_um);
  else if (view.pose.layers.column_count() > 0)
    layers.Add(view.pose.layers);
  const std::optional<Eigen::Vector3d> p_VT = ioct::host::ResolveTarget(action, layers, refraction_);
  if (!p_VT) {
    decision.reason = "operator script: the target above the RPE cannot be placed: no RPE found under it";
    return decision;
  }
  decision.kind = TargetDecision::Kind::kTarget;
  decision.p_VT_um = *p_VT;
  return decision;
}

OperatorDecision ScriptedOperatorLink::Decide(const PlanPreview& preview) {
  OperatorDecision decision;
  if (position_ >= actions_.size()) {
    decision.reason = "operator script: no action left for plan " + std::to_string(preview.plan.plan_id());
    return decision;
  }
  const OperatorAction& action = actions_[position_++];
  switch (action.kind) {
    case OperatorAction::Kind::kApprove:
      decision.kind = OperatorDecision::Kind::kApprove;
      decision.plan_id = preview.plan.plan_id();
      break;
    case OperatorAction::Kind::kReject:
      decision.reason = "operator script: rejected";
      break;
    case OperatorAction::Kind::kAbort:
      decision.kind = OperatorDecision::Kind::kAbort;
      decision.reason = action.reason;
      break;
    case OperatorAction::Kind::kTarget:
      decision.reason = "operator script: expected an approval, found a target";
      break;
  }
  return decision;
}

std::optional<std::string> ScriptedOperatorLink::AbortRequested(ioct::host::WorkflowState /*state*/) {
  if (position_ >= actions_.size() || actions_[position_].kind != OperatorAction::Kind::kAbort)
    return std::nullopt;
  return actions_[position_++].reason;
}

}  // namespace ioct::host::service
