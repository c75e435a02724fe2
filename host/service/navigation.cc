// One navigation of a NavigationSession (navigation_session.h): its record, its workflow state machine,
// and one handler per state.
#include <Eigen/Geometry>
#include <chrono>
#include <deque>
#include <optional>
#include <sstream>
#include <string>
#include <utility>

#include "ioct/host/correction_decision.h"
#include "ioct/host/refraction.h"
#include "ioct/host/service/navigation_session.h"
#include "ioct/host/service/plan_stages.h"
#include "ioct/host/service/planning_context.h"
#include "ioct/host/service/verification.h"
#include "ioct/host/trajectory_planner.h"
#include "ioct/host/workflow.h"

namespace ioct::host::service {

namespace {

using Clock = std::chrono::steady_clock;
using ioct::host::NeedlePose;
using ioct::host::WorkflowEvent;
using ioct::host::WorkflowState;

double MsSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

std::string Format(const Eigen::Vector3d& p) {
  std::ostringstream out;
  out.precision(1);
  out << std::fixed << "(" << p.x() << ", " << p.y() << ", " << p.z() << ") um";
  return out.str();
}

}  // namespace

// One navigation: its record, its workflow state machine and what the handlers pass on to each other.
// Run() calls the handler of the machine's state until the navigation ends; each handler does that
// state's work and feeds the machine the event it led to.
class NavigationSession::Navigation {
 public:
  Navigation(NavigationSession& session, const NavigationDevices& devices)
      : session_(session),
        options_(session.options_),
        devices_(devices),
        machine_([this](const std::string& line) { Log(line); }, options_.max_corrections),
        stops_(options_.staged, options_.stop_before_contact) {}
  Navigation(const Navigation&) = delete;
  Navigation& operator=(const Navigation&) = delete;

  NavigationRecord Run(const std::string& start_detail) {
    start_detail_ = start_detail;
    while (!finished_) {
      const WorkflowState state = machine_.state();
      if (state != WorkflowState::kDone && state != WorkflowState::kAborted) {
        if (const std::optional<std::string> reason = devices_.operator_link.AbortRequested(state)) {
          OperatorAbort(*reason);
          break;
        }
      }
      switch (state) {
        case WorkflowState::kIdle:
          Start();
          break;
        case WorkflowState::kAcquire:
          Acquire();
          break;
        case WorkflowState::kEstimate:
          Estimate();
          break;
        case WorkflowState::kWaitForTarget:
          PickTarget();
          break;
        case WorkflowState::kPlan:
          Plan();
          break;
        case WorkflowState::kWaitForApproval:
          Approve();
          break;
        case WorkflowState::kExecute:
          Execute();
          break;
        case WorkflowState::kReplan:
          Replan();
          break;
        case WorkflowState::kVerify:
          if (correcting_) {
            CheckAfterCorrection();
          } else {
            Verify();
          }
          break;
        case WorkflowState::kCorrect:
          Correct();
          break;
        case WorkflowState::kDone:
        case WorkflowState::kAborted:
          finished_ = true;
          break;
      }
    }
    record_.ok = record_.failure.empty();
    if (record_.ok && verify_started_) record_.timing.verify_ms = MsSince(verify_start_);
    return std::move(record_);
  }

 private:
  // idle: the navigation starts where the robot is (the first point to retract to).
  void Start() {
    Handle(WorkflowEvent::kStart, 0, start_detail_);
    record_.retract_R_um.push_back(devices_.robot.MeasuredTip_R());
  }

  // acquire: a volume imaged after the last motion. A volume that does not come is judged in estimate,
  // as a failed pose (and retried like one), so the event follows every acquisition.
  void Acquire() {
    acquired_ = session_.AcquireVolume(devices_.microscope, &record_.timing, &acquire_failure_);
    Handle(WorkflowEvent::kVolumeAcquired);
  }

  // estimate: the 5-DoF pose; a failure tries the next volume, pose_retries times.
  void Estimate() {
    if (acquired_) {
      session_.EstimatePose(&pose_);
    } else {
      pose_.code = ioct::host::PoseCode::kNeedleNotFound;
      pose_.message = "no volume: " + acquire_failure_;
    }
    if (pose_.ok()) {
      record_.timing.pose_ms = pose_.timing.total_ms;
      record_.timing.pose_stages = pose_.timing;
      Handle(WorkflowEvent::kPoseEstimated, 0, "tip " + Format(pose_.p_VN_um) + " optical");
      return;
    }
    Handle(WorkflowEvent::kPoseFailed, 0, pose_.message);
    if (++failed_poses_ > options_.pose_retries) Fail("pose: " + pose_.message);
  }

  // wait for target: the operator picks it in what the service shows.
  void PickTarget() {
    const auto layers_through = [this](const Eigen::Vector2d& xy_V_um) {
      PlanningContext context;
      Log("target view: " + AddLayersThrough(pose_, {xy_V_um.x(), xy_V_um.y(), 0.0}, &context));
      return context.layers;
    };
    const TargetDecision decision =
        devices_.operator_link.PickTarget(TargetView{pose_, session_.volume_, layers_through});
    if (decision.kind == TargetDecision::Kind::kAbort) {
      OperatorAbort(decision.reason);
      return;
    }
    if (!decision.p_VT_um.allFinite()) {
      Fail("target: the operator's target is not finite; expected a point in V, um");
      return;
    }
    p_VT_ = decision.p_VT_um;
    plan_id_ = session_.NewPlanId();
    Handle(WorkflowEvent::kTargetPicked, plan_id_, "target " + Format(p_VT_) + " optical");
  }

  // plan: layers through the target, registration, the two-part plan, the safety checks.
  void Plan() {
    const auto planning_start = Clock::now();
    PlanningContext& context = contexts_.emplace_back();  // kept: the previews show what it was made from
    ContextFor(pose_, plan_id_, &context);
    record_.timing.planning_layers_ms = MsSince(planning_start);
    const auto plan_start = Clock::now();
    planned_ = ioct::host::PlanTrajectory(context.request, options_.planner);
    record_.timing.planning_plan_ms = MsSince(plan_start);
    const auto safety_start = Clock::now();
    const ioct::host::SafetyVerdict verdict =
        ioct::host::CheckPlanSafety(context.request, planned_, options_.planner, options_.safety);
    record_.timing.planning_safety_ms = MsSince(safety_start);
    record_.timing.planning_ms = MsSince(planning_start);
    if (!verdict.accepted()) {
      Handle(WorkflowEvent::kPlanRefused, 0, verdict.Summary());
      Fail("plan refused: " + verdict.Summary());
      return;
    }
    Handle(WorkflowEvent::kPlanAccepted, plan_id_,
           std::to_string(planned_.plan.segments_size()) + " segments");
    record_.retract_R_um.push_back(ioct::host::FromPoint3Um(planned_.plan.segments(0).end_r_um()));
    current_ = planned_.plan;
    current_verdict_ = verdict;
    current_request_ = &context.request;
    current_stage_ = PlanStage::kPlan;
    ProposeNextPart();
  }

  // The part of the plan in force that runs next: up to its next stop (staged), or all of it.
  void ProposeNextPart() {
    stop_index_ = stops_.NextStop(current_);
    if (stop_index_ > 0) {
      stop_at_j_ = stops_.NextStopIsJ(current_);
      stops_.MarkStopped(stop_at_j_);
      pending_ = PlanSegments(current_, 0, stop_index_, current_.plan_id());
      pending_stage_ = stop_at_j_ ? PlanStage::kTransfer : current_stage_;
      pending_done_ = WorkflowEvent::kStageDone;
    } else {
      pending_ = current_;
      pending_stage_ = current_stage_;
      pending_done_ = WorkflowEvent::kExecutionDone;
    }
    pending_verdict_ = current_verdict_;
    pending_request_ = current_request_;
  }

  // wait for approval: the Approver shows the plan to the operator and signs it on their approval.
  void Approve() {
    std::optional<PlanBasis> basis;
    if (pending_request_ != nullptr) basis.emplace(*pending_request_, options_.planner.refraction);
    const ApprovalResult approval =
        devices_.approver.Seek(devices_.operator_link, devices_.robot, pending_stage_, pending_verdict_,
                               &pending_, basis ? &*basis : nullptr);
    switch (approval.kind) {
      case ApprovalResult::Kind::kAborted:
        OperatorAbort(approval.reason);
        return;
      case ApprovalResult::Kind::kRejected:
        Handle(WorkflowEvent::kRejected, 0, "operator did not approve: " + approval.reason);
        if (correcting_) {
          finished_ = true;  // no corrective step: the navigation stands as verified
        } else {
          Fail("execution: " + record_.log.back());
        }
        return;
      case ApprovalResult::Kind::kApproved:
        Handle(WorkflowEvent::kApproved, pending_.plan_id(),
               "approval token bound to plan " + std::to_string(pending_.plan_id()));
        return;
    }
  }

  // execute: the approved part; a failure that may leave the robot moving sends Abort.
  void Execute() {
    const ExecutionResult executed = devices_.robot.Execute(pending_);
    record_.plans_sent.push_back(pending_.plan_id());
    if (!executed.ok) {
      if (executed.may_be_moving) {
        AbortRobot("execution of plan " + std::to_string(pending_.plan_id()) +
                   " failed: " + executed.message);
      }
      Handle(WorkflowEvent::kExecutionFailed, 0, executed.message);
      if (!correcting_) Fail("execution: " + record_.log.back());
      return;  // a failed corrective step leaves the navigation as verified (aborted state)
    }
    record_.timing.execution_ms += 1000.0 * executed.motion_time_s;
    Handle(pending_done_, 0, "motion " + std::to_string(executed.motion_time_s) + " s");
    if (correcting_) {
      record_.corrected = true;
      Notify(NavigationMotion::kCorrectiveStep);
    } else if (pending_done_ == WorkflowEvent::kExecutionDone) {
      Notify(NavigationMotion::kPlan);
    }
  }

  // replan: at a stop, the tip measured at rest there and the rest planned again from it (t_B by the
  // planner at J; the insertion as a straight step before contact). A refused re-plan, or no pose, keeps
  // the rest of the plan in force (it passed the safety checks), started from where the robot is.
  void Replan() {
    const auto replan_start = Clock::now();
    NavigationTiming stop_timing;
    NeedlePose stop_pose;
    const std::uint64_t replan_id = session_.NewPlanId();
    const bool at_j = stop_at_j_;
    const std::string where = at_j ? "at J" : "before contact";
    std::string outcome;
    bool replanned = false;
    ioct::v1::Plan next;
    ioct::host::SafetyVerdict next_verdict = current_verdict_;
    const ioct::host::PlanningRequest* next_request = current_request_;
    if (AcquireAtRest(&stop_pose, &stop_timing, options_.volumes_at_rest)) {
      PlanningContext& stop_context = contexts_.emplace_back();
      ContextFor(stop_pose, replan_id, &stop_context);
      last_stop_ = CarriedEstimate{stop_context.request.T_RG, stop_pose.tip_covariance_um2};
      const ioct::host::PlanningResult again =
          at_j ? ioct::host::PlanTrajectory(stop_context.request, options_.planner)
               : ioct::host::PlanCorrection(stop_context.request, options_.planner);
      const ioct::host::SafetyVerdict stop_verdict =
          ioct::host::CheckPlanSafety(stop_context.request, again, options_.planner, options_.safety);
      if (stop_verdict.accepted()) {
        next = again.plan;
        next_verdict = stop_verdict;
        next_request = &stop_context.request;
        replanned = true;
        outcome = std::string(at_j ? "t_B" : "the insertion") + " planned again from the tip " + where + " " +
                  Format(stop_pose.p_VN_um) + " optical";
      } else {
        outcome = "re-plan " + where + " refused: " + stop_verdict.Summary();
      }
    } else {
      outcome = "no pose " + where + ": " + stop_pose.message;
    }
    if (!replanned) {
      next = PlanSegments(current_, stop_index_, current_.segments_size(), replan_id);
      *next.mutable_segments(0)->mutable_start_r_um() =
          ioct::host::ToPoint3Um(devices_.robot.MeasuredTip_R());
      outcome += "; the rest of plan " + std::to_string(current_.plan_id());
    }
    (at_j ? record_.replanned : record_.replanned_before_contact) = replanned;
    record_.timing.replan_ms += MsSince(replan_start);
    Handle(WorkflowEvent::kPlanAccepted, replan_id, outcome);
    if (at_j) record_.retract_R_um.back() = ioct::host::FromPoint3Um(next.segments(0).start_r_um());
    current_ = std::move(next);
    current_verdict_ = std::move(next_verdict);
    current_request_ = next_request;
    current_stage_ = at_j ? PlanStage::kApproachAtJ : PlanStage::kInsertionBeforeContact;
    ProposeNextPart();
  }

  // verify: the tip at rest (fused with the last stop's estimate carried by the robot's measured motion,
  // verification.h), and the decision on a corrective step.
  void Verify() {
    verify_start_ = Clock::now();
    verify_started_ = true;
    NavigationTiming verify_timing;
    if (!AcquireAtRest(&pose_, &verify_timing, options_.volumes_at_rest)) {
      Fail("verify pose: " + pose_.message);
      return;
    }
    correction_id_ = session_.NewPlanId();
    Log(AddLayersThroughTarget(*session_.probe_, session_.volume_, pose_, p_VT_,
                               session_.estimator_->options().needle_layer_exclusion_um, &verify_context_));
    const ioct::host::RefractionCorrection correction(verify_context_.layers, options_.planner.refraction);
    const Verification verification =
        VerifyTip(pose_, correction, last_stop_, devices_.robot.MeasuredTip_R(), planned_.p_GT, options_);
    pose_.p_VN_um = verification.tip_V_um;
    pose_.tip_covariance_um2 = verification.tip_covariance_um2;
    FillPlanningRequest(pose_, p_VT_, correction_id_, devices_.robot.MeasuredTip_R(),
                        options_.planner.refraction, &verify_context_);
    const ioct::host::CorrectionDecision& decision = verification.decision;
    record_.verified = true;
    record_.verified_tip_G_um = verification.tip_G_um;
    record_.planned_target_G_um = planned_.p_GT;
    record_.estimated_error_um = decision.estimated_error_um;
    record_.correction_verdict = ioct::host::CorrectionVerdictName(decision.verdict);
    record_.correction_significance_chi2 = decision.significance_chi2;
    record_.correction_consistency_chi2 = verification.consistency_chi2;
    record_.correction_measurement_chi2 = decision.measurement_significance_chi2;
    record_.verify_tip_inserted = verification.measurement.inside_retina;
    record_.verify_tip_sigma_um = verification.tip_sigma_um;
    correction_verdict_ = decision.verdict;
    if (decision.verdict == ioct::host::CorrectionVerdict::kWithinTolerance ||
        decision.verdict == ioct::host::CorrectionVerdict::kNotSignificant) {
      Handle(WorkflowEvent::kWithinTolerance, 0, decision.message);
    } else {
      Handle(WorkflowEvent::kCorrectionNeeded, correction_id_, decision.message);  // correct, or done
    }
  }

  // correct: a straight step to the target through the safety checks, or none.
  void Correct() {
    if (correction_verdict_ == ioct::host::CorrectionVerdict::kInconsistent) {
      Handle(WorkflowEvent::kPlanRefused, 0, "verification inconsistent with the robot's motion");
      return;
    }
    const ioct::host::PlanningResult step =
        ioct::host::PlanCorrection(verify_context_.request, options_.planner);
    const ioct::host::SafetyVerdict step_verdict =
        ioct::host::CheckPlanSafety(verify_context_.request, step, options_.planner, options_.safety);
    if (!step_verdict.accepted()) {
      Handle(WorkflowEvent::kPlanRefused, 0, step_verdict.Summary());
      return;
    }
    Handle(WorkflowEvent::kPlanAccepted, correction_id_, "corrective step");
    correcting_ = true;
    pending_ = step.plan;
    pending_verdict_ = step_verdict;
    pending_request_ = &verify_context_.request;
    pending_stage_ = PlanStage::kCorrectiveStep;
    pending_done_ = WorkflowEvent::kExecutionDone;
  }

  // verify after the corrective step: the needle must still be seen (one volume).
  void CheckAfterCorrection() {
    NeedlePose final_pose;
    NavigationTiming final_timing;
    if (AcquireAtRest(&final_pose, &final_timing, 1)) {
      Handle(WorkflowEvent::kWithinTolerance, 0, "after the corrective step");
    } else {
      Handle(WorkflowEvent::kAbort, 0, "final pose failed: " + final_pose.message);
    }
    finished_ = true;
  }

  // The pose at rest in `volumes` volumes, retried pose_retries times; no workflow events (the
  // re-acquisition belongs to the replan or verify state).
  bool AcquireAtRest(NeedlePose* pose, NavigationTiming* timing, int volumes) {
    for (int attempt = 0; attempt <= options_.pose_retries; ++attempt) {
      if (session_.AcquireAndEstimateAtRest(devices_.microscope, volumes, pose, timing)) return true;
    }
    return false;
  }

  // The layers through the target (logged) and the request anchored at `pose`'s tip.
  // The session's layer probe through the lateral point of p_V along the pose's needle (the planner's view
  // of the layers there) and the pose's own slice, added to `context`; returns the log line.
  std::string AddLayersThrough(const NeedlePose& pose, const Eigen::Vector3d& p_V, PlanningContext* context) {
    return AddLayersThroughTarget(*session_.probe_, session_.volume_, pose, p_V,
                                  session_.estimator_->options().needle_layer_exclusion_um, context);
  }

  void ContextFor(const NeedlePose& pose, std::uint64_t plan_id, PlanningContext* context) {
    Log(AddLayersThrough(pose, p_VT_, context));
    FillPlanningRequest(pose, p_VT_, plan_id, devices_.robot.MeasuredTip_R(), options_.planner.refraction,
                        context);
  }

  void Handle(WorkflowEvent event, std::uint64_t plan_id = 0, const std::string& detail = "") {
    const ioct::host::WorkflowStatus status = machine_.Handle(event, plan_id, detail);
    if (!status.ok) Log("error: " + status.message);
  }

  void Log(const std::string& line) {
    record_.log.push_back(line);
    if (session_.log_sink_) session_.log_sink_(line);
  }

  void Notify(NavigationMotion motion) {
    if (devices_.observer) devices_.observer->OnMotionDone(motion);
  }

  // A refusal: the navigation ends with `why`.
  void Fail(const std::string& why) {
    Handle(WorkflowEvent::kAbort, 0, why);
    record_.failure = why;
    finished_ = true;
  }

  // The operator's abort: the robot is told first, then the workflow.
  void OperatorAbort(const std::string& reason) {
    const std::string why = "operator abort: " + reason;
    AbortRobot(why);
    Fail(why);
  }

  void AbortRobot(const std::string& reason) {
    const AbortStatus status = devices_.robot.Abort(reason);
    if (status.sent) {
      record_.aborts_sent.push_back(reason);
      Log("abort sent to the robot (" + reason + ")");
    } else {
      Log("error: abort could not be sent to the robot (" + reason + "): " + status.message);
    }
  }

  NavigationSession& session_;
  const NavigationOptions& options_;
  NavigationDevices devices_;
  NavigationRecord record_;
  ioct::host::WorkflowStateMachine machine_;
  StagedStops stops_;
  std::string start_detail_;
  bool finished_ = false;
  // acquire -> estimate
  bool acquired_ = false;
  std::string acquire_failure_;
  int failed_poses_ = 0;
  NeedlePose pose_;
  // target and the first plan
  Eigen::Vector3d p_VT_ = Eigen::Vector3d::Zero();
  std::uint64_t plan_id_ = 0;
  ioct::host::PlanningResult planned_;
  // the plan in force (the first plan, or what a stop planned again) and the part of it up for approval
  ioct::v1::Plan current_;
  ioct::host::SafetyVerdict current_verdict_;
  const ioct::host::PlanningRequest* current_request_ = nullptr;  // what current_ was planned from
  PlanStage current_stage_ = PlanStage::kPlan;
  ioct::v1::Plan pending_;
  ioct::host::SafetyVerdict pending_verdict_;
  const ioct::host::PlanningRequest* pending_request_ = nullptr;
  PlanStage pending_stage_ = PlanStage::kPlan;
  WorkflowEvent pending_done_ = WorkflowEvent::kExecutionDone;
  int stop_index_ = 0;
  bool stop_at_j_ = false;
  // The registration of the last stop, anchored at the tip measured there: with the robot's measured
  // position it predicts where the tip is after the next part (the robot moves to ~5 um).
  std::optional<CarriedEstimate> last_stop_;
  // The contexts the plans were made from (the first plan's and each re-plan's), kept for the previews
  // (PlanBasis); a deque, so that the requests' pointers to their layers stay valid.
  std::deque<PlanningContext> contexts_;
  // verify -> correct
  bool verify_started_ = false;
  Clock::time_point verify_start_;
  std::uint64_t correction_id_ = 0;
  PlanningContext verify_context_;
  ioct::host::CorrectionVerdict correction_verdict_ = ioct::host::CorrectionVerdict::kWithinTolerance;
  bool correcting_ = false;
};

NavigationRecord NavigationSession::Navigate(const NavigationDevices& devices,
                                             const std::string& start_detail) {
  Navigation navigation(*this, devices);
  return navigation.Run(start_detail);
}

}  // namespace ioct::host::service
