#include "ioct/host/workflow.h"

#include <doctest/doctest.h>

#include <array>
#include <stdexcept>
#include <string>
#include <vector>

namespace ioct::host {
namespace {

using S = WorkflowState;
using E = WorkflowEvent;

TEST_CASE("WorkflowStateMachine runs a navigation with one corrective step and logs the plan id") {
  std::vector<std::string> log;
  WorkflowStateMachine machine([&](const std::string& line) { log.push_back(line); }, 1);
  const std::vector<std::pair<E, S>> steps = {{E::kStart, S::kAcquire},
                                              {E::kVolumeAcquired, S::kEstimate},
                                              {E::kPoseEstimated, S::kWaitForTarget},
                                              {E::kTargetPicked, S::kPlan},
                                              {E::kPlanAccepted, S::kWaitForApproval},
                                              {E::kApproved, S::kExecute},
                                              {E::kExecutionDone, S::kVerify},
                                              {E::kCorrectionNeeded, S::kCorrect},
                                              {E::kPlanAccepted, S::kWaitForApproval},
                                              {E::kApproved, S::kExecute},
                                              {E::kExecutionDone, S::kVerify},
                                              {E::kWithinTolerance, S::kDone}};
  std::uint64_t plan_id = 0;
  for (const auto& [event, expected] : steps) {
    if (event == E::kTargetPicked || event == E::kCorrectionNeeded) ++plan_id;
    REQUIRE(machine.Handle(event, plan_id).ok);
    CHECK(machine.state() == expected);
  }
  CHECK(machine.corrections_done() == 1);
  REQUIRE(log.size() == steps.size());
  CHECK(log[5] == "workflow plan 1: wait_for_approval -> execute on approved");
  CHECK(log.back() == "workflow plan 2: verify -> done on within_tolerance");
}

TEST_CASE("WorkflowStateMachine stages the execution at J and re-plans t_B there") {
  std::vector<std::string> log;
  WorkflowStateMachine machine([&](const std::string& line) { log.push_back(line); }, 1);
  for (E event :
       {E::kStart, E::kVolumeAcquired, E::kPoseEstimated, E::kTargetPicked, E::kPlanAccepted, E::kApproved}) {
    REQUIRE(machine.Handle(event, 7).ok);
  }
  REQUIRE(machine.Handle(E::kStageDone, 0, "t_A done").ok);
  CHECK(machine.state() == S::kReplan);
  CHECK(log.back() == "workflow plan 7: execute -> replan on stage_done (t_A done)");
  CHECK_FALSE(machine.Handle(E::kApproved).ok);  // the re-planned t_B needs its own safety check first
  CHECK_FALSE(machine.Handle(E::kWithinTolerance).ok);
  REQUIRE(machine.Handle(E::kPlanAccepted, 8, "t_B from J").ok);
  REQUIRE(machine.Handle(E::kApproved, 8).ok);
  REQUIRE(machine.Handle(E::kExecutionDone).ok);
  CHECK(machine.state() == S::kVerify);
  CHECK(machine.corrections_done() == 0);  // the re-plan is not a corrective step
  REQUIRE(machine.Handle(E::kCorrectionNeeded, 9).ok);
  CHECK(machine.state() == S::kCorrect);

  WorkflowStateMachine refused;
  for (E event : {E::kStart, E::kVolumeAcquired, E::kPoseEstimated, E::kTargetPicked, E::kPlanAccepted,
                  E::kApproved, E::kStageDone}) {
    REQUIRE(refused.Handle(event, 3).ok);
  }
  REQUIRE(refused.Handle(E::kPlanRefused, 0, "low-layer-quality").ok);
  CHECK(refused.state() == S::kWaitForTarget);  // the surgeon picks again or aborts; nothing moves
}

TEST_CASE("WorkflowStateMachine goes to done when verify asks for more corrections than allowed") {
  WorkflowStateMachine machine({}, 0);
  for (E event : {E::kStart, E::kVolumeAcquired, E::kPoseEstimated, E::kTargetPicked, E::kPlanAccepted,
                  E::kApproved, E::kExecutionDone}) {
    REQUIRE(machine.Handle(event, 4).ok);
  }
  REQUIRE(machine.Handle(E::kCorrectionNeeded, 0, "error 30 um").ok);
  CHECK(machine.state() == S::kDone);
  CHECK(machine.history().back().ToString().find("no corrective step left") != std::string::npos);
}

TEST_CASE("WorkflowStateMachine aborts from every state") {
  const std::vector<E> path = {E::kStart,        E::kVolumeAcquired, E::kPoseEstimated, E::kTargetPicked,
                               E::kPlanAccepted, E::kApproved,       E::kExecutionDone, E::kCorrectionNeeded};
  const std::vector<E> staged = {E::kStart,        E::kVolumeAcquired, E::kPoseEstimated, E::kTargetPicked,
                                 E::kPlanAccepted, E::kApproved,       E::kStageDone};
  for (std::size_t depth = 0; depth <= path.size(); ++depth) {
    WorkflowStateMachine machine;
    for (std::size_t i = 0; i < depth; ++i) REQUIRE(machine.Handle(path[i], 9).ok);
    REQUIRE(machine.Handle(E::kAbort, 0, "surgeon pressed abort").ok);
    CHECK(machine.state() == S::kAborted);
    CHECK(machine.Handle(E::kReset).ok);
    CHECK(machine.state() == S::kIdle);
  }
  WorkflowStateMachine at_j;
  for (E event : staged) REQUIRE(at_j.Handle(event, 9).ok);
  REQUIRE(at_j.state() == S::kReplan);
  REQUIRE(at_j.Handle(E::kAbort, 0, "surgeon pressed abort").ok);
  CHECK(at_j.state() == S::kAborted);
}

TEST_CASE("WorkflowStateMachine refuses execution without approval and other out-of-order events") {
  WorkflowStateMachine machine;
  for (E event : {E::kStart, E::kVolumeAcquired, E::kPoseEstimated, E::kTargetPicked, E::kPlanAccepted}) {
    REQUIRE(machine.Handle(event, 5).ok);
  }
  const WorkflowStatus status = machine.Handle(E::kExecutionDone);
  CHECK_FALSE(status.ok);
  CHECK(status.message == "workflow: event execution_done is not accepted in state wait_for_approval");
  CHECK(machine.state() == S::kWaitForApproval);
  REQUIRE(machine.Handle(E::kRejected).ok);
  CHECK(machine.state() == S::kWaitForTarget);
  CHECK_FALSE(machine.Handle(E::kApproved).ok);
  CHECK_FALSE(WorkflowStateMachine().Handle(E::kReset).ok);
  CHECK_THROWS_AS(WorkflowStateMachine({}, 11), std::invalid_argument);
}

TEST_CASE("WorkflowStateMachine returns to planning after a refused plan and retries a failed pose") {
  WorkflowStateMachine machine;
  REQUIRE(machine.Handle(E::kStart).ok);
  REQUIRE(machine.Handle(E::kVolumeAcquired).ok);
  REQUIRE(machine.Handle(E::kPoseFailed, 0, "needle_not_found").ok);
  CHECK(machine.state() == S::kAcquire);
  REQUIRE(machine.Handle(E::kVolumeAcquired).ok);
  REQUIRE(machine.Handle(E::kPoseEstimated).ok);
  REQUIRE(machine.Handle(E::kTargetPicked, 3).ok);
  REQUIRE(machine.Handle(E::kPlanRefused, 0, "too-close-to-rpe").ok);
  CHECK(machine.state() == S::kWaitForTarget);
  CHECK(machine.plan_id() == 3);
}

}  // namespace
}  // namespace ioct::host
