#include "ioct/host/workflow.h"

#include <optional>
#include <stdexcept>

namespace ioct::host {

namespace {

using S = WorkflowState;
using E = WorkflowEvent;

// The transition table; nullopt where the state does not accept the event.
std::optional<S> Next(S state, E event) {
  if (event == E::kAbort) return S::kAborted;
  switch (state) {
    case S::kIdle:
      if (event == E::kStart) return S::kAcquire;
      break;
    case S::kAcquire:
      if (event == E::kVolumeAcquired) return S::kEstimate;
      break;
    case S::kEstimate:
      if (event == E::kPoseEstimated) return S::kWaitForTarget;
      if (event == E::kPoseFailed) return S::kAcquire;
      break;
    case S::kWaitForTarget:
      if (event == E::kTargetPicked) return S::kPlan;
      break;
    case S::kPlan:
      if (event == E::kPlanAccepted) return S::kWaitForApproval;
      if (event == E::kPlanRefused) return S::kWaitForTarget;
      break;
    case S::kWaitForApproval:
      if (event == E::kApproved) return S::kExecute;
      if (event == E::kRejected) return S::kWaitForTarget;
      break;
    case S::kExecute:
      if (event == E::kExecutionDone) return S::kVerify;
      if (event == E::kStageDone) return S::kReplan;
      if (event == E::kExecutionFailed) return S::kAborted;
      break;
    case S::kVerify:
      if (event == E::kWithinTolerance) return S::kDone;
      if (event == E::kCorrectionNeeded) return S::kCorrect;
      break;
    case S::kCorrect:
      if (event == E::kPlanAccepted) return S::kWaitForApproval;
      if (event == E::kPlanRefused) return S::kDone;
      break;
    case S::kReplan:
      if (event == E::kPlanAccepted) return S::kWaitForApproval;
      if (event == E::kPlanRefused)
        return S::kWaitForTarget;  // the needle waits where it stopped, outside tissue
      break;
    case S::kDone:
      if (event == E::kStart) return S::kAcquire;
      if (event == E::kReset) return S::kIdle;
      break;
    case S::kAborted:
      if (event == E::kReset) return S::kIdle;
      break;
  }
  return std::nullopt;
}

}  // namespace

const char* WorkflowStateName(WorkflowState state) {
  switch (state) {
    case S::kIdle:
      return "idle";
    case S::kAcquire:
      return "acquire";
    case S::kEstimate:
      return "estimate";
    case S::kWaitForTarget:
      return "wait_for_target";
    case S::kPlan:
      return "plan";
    case S::kWaitForApproval:
      return "wait_for_approval";
    case S::kExecute:
      return "execute";
    case S::kVerify:
      return "verify";
    case S::kCorrect:
      return "correct";
    case S::kReplan:
      return "replan";
    case S::kDone:
      return "done";
    case S::kAborted:
      return "aborted";
  }
  return "unknown";
}

const char* WorkflowEventName(WorkflowEvent event) {
  switch (event) {
    case E::kStart:
      return "start";
    case E::kVolumeAcquired:
      return "volume_acquired";
    case E::kPoseEstimated:
      return "pose_estimated";
    case E::kPoseFailed:
      return "pose_failed";
    case E::kTargetPicked:
      return "target_picked";
    case E::kPlanAccepted:
      return "plan_accepted";
    case E::kPlanRefused:
      return "plan_refused";
    case E::kApproved:
      return "approved";
    case E::kRejected:
      return "rejected";
    case E::kExecutionDone:
      return "execution_done";
    case E::kStageDone:
      return "stage_done";
    case E::kExecutionFailed:
      return "execution_failed";
    case E::kWithinTolerance:
      return "within_tolerance";
    case E::kCorrectionNeeded:
      return "correction_needed";
    case E::kAbort:
      return "abort";
    case E::kReset:
      return "reset";
  }
  return "unknown";
}

std::string WorkflowTransition::ToString() const {
  std::string text = "workflow plan " + std::to_string(plan_id) + ": " + WorkflowStateName(from) + " -> " +
                     WorkflowStateName(to) + " on " + WorkflowEventName(event);
  if (!detail.empty()) text += " (" + detail + ")";
  return text;
}

WorkflowStateMachine::WorkflowStateMachine(std::function<void(const std::string&)> log, int max_corrections)
    : log_(std::move(log)), max_corrections_(max_corrections) {
  if (max_corrections < 0 || max_corrections > 10) {
    throw std::invalid_argument("WorkflowStateMachine: max_corrections = " + std::to_string(max_corrections) +
                                "; expected [0, 10]");
  }
}

WorkflowStatus WorkflowStateMachine::Handle(WorkflowEvent event, std::uint64_t plan_id,
                                            const std::string& detail) {
  std::optional<S> next = Next(state_, event);
  if (!next) {
    return {false, std::string("workflow: event ") + WorkflowEventName(event) + " is not accepted in state " +
                       WorkflowStateName(state_)};
  }
  std::string note = detail;
  if (event == E::kCorrectionNeeded) {
    if (corrections_done_ >= max_corrections_) {
      next = S::kDone;
      note += std::string(note.empty() ? "" : "; ") + "no corrective step left (" +
              std::to_string(max_corrections_) + " allowed)";
    } else {
      ++corrections_done_;
    }
  }
  if (event == E::kStart) corrections_done_ = 0;
  if (plan_id != 0) plan_id_ = plan_id;
  history_.push_back({state_, *next, event, plan_id_, note, std::chrono::steady_clock::now()});
  state_ = *next;
  if (log_) log_(history_.back().ToString());
  return {};
}

}  // namespace ioct::host
