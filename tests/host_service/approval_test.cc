#include "ioct/host/service/approval.h"

#include <doctest/doctest.h>

#include "fake_devices.h"
#include "ioct/host/service/plan_stages.h"

namespace ioct::host::service {
namespace {

using testing::FakeOperator;
using testing::FakeRobot;

ioct::v1::Plan Jog(std::uint64_t id) {
  return StraightPlan(id, ioct::v1::PHASE_FREE_SPACE, {0.0, 0.0, 0.0}, {{100.0, 0.0, 0.0}}, 1000.0, 5000.0);
}

ioct::host::SafetyVerdict Refused() {
  ioct::host::SafetyVerdict verdict;
  verdict.refusals.push_back({});
  verdict.refusals.back().message = "target outside the retina";
  return verdict;
}

struct Fixture {
  ioct::proto::ApprovalKey key = ioct::proto::ApprovalKey::Generate();
  FakeRobot robot{key, Eigen::Isometry3d::Identity()};
  FakeOperator surgeon{Eigen::Vector3d::Zero()};
  Approver approver{key, std::chrono::seconds(10)};
};

TEST_CASE("Approver signs a plan only when the operator approves that plan's id") {
  Fixture f;
  ioct::v1::Plan plan = Jog(5);
  const ApprovalResult approved = f.approver.Seek(f.surgeon, f.robot, PlanStage::kJog, {}, &plan);
  REQUIRE(approved.approved());
  CHECK(ioct::proto::VerifyApprovalToken(plan, f.key).ok());
  CHECK(plan.approval_nonce() == FakeRobot::kNonce);
  CHECK(plan.approval_expires_controller_ns() == 1'000'000'000 + 10'000'000'000LL);
  REQUIRE(f.surgeon.stages.size() == 1);
  CHECK(f.surgeon.stages[0] == PlanStage::kJog);
  CHECK(f.approver.signed_plan_ids() == std::set<std::uint64_t>{5});

  SUBCASE("rejected: left unsigned") {
    f.surgeon.decisions = {testing::Reject()};
    ioct::v1::Plan other = Jog(6);
    const ApprovalResult result = f.approver.Seek(f.surgeon, f.robot, PlanStage::kRetract, {}, &other);
    CHECK(result.kind == ApprovalResult::Kind::kRejected);
    CHECK(result.reason == "operator rejected plan 6 (retract)");
    CHECK(other.approval_token().empty());
    CHECK(!ioct::proto::VerifyApprovalToken(other, f.key).ok());
  }
  SUBCASE("approved for another id: left unsigned") {
    f.surgeon.decisions = {testing::Approve(5)};
    ioct::v1::Plan other = Jog(6);
    const ApprovalResult result = f.approver.Seek(f.surgeon, f.robot, PlanStage::kJog, {}, &other);
    CHECK(result.kind == ApprovalResult::Kind::kRejected);
    CHECK(result.reason.find("approved plan 5, not plan 6") != std::string::npos);
    CHECK(other.approval_token().empty());
  }
  SUBCASE("aborted") {
    f.surgeon.decisions = {testing::AbortWith("patient moved")};
    ioct::v1::Plan other = Jog(6);
    const ApprovalResult result = f.approver.Seek(f.surgeon, f.robot, PlanStage::kJog, {}, &other);
    CHECK(result.kind == ApprovalResult::Kind::kAborted);
    CHECK(result.reason == "patient moved");
    CHECK(other.approval_token().empty());
  }
  SUBCASE("an id approved before: refused without asking") {
    ioct::v1::Plan again = Jog(5);
    const ApprovalResult result = f.approver.Seek(f.surgeon, f.robot, PlanStage::kJog, {}, &again);
    CHECK(result.kind == ApprovalResult::Kind::kRejected);
    CHECK(result.reason.find("was approved before") != std::string::npos);
    CHECK(f.surgeon.stages.size() == 1);
    CHECK(again.approval_token().empty());
  }
}

TEST_CASE("Approver refuses without asking a plan the safety checks refused, an empty plan and id 0") {
  Fixture f;
  ioct::v1::Plan refused = Jog(7);
  CHECK(f.approver.Seek(f.surgeon, f.robot, PlanStage::kPlan, Refused(), &refused)
            .reason.find("refused by the safety checks") != std::string::npos);
  ioct::v1::Plan empty =
      StraightPlan(8, ioct::v1::PHASE_RETRACT, {0.0, 0.0, 0.0}, {{0.1, 0.0, 0.0}}, 1000.0, 5000.0);
  CHECK(empty.segments_size() == 0);
  CHECK(f.approver.Seek(f.surgeon, f.robot, PlanStage::kRetract, {}, &empty).reason.find("no segments") !=
        std::string::npos);
  ioct::v1::Plan zero = Jog(0);
  CHECK(f.approver.Seek(f.surgeon, f.robot, PlanStage::kJog, {}, &zero).reason.find("plan id 0") !=
        std::string::npos);
  CHECK(f.surgeon.stages.empty());
  CHECK(f.approver.signed_plan_ids().empty());
  CHECK_THROWS_AS(Approver(f.key, std::chrono::seconds(0)), std::invalid_argument);
  CHECK_THROWS_AS(Approver(f.key, std::chrono::seconds(61)), std::invalid_argument);
}

TEST_CASE("Approver clears a token the plan carried before it asks") {
  Fixture f;
  ioct::v1::Plan plan = Jog(9);
  plan.set_approval_token("forged");
  f.surgeon.decisions = {testing::Reject()};
  (void)f.approver.Seek(f.surgeon, f.robot, PlanStage::kJog, {}, &plan);
  CHECK(plan.approval_token().empty());
}

}  // namespace
}  // namespace ioct::host::service
