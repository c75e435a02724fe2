#include "ioct/host/service/navigation_session.h"

#include <doctest/doctest.h>

#include <algorithm>
#include <memory>
#include <set>
#include <string>

#include "fake_devices.h"
#include "test_segmenters.h"

namespace ioct::host::service {
namespace {

using ioct::host::WorkflowState;
using testing::FakeMicroscope;
using testing::FakeOperator;
using testing::FakeRobot;

// The tip starts 50 um above the ILM (500 um) of the synthetic volume; the target lies 60 um to the side
// of the needle's line and 445 um along it, 60 um below the ILM: t_A is lateral, t_B crosses the ILM.
const Eigen::Vector3d kStart_V(600.0, 400.0, 450.0);
const Eigen::Vector3d kDirection_V = ioct::host::NeedleAxisFromAngles(testing::kThetaZ, testing::kThetaY);
const Eigen::Vector3d kTarget_V = kStart_V + Eigen::Vector3d(60.0, 0.0, 0.0) + 445.0 * kDirection_V;

NavigationOptions AirOptions() {
  NavigationOptions options;
  options.planner.refraction = {1.0, 1.0};  // the fakes' volume: optical = geometric
  options.safety.require_subretinal_target = false;
  return options;
}

std::unique_ptr<NavigationSession> MakeSession(const NavigationOptions& options = AirOptions()) {
  auto estimator = std::make_unique<ioct::host::NeedlePoseEstimator>(
      std::make_unique<ioct::host::testing::ShadowThresholdSegmenter>(0.37f, cv::Size(256, 128)),
      std::make_unique<ioct::host::testing::IntensityBandSegmenter>(cv::Size(256, 256)));
  return std::make_unique<NavigationSession>(std::move(estimator),
                                             std::make_unique<ioct::host::LayerProbe>(nullptr), options);
}

// The devices of one navigation, and the key only the approver and the robot hold.
struct Bench {
  ioct::proto::ApprovalKey key = ioct::proto::ApprovalKey::Generate();
  FakeRobot robot{key, testing::FakeX_VR(kStart_V)};
  FakeMicroscope microscope{&robot};
  FakeOperator surgeon{kTarget_V};
  Approver approver{key, std::chrono::seconds(10)};
  NavigationDevices devices() { return {microscope, robot, surgeon, approver, nullptr}; }
  // One navigation of a new session on these devices.
  NavigationRecord Navigate(const NavigationOptions& options = AirOptions(), const std::string& detail = "") {
    return MakeSession(options)->Navigate(devices(), detail);
  }
};

std::string Joined(const std::vector<std::string>& lines) {
  std::string text;
  for (const auto& line : lines) text += line + "\n";
  return text;
}

bool Contains(const std::vector<std::string>& lines, const std::string& part) {
  return std::any_of(lines.begin(), lines.end(),
                     [&](const std::string& l) { return l.find(part) != std::string::npos; });
}

TEST_CASE("NavigationSession navigates through the stops at J and before contact, and verifies") {
  Bench bench;
  const NavigationRecord record = bench.Navigate(AirOptions(), "fake bench");
  INFO(Joined(record.log));
  REQUIRE(record.ok);
  CHECK(record.failure.empty());
  CHECK(record.verified);
  CHECK(record.replanned);
  CHECK(record.replanned_before_contact);
  // t_A, t_B from J (to the stop before contact), the insertion; a corrective step at most.
  REQUIRE(bench.surgeon.stages.size() >= 3);
  CHECK(bench.surgeon.stages[0] == PlanStage::kTransfer);
  CHECK(bench.surgeon.stages[1] == PlanStage::kApproachAtJ);
  CHECK(bench.surgeon.stages[2] == PlanStage::kInsertionBeforeContact);
  CHECK(record.plans_sent.size() == bench.surgeon.stages.size());
  CHECK(bench.robot.executed == static_cast<int>(record.plans_sent.size()));
  CHECK(record.plans_sent == std::vector<std::uint64_t>(bench.approver.signed_plan_ids().begin(),
                                                        bench.approver.signed_plan_ids().end()));
  CHECK(bench.robot.aborts.empty());
  CHECK(Contains(record.log, "workflow plan 0: idle -> acquire on start (fake bench)"));
  CHECK(Contains(record.log, "execute -> replan on stage_done"));
  CHECK(Contains(record.log, "t_B planned again from the tip at J"));
  CHECK(Contains(record.log, "the insertion planned again from the tip before contact"));
  CHECK(Contains(record.log, "-> done on within_tolerance"));
  // The needle reached the target: the fakes' robot is exact, so what is left is the pose pipeline's
  // tip bias on the round synthetic needle (up to one radius, 40 um, tests/host/needle_pose_test.cc).
  const double error_um = (bench.robot.TrueTip_V() - kTarget_V).norm();
  CAPTURE(error_um);
  CHECK(error_um < 45.0);
  CHECK(record.estimated_error_um >= 0.0);
  CHECK(record.estimated_error_um < 45.0);
  CHECK(record.verify_tip_sigma_um > 0.0);
  // Retraction goes back through the end of t_A (where the re-planned t_B started) and the start.
  REQUIRE(record.retract_R_um.size() == 2);
  CHECK((record.retract_R_um[0] - Eigen::Vector3d(2000.0, -3000.0, 1500.0)).norm() < 1e-9);
  CHECK(record.timing.pose_ms > 0.0);
  CHECK(record.timing.execution_ms > 0.0);
}

// Records when the robot came to rest, and where the fake robot's true tip was then.
class RestRecorder final : public NavigationObserver {
 public:
  explicit RestRecorder(const FakeRobot* robot) : robot_(robot) {}
  void OnMotionDone(NavigationMotion motion) override {
    motions.push_back(motion);
    tips_V.push_back(robot_->TrueTip_V());
  }
  std::vector<NavigationMotion> motions;
  std::vector<Eigen::Vector3d> tips_V;

 private:
  const FakeRobot* robot_;
};

TEST_CASE("NavigationSession takes the corrective step and tells the observer when the robot is at rest") {
  NavigationOptions options = AirOptions();
  options.correction.threshold_um = 0.0;  // every verification asks for a corrective step
  options.correction.inserted_significance_chi2 = 0.0;
  Bench bench;
  RestRecorder recorder(&bench.robot);
  NavigationDevices devices = bench.devices();
  devices.observer = &recorder;
  const NavigationRecord record = MakeSession(options)->Navigate(devices);
  INFO(Joined(record.log));
  REQUIRE(record.ok);
  CHECK(record.correction_verdict == "correct");
  CHECK(record.corrected);
  REQUIRE(!bench.surgeon.stages.empty());
  CHECK(bench.surgeon.stages.back() == PlanStage::kCorrectiveStep);
  CHECK(Contains(record.log, "verify -> correct on correction_needed"));
  CHECK(Contains(record.log, "verify -> done on within_tolerance (after the corrective step)"));
  // Once after the plan's last part, once after the corrective step; the robot moved in between.
  REQUIRE(recorder.motions ==
          std::vector<NavigationMotion>{NavigationMotion::kPlan, NavigationMotion::kCorrectiveStep});
  CHECK((recorder.tips_V[1] - bench.robot.TrueTip_V()).norm() < 1e-9);
  CHECK((recorder.tips_V[1] - recorder.tips_V[0]).norm() > 0.1);
}

TEST_CASE("NavigationSession with a single plan executes t_A and t_B as one plan") {
  NavigationOptions options = AirOptions();
  options.staged = false;
  Bench bench;
  const NavigationRecord record = bench.Navigate(options);
  INFO(Joined(record.log));
  REQUIRE(record.ok);
  REQUIRE(!bench.surgeon.stages.empty());
  CHECK(bench.surgeon.stages[0] == PlanStage::kPlan);
  CHECK(!record.replanned);
  CHECK(!Contains(record.log, "replan"));
  CHECK(bench.robot.received.front().segments_size() >= 2);
}

TEST_CASE("NavigationSession refuses when no volume comes, after the retries, with nothing sent") {
  NavigationOptions options = AirOptions();
  options.pose_retries = 2;
  Bench bench;
  bench.microscope.no_volume = true;
  const NavigationRecord record = bench.Navigate(options);
  INFO(Joined(record.log));
  CHECK(!record.ok);
  CHECK(record.failure == "pose: no volume: the microscope stopped");
  CHECK(bench.microscope.acquired == 3);
  CHECK(bench.surgeon.targets_asked == 0);
  CHECK(bench.robot.received.empty());
  CHECK(bench.robot.aborts.empty());  // nothing was moving
  CHECK(record.log.back().find("-> aborted on abort") != std::string::npos);
}

TEST_CASE("NavigationSession refuses when the pose fails in every volume of the retries") {
  NavigationOptions options = AirOptions();
  options.pose_retries = 1;
  Bench bench;
  bench.microscope.with_needle = false;
  const NavigationRecord record = bench.Navigate(options);
  INFO(Joined(record.log));
  CHECK(!record.ok);
  CHECK(record.failure.rfind("pose: ", 0) == 0);
  CHECK(bench.microscope.acquired == 2);
  CHECK(std::count_if(record.log.begin(), record.log.end(), [](const std::string& l) {
          return l.find("on pose_failed") != std::string::npos;
        }) == 2);
  CHECK(bench.surgeon.targets_asked == 0);
  CHECK(bench.robot.received.empty());
}

TEST_CASE("NavigationSession ends without asking for approval when the safety checks refuse the plan") {
  NavigationOptions options = AirOptions();
  options.safety.require_subretinal_target = true;  // the target lies in the retina, above the RPE band
  Bench bench;
  const NavigationRecord record = bench.Navigate(options);
  INFO(Joined(record.log));
  CHECK(!record.ok);
  CHECK(record.failure.rfind("plan refused: refused: ", 0) == 0);
  CHECK(Contains(record.log, "plan -> wait_for_target on plan_refused"));
  CHECK(bench.surgeon.stages.empty());
  CHECK(bench.approver.signed_plan_ids().empty());
  CHECK(bench.robot.received.empty());
}

TEST_CASE("NavigationSession never signs or sends a plan the operator rejected") {
  Bench bench;
  // t_A approved, the t_B planned again at J rejected.
  bench.surgeon.decisions = {testing::Approve(), testing::Reject("not this way")};
  const NavigationRecord record = bench.Navigate();
  INFO(Joined(record.log));
  CHECK(!record.ok);
  CHECK(record.failure.find("on rejected (operator did not approve: not this way)") != std::string::npos);
  REQUIRE(bench.surgeon.previews.size() == 2);
  const std::uint64_t rejected = bench.surgeon.previews[1].plan_id();
  CHECK(!bench.approver.signed_plan_ids().contains(rejected));
  REQUIRE(bench.robot.received.size() == 1);  // t_A only
  CHECK(bench.robot.received[0].plan_id() == bench.surgeon.previews[0].plan_id());
  CHECK(bench.robot.aborts.empty());
}

TEST_CASE("NavigationSession signs only the plan id the operator approved") {
  Bench bench;
  bench.surgeon.decisions = {testing::Approve(999)};
  const NavigationRecord record = bench.Navigate();
  INFO(Joined(record.log));
  CHECK(!record.ok);
  CHECK(record.failure.find("the operator approved plan 999, not plan 1 (t_A)") != std::string::npos);
  CHECK(bench.approver.signed_plan_ids().empty());
  CHECK(bench.robot.received.empty());
}

TEST_CASE("NavigationSession aborts the robot when an execution fails while it may be moving") {
  SUBCASE("a timeout: the plan may still be running") {
    Bench bench;
    bench.robot.fail_execution_at = 1;  // the approach from J
    const NavigationRecord record = bench.Navigate();
    INFO(Joined(record.log));
    CHECK(!record.ok);
    CHECK(record.failure.rfind("execution: ", 0) == 0);
    CHECK(Contains(record.log, "execute -> aborted on execution_failed (controller: timeout"));
    REQUIRE(bench.robot.aborts.size() == 1);
    CHECK(bench.robot.aborts[0].find("execution of plan") != std::string::npos);
    CHECK(record.aborts_sent == bench.robot.aborts);
    CHECK(bench.robot.received.size() == 2);
  }
  SUBCASE("a Reject: the plan never ran") {
    Bench bench;
    bench.robot.fail_execution_at = 0;
    bench.robot.fail_message = "controller: invalid: plan refused";
    bench.robot.fail_may_be_moving = false;
    const NavigationRecord record = bench.Navigate();
    INFO(Joined(record.log));
    CHECK(!record.ok);
    CHECK(record.failure.rfind("execution: ", 0) == 0);
    CHECK(bench.robot.aborts.empty());
    CHECK(bench.robot.received.size() == 1);
  }
}

TEST_CASE("NavigationSession aborts the navigation and the robot when the operator aborts in any state") {
  // The states a full navigation passes through, as the session asks the operator in each.
  std::vector<WorkflowState> visited;
  {
    NavigationOptions options = AirOptions();
    options.correction.threshold_um = 0.0;  // every verification asks for a corrective step
    options.correction.inserted_significance_chi2 = 0.0;
    Bench bench;
    const NavigationRecord record = bench.Navigate(options);
    INFO(Joined(record.log));
    REQUIRE(record.ok);
    visited = bench.surgeon.states_seen;
  }
  const std::set<WorkflowState> states(visited.begin(), visited.end());
  for (WorkflowState expected :
       {WorkflowState::kIdle, WorkflowState::kAcquire, WorkflowState::kEstimate,
        WorkflowState::kWaitForTarget, WorkflowState::kPlan, WorkflowState::kWaitForApproval,
        WorkflowState::kExecute, WorkflowState::kReplan, WorkflowState::kVerify, WorkflowState::kCorrect}) {
    CAPTURE(std::string(ioct::host::WorkflowStateName(expected)));
    CHECK(states.contains(expected));
  }
  for (WorkflowState state : states) {
    CAPTURE(std::string(ioct::host::WorkflowStateName(state)));
    NavigationOptions options = AirOptions();
    options.correction.threshold_um = 0.0;
    options.correction.inserted_significance_chi2 = 0.0;
    Bench bench;
    bench.surgeon.abort_in = state;
    const int plans_before = static_cast<int>(std::count(
        visited.begin(), std::find(visited.begin(), visited.end(), state), WorkflowState::kExecute));
    const NavigationRecord record = bench.Navigate(options);
    INFO(Joined(record.log));
    CHECK(!record.ok);
    CHECK(record.failure ==
          std::string("operator abort: surgeon in ") + ioct::host::WorkflowStateName(state));
    REQUIRE(bench.robot.aborts.size() == 1);
    CHECK(bench.robot.aborts[0] == record.failure);
    CHECK(record.log.back().find(std::string(ioct::host::WorkflowStateName(state)) +
                                 " -> aborted on abort") != std::string::npos);
    // Nothing moved after the abort: the plans sent are those of the states before it.
    CHECK(static_cast<int>(bench.robot.received.size()) == plans_before);
  }
}

TEST_CASE("NavigationSession aborts when the operator aborts at the target pick or at an approval") {
  SUBCASE("target pick") {
    Bench bench;
    bench.surgeon.abort_at_target = true;
    const NavigationRecord record = bench.Navigate();
    CHECK(record.failure == "operator abort: surgeon at the target pick");
    CHECK(bench.robot.aborts.size() == 1);
    CHECK(bench.robot.received.empty());
  }
  SUBCASE("the approval of t_B at J") {
    Bench bench;
    bench.surgeon.decisions = {testing::Approve(), testing::AbortWith("bleeding")};
    const NavigationRecord record = bench.Navigate();
    INFO(Joined(record.log));
    CHECK(record.failure == "operator abort: bleeding");
    CHECK(bench.robot.aborts == std::vector<std::string>{"operator abort: bleeding"});
    CHECK(bench.robot.received.size() == 1);
    CHECK(bench.approver.signed_plan_ids().size() == 1);
  }
}

TEST_CASE("NavigationSession never reuses a plan id, also over several navigations") {
  auto session = MakeSession();
  session->set_next_plan_id(40);
  std::set<std::uint64_t> ids;
  ioct::proto::ApprovalKey key = ioct::proto::ApprovalKey::Generate();
  Approver approver(key, std::chrono::seconds(10));
  for (int navigation = 0; navigation < 2; ++navigation) {
    FakeRobot robot(key, testing::FakeX_VR(kStart_V));
    FakeMicroscope microscope(&robot);
    FakeOperator surgeon(kTarget_V);
    const NavigationRecord record = session->Navigate({microscope, robot, surgeon, approver, nullptr});
    INFO(Joined(record.log));
    REQUIRE(record.ok);
    for (const ioct::v1::Plan& plan : robot.received) {
      CHECK(plan.plan_id() >= 40);
      CHECK(ids.insert(plan.plan_id()).second);
    }
  }
  CHECK(ids.size() >= 6);
  CHECK(session->next_plan_id() > *ids.rbegin());
}

TEST_CASE("NavigationSession rejects invalid options and missing components") {
  NavigationOptions options = AirOptions();
  options.volumes_at_rest = 0;
  CHECK_THROWS_AS(MakeSession(options), std::invalid_argument);
  options = AirOptions();
  options.robot_motion_sigma_um = -1.0;
  CHECK_THROWS_AS(MakeSession(options), std::invalid_argument);
  options = AirOptions();
  options.max_corrections = 11;
  CHECK_THROWS_AS(MakeSession(options), std::invalid_argument);
  CHECK_THROWS_AS(NavigationSession(nullptr, std::make_unique<ioct::host::LayerProbe>(nullptr), AirOptions()),
                  std::invalid_argument);
  auto session = MakeSession();
  CHECK_THROWS_AS(session->set_tip_offset_N_um(Eigen::Vector3d(std::nan(""), 0.0, 0.0)),
                  std::invalid_argument);
}

}  // namespace
}  // namespace ioct::host::service
