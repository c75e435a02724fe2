#pragma once
/// @file The host service's workflow as an explicit state machine (issue 7):
///   idle -> acquire -> estimate -> wait for target -> plan -> wait for approval -> execute -> verify
///   (-> correct -> wait for approval -> execute -> verify) -> done, with abort from every state.
/// Staged execution (optional) stops after the free-space part t_A, at J above the tissue, and again at
/// the end of the approach, just before contact:
///   execute -> replan (re-acquire, estimate the tip, plan the rest again from it) -> wait for approval
///   -> execute -> ... -> verify, so that the insertion starts from a tip measured with the needle near
///   the target rather than from the first estimate.
/// Events come from the pipeline (volume acquired, pose estimated, plan accepted by the safety checks,
/// execution finished), from the surgeon (target picked, approved, rejected, abort) and from the
/// controller (execution failed). Every transition is recorded and logged with the plan id, e.g.
///   "workflow plan 12: wait_for_approval -> execute on approved (token bound to plan 12)".
/// An event that the current state does not accept changes nothing and returns a status saying so.

#include <chrono>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace ioct::host {

/// States of the workflow.
enum class WorkflowState {
  kIdle,
  kAcquire,
  kEstimate,
  kWaitForTarget,
  kPlan,
  kWaitForApproval,
  kExecute,
  kVerify,
  kCorrect,
  kReplan,  ///< staged execution: at a stop (J, or before contact), re-plan the rest from the tip there
  kDone,
  kAborted,
};

/// Events that drive it.
enum class WorkflowEvent {
  kStart,             ///< begin a navigation (idle or done -> acquire)
  kVolumeAcquired,    ///< acquire -> estimate
  kPoseEstimated,     ///< estimate -> wait for target
  kPoseFailed,        ///< estimate -> acquire (try the next volume)
  kTargetPicked,      ///< wait for target -> plan
  kPlanAccepted,      ///< plan, correct or replan -> wait for approval (safety checks passed)
  kPlanRefused,       ///< plan or replan -> wait for target; correct -> done (no corrective step)
  kApproved,          ///< wait for approval -> execute (approval token made)
  kRejected,          ///< wait for approval -> wait for target (surgeon declined)
  kExecutionDone,     ///< execute -> verify
  kStageDone,         ///< execute -> replan (staged execution: the plan ran up to a stop)
  kExecutionFailed,   ///< execute -> aborted (controller reject or fault)
  kWithinTolerance,   ///< verify -> done
  kCorrectionNeeded,  ///< verify -> correct
  kAbort,             ///< any state -> aborted
  kReset,             ///< aborted or done -> idle
};

/// Stable snake_case names, e.g. "wait_for_approval", "plan_accepted".
const char* WorkflowStateName(WorkflowState state);
const char* WorkflowEventName(WorkflowEvent event);

/// One recorded transition.
struct WorkflowTransition {
  WorkflowState from;
  WorkflowState to;
  WorkflowEvent event;
  std::uint64_t plan_id = 0;  ///< plan in force (0 before the first plan)
  std::string detail;         ///< free text from the caller (reason, timing, error)
  std::chrono::steady_clock::time_point time;
  /// "workflow plan 12: plan -> wait_for_approval on plan_accepted (detail)".
  std::string ToString() const;
};

/// Outcome of Handle(): ok, or why the event was not accepted in this state.
struct [[nodiscard]] WorkflowStatus {
  bool ok = true;
  std::string message;
};

/// The state machine. Not thread-safe: drive it from one thread (the service's loop).
class WorkflowStateMachine {
 public:
  /// `log`: called with each transition's text (may be empty: no logging). `max_corrections`: how many
  /// corrective steps verify may ask for per navigation, [0, 10]; throws std::invalid_argument otherwise.
  explicit WorkflowStateMachine(std::function<void(const std::string&)> log = {}, int max_corrections = 1);

  /// Applies `event`; `plan_id` sets the plan in force when non-zero (on kTargetPicked / kPlanAccepted
  /// etc.). Unknown transitions return !ok and leave the state unchanged. kCorrectionNeeded after the
  /// allowed corrections goes to done instead (recorded as such).
  WorkflowStatus Handle(WorkflowEvent event, std::uint64_t plan_id = 0, const std::string& detail = "");

  WorkflowState state() const { return state_; }
  std::uint64_t plan_id() const { return plan_id_; }
  int corrections_done() const { return corrections_done_; }
  const std::vector<WorkflowTransition>& history() const { return history_; }

 private:
  std::function<void(const std::string&)> log_;
  int max_corrections_;
  WorkflowState state_ = WorkflowState::kIdle;
  std::uint64_t plan_id_ = 0;
  int corrections_done_ = 0;
  std::vector<WorkflowTransition> history_;
};

}  // namespace ioct::host
