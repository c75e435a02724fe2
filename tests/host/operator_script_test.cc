#include "ioct/host/operator_script.h"

#include <doctest/doctest.h>

#include <stdexcept>

namespace ioct::host {
namespace {

TEST_CASE("ParseOperatorScript reads targets, approvals, rejections and aborts in order") {
  const auto script = nlohmann::json::parse(R"({"actions": [
      {"target": {"x_um": 1300, "y_um": 1400, "z_um": 900}},
      {"approve": false},
      {"target": {"x_um": 1200, "y_um": 1000, "above_rpe_um": 15}},
      {"approve": true},
      {"abort": "bleeding"}]})");
  ScriptedOperator player(ParseOperatorScript(script));
  CHECK(player.remaining() == 5);
  auto first = player.Next();
  REQUIRE(first);
  CHECK(first->kind == OperatorAction::Kind::kTarget);
  CHECK(*first->target_z_V_um == 900.0);
  CHECK(player.Next()->kind == OperatorAction::Kind::kReject);
  CHECK(*player.Next()->above_rpe_um == 15.0);
  CHECK(player.Next()->kind == OperatorAction::Kind::kApprove);
  CHECK(player.Next()->reason == "bleeding");
  CHECK_FALSE(player.Next().has_value());
}

TEST_CASE("ResolveTarget converts a geometric height above the RPE into optical depth") {
  LayerProfile profile;
  profile.origin_V_um = {1200.0, 0.0};
  profile.direction_V = {0.0, 1.0};
  profile.column_spacing_um = 10.0;
  profile.ilm_depth_um.assign(200, 600.0);
  profile.rpe_depth_um.assign(200, 900.0);
  LayerMap layers(15.0);
  layers.Add(profile);
  OperatorAction action;
  action.kind = OperatorAction::Kind::kTarget;
  action.target_xy_V_um = {1200.0, 1000.0};
  action.above_rpe_um = 15.0;
  const RefractionOptions refraction{1.0, 1.38};
  const auto target = ResolveTarget(action, layers, refraction);
  REQUIRE(target);
  CHECK(target->z() == doctest::Approx(900.0 - 15.0 * 1.38));
  action.target_xy_V_um = {1500.0, 1000.0};  // no profile there
  CHECK_FALSE(ResolveTarget(action, layers, refraction).has_value());
}

TEST_CASE("ParseOperatorScript names the action and key it cannot accept") {
  CHECK_THROWS_WITH_AS(ParseOperatorScript(nlohmann::json::parse(R"({"steps": []})")),
                       doctest::Contains("\"actions\""), std::invalid_argument);
  CHECK_THROWS_WITH_AS(ParseOperatorScript(nlohmann::json::parse(R"({"actions": [{"approve": true},
                         {"target": {"x_um": 1, "y_um": 2}}]})")),
                       doctest::Contains("action 1"), std::invalid_argument);
  CHECK_THROWS_WITH_AS(ParseOperatorScript(nlohmann::json::parse(R"({"actions": [{"approve": "yes"}]})")),
                       doctest::Contains("true or false"), std::invalid_argument);
  CHECK_THROWS_WITH_AS(ParseOperatorScript(nlohmann::json::parse(R"({"actions": [{"jump": 1}]})")),
                       doctest::Contains("unknown action jump"), std::invalid_argument);
}

}  // namespace
}  // namespace ioct::host
