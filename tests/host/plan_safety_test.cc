#include "ioct/host/plan_safety.h"

#include <doctest/doctest.h>

#include <cmath>

namespace ioct::host {
namespace {

constexpr double kTiltRad = 0.3;

struct Scene {
  LayerMap layers{15.0};
  PlanningRequest request;
  PlannerOptions planner;
  PlanSafetyOptions safety;
  Scene() {
    LayerProfile profile;
    profile.origin_V_um = {700.0, 0.0};
    profile.direction_V = {0.0, 1.0};
    profile.column_spacing_um = 10.0;
    profile.ilm_depth_um.assign(300, 500.0);
    profile.rpe_depth_um.assign(300, 800.0);
    layers.Add(profile);
    request.plan_id = 3;
    request.needle.p_VN = {500.0, 500.0, 300.0};
    request.needle.direction_V = {0.0, std::cos(kTiltRad), std::sin(kTiltRad)};
    request.needle.quality = 0.9;
    request.p_VT = {700.0, 1500.0, 760.0};
    request.layers = &layers;
  }
  SafetyVerdict Check() const {
    const PlanningResult planned = PlanTrajectory(request, planner);
    return CheckPlanSafety(request, planned, planner, safety);
  }
};

TEST_CASE("CheckPlanSafety accepts a subretinal target above the RPE margin") {
  const Scene scene;
  const SafetyVerdict verdict = scene.Check();
  CHECK_MESSAGE(verdict.accepted(), verdict.Summary());
  CHECK(verdict.Summary() == "accepted");
}

TEST_CASE("CheckPlanSafety refuses a target above the ILM or below the RPE") {
  Scene scene;
  scene.request.p_VT.z() = 450.0;
  CHECK(scene.Check().Has(RefusalCode::kTargetNotSubretinal));
  scene.request.p_VT.z() = 820.0;
  const SafetyVerdict verdict = scene.Check();
  CHECK(verdict.Has(RefusalCode::kTargetNotSubretinal));
  CHECK(verdict.Summary().find("not between the ILM") != std::string::npos);
}

TEST_CASE("CheckPlanSafety refuses a target closer to the RPE than the geometric margin") {
  Scene scene;
  // 10 um optical above the RPE is 7.2 um geometric: inside the default 10 um margin.
  scene.request.p_VT.z() = 790.0;
  CHECK(scene.Check().Has(RefusalCode::kTooCloseToRpe));
  // 15 um optical is 10.9 um geometric: outside it.
  scene.request.p_VT.z() = 785.0;
  CHECK_FALSE(scene.Check().Has(RefusalCode::kTooCloseToRpe));
  scene.safety.rpe_margin_um = 20.0;
  CHECK(scene.Check().Has(RefusalCode::kTooCloseToRpe));
}

TEST_CASE("CheckPlanSafety refuses a low-quality needle pose") {
  Scene scene;
  scene.request.needle.quality = 0.2;
  const SafetyVerdict verdict = scene.Check();
  CHECK(verdict.Has(RefusalCode::kLowPoseQuality));
  CHECK(verdict.refusals.size() == 1);
}

TEST_CASE("CheckPlanSafety refuses a plan from a tip whose uncertainty exceeds the limit") {
  Scene scene;
  // 10 um per axis: 95 % semi-axis sqrt(7.815) x 10 = 28 um, inside the default 60 um.
  scene.request.needle.tip_covariance_um2 = 100.0 * Eigen::Matrix3d::Identity();
  CHECK_FALSE(scene.Check().Has(RefusalCode::kUncertainTip));
  // 30 um along one axis: 84 um.
  scene.request.needle.tip_covariance_um2(1, 1) = 900.0;
  const SafetyVerdict verdict = scene.Check();
  REQUIRE(verdict.Has(RefusalCode::kUncertainTip));
  CHECK(verdict.Summary().find("uncertain-tip") != std::string::npos);
  CHECK(verdict.Summary().find("83.") != std::string::npos);  // the measured semi-axis, um
  // An unknown covariance (all zero) is not checked.
  scene.request.needle.tip_covariance_um2.setZero();
  CHECK_FALSE(scene.Check().Has(RefusalCode::kUncertainTip));
}

TEST_CASE("CheckPlanSafety refuses when the layers near the target were mostly not found") {
  Scene scene;
  LayerProfile sparse = scene.layers.profiles()[0];
  for (std::size_t c = 0; c < sparse.column_count(); c += 2) sparse.rpe_depth_um[c] = std::nan("");
  LayerMap layers(15.0);
  layers.Add(sparse);
  scene.request.layers = &layers;
  CHECK(scene.Check().Has(RefusalCode::kLowLayerQuality));
  LayerMap empty(15.0);
  scene.request.layers = &empty;
  CHECK(scene.Check().Has(RefusalCode::kLowLayerQuality));
  // An air scene does not require layers at all.
  scene.safety.require_subretinal_target = false;
  CHECK(scene.Check().accepted());
}

TEST_CASE("CheckPlanSafety refuses a lateral move t_A that would touch the tissue") {
  Scene scene;
  // The tip 10 um above the ILM (optical 490 in air): t_A runs along the ILM under the target line.
  scene.request.needle.p_VN = {700.0, 400.0, 490.0};
  const SafetyVerdict verdict = scene.Check();
  CHECK(verdict.Has(RefusalCode::kFreeSpaceCrossesTissue));
  scene.safety.free_space_clearance_um = 5.0;
  CHECK_FALSE(scene.Check().Has(RefusalCode::kFreeSpaceCrossesTissue));
}

TEST_CASE("CheckPlanSafety refuses plans leaving the workspace or failing to plan") {
  Scene scene;
  scene.safety.workspace_max_R_um = {600.0, 10000.0, 10000.0};
  CHECK(scene.Check().Has(RefusalCode::kOutsideWorkspace));
  scene = Scene();
  scene.request.needle.direction_V = {0.0, 1.0, 0.0};
  const SafetyVerdict verdict = scene.Check();
  CHECK(verdict.Has(RefusalCode::kPlanningFailed));
  CHECK(verdict.Summary().find("needle-horizontal") != std::string::npos);
}

TEST_CASE("PlanSafetyOptions rejects an inverted workspace and a negative margin") {
  PlanSafetyOptions options;
  options.workspace_min_R_um.x() = 20000.0;
  CHECK_THROWS_WITH_AS(options.Validate(), doctest::Contains("workspace"), std::invalid_argument);
  options = PlanSafetyOptions();
  options.rpe_margin_um = -1.0;
  CHECK_THROWS_AS(options.Validate(), std::invalid_argument);
}

}  // namespace
}  // namespace ioct::host
