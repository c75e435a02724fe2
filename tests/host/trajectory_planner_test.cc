#include "ioct/host/trajectory_planner.h"

#include <doctest/doctest.h>

#include <cmath>
#include <random>

#include "ioct/proto/motion_validation.h"

namespace ioct::host {
namespace {

constexpr double kTiltRad = 0.3;

LayerMap FlatTissue(double x_um, double ilm_um, double rpe_um) {
  LayerProfile profile;
  profile.origin_V_um = {x_um, 0.0};
  profile.direction_V = {0.0, 1.0};
  profile.column_spacing_um = 10.0;
  profile.ilm_depth_um.assign(300, ilm_um);
  profile.rpe_depth_um.assign(300, rpe_um);
  LayerMap layers(15.0);
  layers.Add(profile);
  return layers;
}

PlanningRequest AirRequest() {
  PlanningRequest request;
  request.plan_id = 7;
  request.needle.p_VN = {500.0, 500.0, 300.0};
  request.needle.direction_V = {0.0, std::cos(kTiltRad), std::sin(kTiltRad)};
  request.p_VT = {700.0, 1500.0, 600.0};
  return request;
}

void CheckValidOnTheWire(ioct::v1::Plan plan) {
  plan.set_approval_token("test-token");
  const auto status = ioct::proto::ValidatePlan(plan);
  CHECK_MESSAGE(status.ok(), status.ToString());
}

TEST_CASE("PlanTrajectory puts J on the tip's horizontal plane and t_B along the needle in air") {
  const PlanningRequest request = AirRequest();
  const PlanningResult result = PlanTrajectory(request, {});
  REQUIRE_MESSAGE(result.ok(), result.message);
  const double back_um = 300.0 / std::tan(kTiltRad);
  CHECK((result.p_GJ - Eigen::Vector3d(700.0, 1500.0 - back_um, 300.0)).norm() < 1e-9);
  CHECK((result.t_A_G - Eigen::Vector3d(200.0, 1000.0 - back_um, 0.0)).norm() < 1e-9);
  CHECK((result.t_B_G - Eigen::Vector3d(0.0, back_um, 300.0)).norm() < 1e-9);
  CHECK(result.contact_arc_length_um < 0.0);
  REQUIRE(result.plan.segments_size() == 2);
  CHECK(result.plan.segments(0).phase() == ioct::v1::PHASE_FREE_SPACE);
  CHECK(result.plan.segments(1).phase() == ioct::v1::PHASE_APPROACH);
  CHECK(result.plan.segments(1).contact_arc_length_um() < 0.0);
  CHECK(result.plan.plan_id() == 7);
  CheckValidOnTheWire(result.plan);
}

TEST_CASE("PlanTrajectory corrects the target depth for refraction and finds the ILM contact") {
  PlanningRequest request = AirRequest();
  const LayerMap layers = FlatTissue(700.0, 500.0, 800.0);
  request.layers = &layers;
  request.p_VT = {700.0, 1500.0, 700.0};
  const PlannerOptions options;
  const PlanningResult result = PlanTrajectory(request, options);
  REQUIRE_MESSAGE(result.ok(), result.message);
  // 200 um of optical path below the ILM are 200 / 1.38 um of tissue.
  CHECK(result.p_GT.z() == doctest::Approx(500.0 + 200.0 / 1.38).epsilon(1e-12));
  // The needle (in air, direction unchanged) meets the ILM after 200 um of descent from J.
  CHECK(result.contact_arc_length_um == doctest::Approx(200.0 / std::sin(kTiltRad)).epsilon(1e-5));
  REQUIRE(result.plan.segments_size() == 3);
  const auto& approach = result.plan.segments(1);
  const auto& insertion = result.plan.segments(2);
  CHECK(approach.phase() == ioct::v1::PHASE_APPROACH);
  CHECK(insertion.phase() == ioct::v1::PHASE_INSERTION);
  CHECK(insertion.contact_arc_length_um() == doctest::Approx(options.contact_margin_um).epsilon(1e-5));
  CHECK(insertion.contact_speed_um_per_s() == options.insertion_speed_um_per_s);
  CHECK(approach.max_speed_um_per_s() == options.approach_speed_um_per_s);
  CHECK(result.plan.segments(0).max_speed_um_per_s() == options.free_space_speed_um_per_s);
  // Optical J for drawing lies above the tissue: unchanged depth.
  CHECK(result.p_VJ.z() == doctest::Approx(300.0));
  CheckValidOnTheWire(result.plan);
}

TEST_CASE("PlanTrajectory satisfies N + t_A + t_B = T for random poses, targets and registrations") {
  std::mt19937 rng(2024);
  std::uniform_real_distribution<double> lateral(0.0, 2500.0);
  std::uniform_real_distribution<double> tilt(0.1, 1.2);
  std::uniform_real_distribution<double> angle(-3.1, 3.1);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  int planned = 0;
  for (int trial = 0; trial < 300; ++trial) {
    PlanningRequest request;
    request.plan_id = static_cast<std::uint64_t>(trial + 1);
    const double theta = angle(rng);
    const double a = tilt(rng);
    request.needle.direction_V = {std::sin(theta) * std::cos(a), std::cos(theta) * std::cos(a), std::sin(a)};
    request.needle.p_VN = {lateral(rng), lateral(rng), 200.0 + 200.0 * unit(rng)};
    request.p_VT = {lateral(rng), lateral(rng), 900.0 + 300.0 * unit(rng)};
    const LayerMap layers = FlatTissue(request.p_VT.x(), 600.0, 1300.0);
    request.layers = &layers;
    Eigen::Affine3d T_RG = Eigen::Affine3d::Identity();
    T_RG.linear() =
        Eigen::AngleAxisd(angle(rng), Eigen::Vector3d(unit(rng), unit(rng), unit(rng)).normalized())
            .toRotationMatrix();
    T_RG.translation() = Eigen::Vector3d(1000.0 * unit(rng), 1000.0 * unit(rng), 1000.0 * unit(rng));
    request.T_RG = T_RG;
    const PlanningResult result = PlanTrajectory(request, {});
    REQUIRE_MESSAGE(result.ok(), result.message);
    ++planned;
    CHECK((result.p_GN + result.t_A_G + result.t_B_G - result.p_GT).norm() < 1e-6);
    CHECK(std::abs(result.t_A_G.z()) < 1e-9);
    CHECK(result.t_B_G.normalized().cross(result.direction_G).norm() < 1e-9);
    CHECK(result.t_B_G.dot(result.direction_G) > 0.0);
    const auto& last = result.plan.segments(result.plan.segments_size() - 1);
    CHECK((FromPoint3Um(last.end_r_um()) - T_RG * result.p_GT).norm() < 1e-6);
    CHECK((FromPoint3Um(result.plan.segments(0).start_r_um()) - T_RG * result.p_GN).norm() < 1e-6);
    CheckValidOnTheWire(result.plan);
  }
  CHECK(planned == 300);
}

TEST_CASE("PlanTrajectory refuses a horizontal needle, a target above the tip and a zero plan id") {
  PlanningRequest request = AirRequest();
  request.needle.direction_V = {0.0, 1.0, 0.0};
  CHECK(PlanTrajectory(request, {}).code == PlanningCode::kNeedleHorizontal);
  request = AirRequest();
  request.p_VT.z() = 100.0;
  const PlanningResult above = PlanTrajectory(request, {});
  CHECK(above.code == PlanningCode::kTargetNotAhead);
  CHECK(above.message.find("not deeper") != std::string::npos);
  request = AirRequest();
  request.plan_id = 0;
  CHECK(PlanTrajectory(request, {}).code == PlanningCode::kInvalidRequest);
  request = AirRequest();
  request.p_VT.x() = std::nan("");
  CHECK(PlanTrajectory(request, {}).code == PlanningCode::kInvalidRequest);
  PlannerOptions too_fast;
  too_fast.insertion_speed_um_per_s = 1e4;
  CHECK_THROWS_AS((void)PlanTrajectory(AirRequest(), too_fast), std::invalid_argument);
}

TEST_CASE("PlanCorrection moves straight to the target at insertion speed inside tissue") {
  PlanningRequest request = AirRequest();
  const LayerMap layers = FlatTissue(700.0, 500.0, 800.0);
  request.layers = &layers;
  request.needle.p_VN = {700.0, 1490.0, 690.0};
  request.p_VT = {700.0, 1500.0, 700.0};
  const PlannerOptions options;
  const PlanningResult result = PlanCorrection(request, options);
  REQUIRE_MESSAGE(result.ok(), result.message);
  REQUIRE(result.plan.segments_size() == 1);
  const auto& step = result.plan.segments(0);
  CHECK(step.phase() == ioct::v1::PHASE_INSERTION);
  CHECK(step.contact_arc_length_um() == doctest::Approx(0.0));
  CHECK(step.max_speed_um_per_s() == options.insertion_speed_um_per_s);
  CHECK((result.t_B_G - Eigen::Vector3d(0.0, 10.0, 10.0 / 1.38)).norm() < 1e-9);
  CheckValidOnTheWire(result.plan);
}

}  // namespace
}  // namespace ioct::host
