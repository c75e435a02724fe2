#include "ioct/host/service/operator_api_link.h"

#include <sstream>
#include <stdexcept>

#include "ioct/host/service/operator_server.h"
#include "ioct/host/service/replay_service.h"
#include "ioct/host/trajectory_planner.h"

namespace ioct::host::service {

using Clock = std::chrono::steady_clock;

void OperatorApiLinkOptions::Validate() const {
  if (target_timeout.count() < 1)
    throw std::invalid_argument("OperatorApiLinkOptions: target_timeout = " +
                                std::to_string(target_timeout.count()) + " ms; accepted: >= 1 ms");
  if (approval_timeout.count() < 1)
    throw std::invalid_argument("OperatorApiLinkOptions: approval_timeout = " +
                                std::to_string(approval_timeout.count()) + " ms; accepted: >= 1 ms");
}

OperatorApiLink::OperatorApiLink(const OperatorApiLinkOptions& options,
                                 const ioct::host::NeedlePoseEstimator& estimator,
                                 std::function<std::uint64_t()> volume_id, std::function<void()> changed)
    : options_(options),
      estimator_(estimator),
      volume_id_(std::move(volume_id)),
      changed_(std::move(changed)) {
  options_.Validate();
}

void OperatorApiLink::Changed() const {
  if (changed_) changed_();
}

std::optional<ioct::v1::CommandReply> OperatorApiLink::Handle(const ioct::v1::OperatorCommand& command) {
  using Body = ioct::v1::OperatorCommand::BodyCase;
  const std::uint64_t id = command.command_id();
  std::optional<ioct::v1::CommandReply> reply;
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    const std::string state = ioct::host::WorkflowStateName(workflow_state_);
    switch (command.body_case()) {
      case Body::kSelectTarget: {
        if (waiting_ != Waiting::kTarget || !answers_.empty()) {
          reply = MakeReply(id, ioct::v1::COMMAND_OUTCOME_REFUSED,
                            "no target is asked for in workflow state " + state +
                                " (targets are taken in wait_for_target, once per navigation)");
          break;
        }
        Answer answer;
        answer.kind = Answer::Kind::kTarget;
        std::string why;
        if (!TargetFromSelection(command.select_target(), geometry_, images_.get(), &answer.p_V_um, &why)) {
          reply = MakeReply(id, ioct::v1::COMMAND_OUTCOME_INVALID, why);
          break;
        }
        std::ostringstream out;
        out << "target (" << answer.p_V_um.x() << ", " << answer.p_V_um.y() << ", " << answer.p_V_um.z()
            << ") um in V taken; planning";
        reply = MakeReply(id, ioct::v1::COMMAND_OUTCOME_DONE, out.str());
        *reply->mutable_target_v_um() = ioct::host::ToPoint3Um(answer.p_V_um);
        answers_.push_back(std::move(answer));
        break;
      }
      case Body::kApprovePlan:
      case Body::kRejectPlan: {
        const bool approve = command.has_approve_plan();
        const std::uint64_t plan_id =
            approve ? command.approve_plan().plan_id() : command.reject_plan().plan_id();
        if (waiting_ != Waiting::kDecision || !plan_ || plan_->plan_id() != plan_id || !answers_.empty()) {
          reply = MakeReply(id, ioct::v1::COMMAND_OUTCOME_REFUSED,
                            "no plan " + std::to_string(plan_id) + " is waiting for approval" +
                                (plan_ && waiting_ == Waiting::kDecision && answers_.empty()
                                     ? " (plan " + std::to_string(plan_->plan_id()) + " is)"
                                     : " (workflow state " + state + ")"));
          break;
        }
        if (approve && !plan_->safe()) {
          reply = MakeReply(
              id, ioct::v1::COMMAND_OUTCOME_REFUSED,
              "plan " + std::to_string(plan_id) + " failed the safety checks; accepted: reject_plan");
          break;
        }
        Answer answer;
        answer.kind = approve ? Answer::Kind::kApprove : Answer::Kind::kReject;
        answer.plan_id = plan_id;
        if (!approve) answer.reason = command.reject_plan().reason();
        answers_.push_back(std::move(answer));
        reply = MakeReply(id, ioct::v1::COMMAND_OUTCOME_DONE,
                          std::string(approve ? "plan " : "plan ") + std::to_string(plan_id) +
                              (approve ? " approved" : " rejected"));
        break;
      }
      case Body::kAbort:
        abort_ = command.abort().reason().empty() ? std::string("operator") : command.abort().reason();
        reply = MakeReply(id, ioct::v1::COMMAND_OUTCOME_DONE,
                          "abort taken in workflow state " + state + " (" + *abort_ + ")");
        break;
      default:
        return std::nullopt;
    }
  }
  answered_.notify_all();
  Changed();
  return reply;
}

void OperatorApiLink::RequestAbort(const std::string& reason) {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    abort_ = reason;
  }
  answered_.notify_all();
  Changed();
}

void OperatorApiLink::Reset() {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    abort_.reset();
    answers_.clear();
    waiting_ = Waiting::kNothing;
    target_V_um_.reset();
    plan_.reset();
    has_pose_ = false;  // the state shows this navigation's pose only, once it asks for a target
    workflow_state_ = ioct::host::WorkflowState::kIdle;
  }
  Changed();
}

void OperatorApiLink::FillState(ioct::v1::ServiceState* state) const {
  const std::lock_guard<std::mutex> lock(mutex_);
  state->set_workflow_state(ioct::host::WorkflowStateName(workflow_state_));
  if (has_pose_) {
    *state->mutable_volume() = volume_;
    *state->mutable_pose() = pose_;
  } else {
    state->clear_volume();
    state->clear_pose();
  }
  state->set_has_target(target_V_um_.has_value());
  if (target_V_um_) {
    *state->mutable_target_v_um() = ioct::host::ToPoint3Um(*target_V_um_);
  } else {
    state->clear_target_v_um();
  }
  if (plan_) {
    *state->mutable_plan() = *plan_;
  } else {
    state->clear_plan();
  }
}

std::shared_ptr<const ImageSnapshot> OperatorApiLink::images() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  return images_;
}

ioct::host::WorkflowState OperatorApiLink::workflow_state() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  return workflow_state_;
}

void OperatorApiLink::set_workflow_state(ioct::host::WorkflowState state) {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    workflow_state_ = state;
  }
  Changed();
}

OperatorApiLink::Awaited OperatorApiLink::Await(std::unique_lock<std::mutex>& lock, Waiting what,
                                                std::chrono::milliseconds timeout, Answer* answer,
                                                std::string* abort_reason) {
  waiting_ = what;
  answers_.clear();
  lock.unlock();
  Changed();  // the state now shows what is asked for
  lock.lock();
  const bool answered =
      answered_.wait_for(lock, timeout, [this] { return abort_.has_value() || !answers_.empty(); });
  waiting_ = Waiting::kNothing;
  Awaited awaited = Awaited::kTimeout;
  if (abort_) {
    *abort_reason = *abort_;
    abort_.reset();
    awaited = Awaited::kAbort;
  } else if (answered) {
    *answer = answers_.front();
    awaited = Awaited::kAnswer;
  }
  answers_.clear();
  return awaited;
}

TargetDecision OperatorApiLink::PickTarget(const TargetView& view) {
  const std::uint64_t volume_id = volume_id_ ? volume_id_() : 0;
  auto images = std::make_shared<const ImageSnapshot>(
      SnapshotFromEstimate(estimator_, view.volume, view.pose, volume_id));
  TargetDecision decision;
  {
    std::unique_lock<std::mutex> lock(mutex_);
    volume_ = VolumeInfoMessage(view.volume, volume_id, options_.source);
    pose_ = PoseMessage(view.pose, volume_id, view.pose.timing.total_ms);
    has_pose_ = true;
    geometry_ = view.volume.geometry();
    images_ = std::move(images);
    Answer answer;
    switch (Await(lock, Waiting::kTarget, options_.target_timeout, &answer, &decision.reason)) {
      case Awaited::kAbort:
        decision.kind = TargetDecision::Kind::kAbort;
        break;
      case Awaited::kTimeout:
        decision.kind = TargetDecision::Kind::kAbort;
        decision.reason = "no target selected within operator.target_timeout_ms = " +
                          std::to_string(options_.target_timeout.count()) + " ms";
        break;
      case Awaited::kAnswer:
        decision.kind = TargetDecision::Kind::kTarget;
        decision.p_VT_um = answer.p_V_um;
        target_V_um_ = decision.p_VT_um;
        break;
    }
  }
  Changed();
  return decision;
}

OperatorDecision OperatorApiLink::Decide(const PlanPreview& preview) {
  ioct::v1::PlanPreview shown;
  shown.set_plan_id(preview.plan.plan_id());
  *shown.mutable_segments() = preview.plan.segments();
  shown.set_safe(preview.verdict.accepted());
  for (const ioct::host::Refusal& refusal : preview.verdict.refusals)
    shown.add_safety_findings(std::string(ioct::host::RefusalCodeName(refusal.code)) + ": " +
                              refusal.message);
  shown.set_stage(PlanStageName(preview.stage));
  if (preview.plan.segments_size() > 0)
    *shown.mutable_target_r_um() = preview.plan.segments(preview.plan.segments_size() - 1).end_r_um();
  OperatorDecision decision;
  {
    std::unique_lock<std::mutex> lock(mutex_);
    if (target_V_um_) *shown.mutable_target_v_um() = ioct::host::ToPoint3Um(*target_V_um_);
    shown.set_pose_volume_id(pose_.volume_id());
    plan_ = shown;
    Answer answer;
    switch (Await(lock, Waiting::kDecision, options_.approval_timeout, &answer, &decision.reason)) {
      case Awaited::kAbort:
        decision.kind = OperatorDecision::Kind::kAbort;
        break;
      case Awaited::kTimeout:
        decision.kind = OperatorDecision::Kind::kReject;
        decision.reason =
            "no decision on plan " + std::to_string(shown.plan_id()) +
            " within operator.approval_timeout_ms = " + std::to_string(options_.approval_timeout.count()) +
            " ms";
        break;
      case Awaited::kAnswer:
        decision.kind = answer.kind == Answer::Kind::kApprove ? OperatorDecision::Kind::kApprove
                                                              : OperatorDecision::Kind::kReject;
        decision.plan_id = answer.plan_id;
        decision.reason = answer.reason;
        break;
    }
    plan_.reset();
  }
  Changed();
  return decision;
}

std::optional<std::string> OperatorApiLink::AbortRequested(ioct::host::WorkflowState state) {
  std::optional<std::string> abort;
  bool changed = false;
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    changed = workflow_state_ != state;
    workflow_state_ = state;
    abort.swap(abort_);
  }
  if (changed) Changed();
  return abort;
}

}  // namespace ioct::host::service
