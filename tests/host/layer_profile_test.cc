#include "ioct/host/layer_profile.h"

#include <doctest/doctest.h>

#include <cmath>
#include <stdexcept>

namespace ioct::host {
namespace {

LayerProfile RampProfile() {
  LayerProfile profile;
  profile.origin_V_um = {100.0, 0.0};
  profile.direction_V = {0.0, 1.0};
  profile.column_spacing_um = 10.0;
  for (int c = 0; c < 11; ++c) {
    profile.ilm_depth_um.push_back(500.0 + c);
    profile.rpe_depth_um.push_back(800.0 + 2 * c);
  }
  return profile;
}

TEST_CASE("LayerProfile interpolates depths linearly between columns") {
  const LayerProfile profile = RampProfile();
  CHECK(profile.ColumnOf({100.0, 25.0}) == doctest::Approx(2.5));
  CHECK(profile.DistanceFromLine({107.0, 25.0}) == doctest::Approx(7.0));
  const auto depths = profile.DepthsAtColumn(2.5);
  REQUIRE(depths.has_value());
  CHECK(depths->ilm_depth_um == doctest::Approx(502.5));
  CHECK(depths->rpe_depth_um == doctest::Approx(805.0));
  CHECK_FALSE(profile.DepthsAtColumn(-0.1).has_value());
  CHECK_FALSE(profile.DepthsAtColumn(10.1).has_value());
  CHECK(profile.DepthsAtColumn(10.0).has_value());
}

TEST_CASE("LayerProfile reports a missing layer next to the query and counts found columns") {
  LayerProfile profile = RampProfile();
  profile.rpe_depth_um[3] = std::nan("");
  CHECK_FALSE(profile.DepthsAtColumn(2.5).has_value());
  CHECK(profile.DepthsAtColumn(1.5).has_value());
  CHECK(profile.FoundFraction(3.0, 2.0) == doctest::Approx(4.0 / 5.0));
  CHECK(profile.FoundFraction(50.0, 2.0) == 0.0);
}

TEST_CASE("LayerMap answers from the nearest profile within the tolerance only") {
  LayerMap map(15.0);
  map.Add(RampProfile());
  LayerProfile other = RampProfile();
  other.origin_V_um = {120.0, 0.0};
  for (auto& z : other.ilm_depth_um) z = 400.0;
  map.Add(other);
  REQUIRE(map.DepthsAt({104.0, 50.0}).has_value());
  CHECK(map.DepthsAt({104.0, 50.0})->ilm_depth_um == doctest::Approx(505.0));
  CHECK(map.DepthsAt({117.0, 50.0})->ilm_depth_um == doctest::Approx(400.0));
  CHECK_FALSE(map.DepthsAt({160.0, 50.0}).has_value());
}

TEST_CASE("DropLayerSamplesOnNeedle drops the needle's reflection along its shaft and nothing else") {
  // A profile along +x, 10 um columns; a needle along +x descending 0.4 rad with its tip at x = 500 um.
  LayerProfile profile;
  profile.origin_V_um = {0.0, 100.0};
  profile.direction_V = {1.0, 0.0};
  profile.column_spacing_um = 10.0;
  const Eigen::Vector3d tip(500.0, 100.0, 800.0);
  const Eigen::Vector3d direction(std::cos(0.4), 0.0, std::sin(0.4));
  const double slope = std::tan(0.4);
  for (int c = 0; c < 100; ++c) {
    const double x = 10.0 * c;
    profile.ilm_depth_um.push_back(800.0 + (x - 500.0) * slope + 20.0);  // 20 um under the axis: the needle
    profile.rpe_depth_um.push_back(1300.0);                              // far below it: a real RPE
  }
  LayerProfile along = profile;
  const int dropped = DropLayerSamplesOnNeedle(tip, direction, 90.0, &along);
  CHECK(dropped == 54);  // columns 0..53: the shaft and up to 30 um beyond the tip
  CHECK(std::isnan(along.ilm_depth_um[0]));
  CHECK(std::isnan(along.ilm_depth_um[53]));
  CHECK(std::isfinite(along.ilm_depth_um[54]));  // 40 um ahead of the tip
  for (double rpe : along.rpe_depth_um) CHECK(std::isfinite(rpe));
  // With a narrow band below the axis, a layer 40 um under it stays (the 20 um one still goes).
  LayerProfile under = profile;
  for (int c = 0; c < 100; ++c) under.rpe_depth_um[c] = 800.0 + (10.0 * c - 500.0) * slope + 40.0;
  LayerProfile under_wide = under;
  CHECK(DropLayerSamplesOnNeedle(tip, direction, 90.0, &under, 30.0) == 54);  // the ILMs only
  for (double rpe : under.rpe_depth_um) CHECK(std::isfinite(rpe));
  CHECK(DropLayerSamplesOnNeedle(tip, direction, 90.0, &under_wide) == 108);  // both, as before
  // A parallel profile 150 um to the side does not see the needle.
  LayerProfile beside = profile;
  beside.origin_V_um.y() += 150.0;
  CHECK(DropLayerSamplesOnNeedle(tip, direction, 90.0, &beside) == 0);
  // A vertical needle has no shaft along a lateral line.
  CHECK(DropLayerSamplesOnNeedle(tip, Eigen::Vector3d::UnitZ(), 90.0, &beside) == 0);
}

TEST_CASE("LayerProfile and LayerMap reject invalid configuration with the field name") {
  LayerProfile profile = RampProfile();
  profile.direction_V = {1.0, 1.0};
  CHECK_THROWS_WITH_AS(profile.Validate(), doctest::Contains("direction_V"), std::invalid_argument);
  profile = RampProfile();
  profile.rpe_depth_um.pop_back();
  CHECK_THROWS_WITH_AS(profile.Validate(), doctest::Contains("rpe_depth_um"), std::invalid_argument);
  CHECK_THROWS_AS(LayerMap(0.0), std::invalid_argument);
}

}  // namespace
}  // namespace ioct::host
