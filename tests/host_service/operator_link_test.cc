#include "ioct/host/service/operator_link.h"

#include <doctest/doctest.h>

#include "ioct/host/operator_script.h"
#include "ioct/host/service/plan_stages.h"

namespace ioct::host::service {
namespace {

ScriptedOperatorLink Link(const nlohmann::json& actions) {
  return ScriptedOperatorLink(ioct::host::ParseOperatorScript({{"actions", actions}}), {1.0, 1.38});
}

TEST_CASE("ScriptedOperatorLink plays targets, approvals, rejections and aborts in order") {
  ScriptedOperatorLink link = Link({{{"target", {{"x_um", 100.0}, {"y_um", 200.0}, {"z_um", 300.0}}}},
                                    {{"approve", true}},
                                    {{"approve", false}},
                                    {{"abort", "bleeding"}}});
  const ioct::host::NeedlePose pose;
  const ioct::host::Volume volume;
  CHECK(!link.AbortRequested(ioct::host::WorkflowState::kWaitForTarget));  // a target is next
  const TargetDecision target = link.PickTarget({pose, volume});
  REQUIRE(target.kind == TargetDecision::Kind::kTarget);
  CHECK(target.p_VT_um == Eigen::Vector3d(100.0, 200.0, 300.0));
  const ioct::v1::Plan plan =
      StraightPlan(12, ioct::v1::PHASE_FREE_SPACE, {0.0, 0.0, 0.0}, {{10.0, 0.0, 0.0}}, 1000.0, 5000.0);
  const ioct::host::SafetyVerdict accepted;
  const OperatorDecision approve = link.Decide({plan, accepted, PlanStage::kTransfer});
  CHECK(approve.kind == OperatorDecision::Kind::kApprove);
  CHECK(approve.plan_id == 12);
  CHECK(link.Decide({plan, accepted, PlanStage::kApproachAtJ}).kind == OperatorDecision::Kind::kReject);
  CHECK(link.remaining() == 1);
  CHECK(link.AbortRequested(ioct::host::WorkflowState::kExecute) == std::optional<std::string>("bleeding"));
  CHECK(link.remaining() == 0);
  // Exhausted: no abort to take, a preview is rejected, a target pick aborts, each saying why.
  CHECK(!link.AbortRequested(ioct::host::WorkflowState::kVerify));
  const OperatorDecision none = link.Decide({plan, accepted, PlanStage::kCorrectiveStep});
  CHECK(none.kind == OperatorDecision::Kind::kReject);
  CHECK(none.reason.find("no action left for plan 12") != std::string::npos);
  CHECK(link.PickTarget({pose, volume}).kind == TargetDecision::Kind::kAbort);
}

TEST_CASE("ScriptedOperatorLink answers the wrong kind of action with a reject or an abort") {
  ScriptedOperatorLink link =
      Link({{{"approve", true}}, {{"target", {{"x_um", 1.0}, {"y_um", 2.0}, {"z_um", 3.0}}}}});
  const ioct::host::NeedlePose pose;
  const ioct::host::Volume volume;
  const TargetDecision target = link.PickTarget({pose, volume});
  CHECK(target.kind == TargetDecision::Kind::kAbort);
  CHECK(target.reason == "operator script: expected a target, found an approval");
  const ioct::v1::Plan plan;
  const OperatorDecision decision = link.Decide({plan, ioct::host::SafetyVerdict{}, PlanStage::kPlan});
  CHECK(decision.kind == OperatorDecision::Kind::kReject);
  CHECK(decision.reason == "operator script: expected an approval, found a target");
}

TEST_CASE("ScriptedOperatorLink cannot place a target above the RPE where no RPE was found") {
  ScriptedOperatorLink link = Link({{{"target", {{"x_um", 1.0}, {"y_um", 2.0}, {"above_rpe_um", 20.0}}}}});
  const ioct::host::NeedlePose pose;  // no layers
  const ioct::host::Volume volume;
  const TargetDecision target = link.PickTarget({pose, volume});
  CHECK(target.kind == TargetDecision::Kind::kAbort);
  CHECK(target.reason.find("no RPE found under it") != std::string::npos);
}

TEST_CASE("ScriptedOperatorLink places a target above the RPE the service finds through the point") {
  ScriptedOperatorLink link =
      Link({{{"target", {{"x_um", 1000.0}, {"y_um", 2000.0}, {"above_rpe_um", 20.0}}}},
            {{"target", {{"x_um", 1000.0}, {"y_um", 2000.0}, {"above_rpe_um", 20.0}}}}});
  const ioct::host::NeedlePose pose;  // its own slice has no layers
  const ioct::host::Volume volume;
  int probes = 0;
  Eigen::Vector2d probed_at = Eigen::Vector2d::Zero();
  const auto layers_through = [&](const Eigen::Vector2d& xy_V_um) {
    ++probes;
    probed_at = xy_V_um;
    ioct::host::LayerProfile profile;  // a slice along x through the point: ILM 600, RPE 900 um optical
    profile.origin_V_um = {xy_V_um.x() - 50.0, xy_V_um.y()};
    profile.column_spacing_um = 10.0;
    profile.ilm_depth_um.assign(11, 600.0);
    profile.rpe_depth_um.assign(11, 900.0);
    ioct::host::LayerMap layers;
    layers.Add(profile);
    return layers;
  };
  const TargetDecision target = link.PickTarget({pose, volume, layers_through});
  REQUIRE_MESSAGE(target.kind == TargetDecision::Kind::kTarget, target.reason);
  CHECK(probes == 1);
  CHECK(probed_at == Eigen::Vector2d(1000.0, 2000.0));
  // 20 um geometric above the RPE's inner edge, optical in tissue of index 1.38.
  CHECK(target.p_VT_um.x() == 1000.0);
  CHECK(target.p_VT_um.y() == 2000.0);
  CHECK(target.p_VT_um.z() == doctest::Approx(900.0 - 20.0 * 1.38));
  // A service whose probe finds no RPE there: no target, the reason said.
  const auto nothing = [](const Eigen::Vector2d&) { return ioct::host::LayerMap{}; };
  const TargetDecision refused = link.PickTarget({pose, volume, nothing});
  CHECK(refused.kind == TargetDecision::Kind::kAbort);
  CHECK(refused.reason.find("no RPE found under it") != std::string::npos);
}

TEST_CASE("PlanStageName gives each stage its stable name") {
  CHECK(std::string(PlanStageName(PlanStage::kPlan)) == "plan");
  CHECK(std::string(PlanStageName(PlanStage::kTransfer)) == "t_A");
  CHECK(std::string(PlanStageName(PlanStage::kApproachAtJ)) == "t_B_at_J");
  CHECK(std::string(PlanStageName(PlanStage::kInsertionBeforeContact)) == "insertion_before_contact");
  CHECK(std::string(PlanStageName(PlanStage::kCorrectiveStep)) == "corrective_step");
  CHECK(std::string(PlanStageName(PlanStage::kRetract)) == "retract");
  CHECK(std::string(PlanStageName(PlanStage::kJog)) == "jog");
}

}  // namespace
}  // namespace ioct::host::service
