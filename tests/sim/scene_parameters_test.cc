#include "ioct/sim/scene_parameters.h"

#include <doctest/doctest.h>

#include <cmath>
#include <numbers>
#include <string>

#include "sim_test_scenes.h"

namespace ioct::sim {

TEST_CASE("SceneParameters::Validate names the field and the accepted range") {
  SceneParameters scene;
  scene.needle.theta_y_rad = 1.0;
  try {
    scene.Validate();
    FAIL("expected an exception");
  } catch (const std::invalid_argument& error) {
    const std::string what = error.what();
    CHECK(what.find("needle.theta_y_rad") != std::string::npos);
    CHECK(what.find("45 deg") != std::string::npos);
  }
  scene = {};
  scene.imaging.speckle_looks = 9;
  CHECK_THROWS_WITH_AS(scene.Validate(), doctest::Contains("imaging.speckle_looks"), std::invalid_argument);
  scene = {};
  scene.kind = SceneKind::kAir;
  scene.vitreous.present = true;
  CHECK_THROWS_WITH_AS(scene.Validate(), doctest::Contains("vitreous.present"), std::invalid_argument);
  scene = {};
  scene.geometry.bscan_count = 0;
  CHECK_THROWS_WITH_AS(scene.Validate(), doctest::Contains("bscan_count"), std::invalid_argument);
}

TEST_CASE("RandomScene is deterministic, valid and spans the pitch range and contact states") {
  int touching = 0, inserted = 0, above = 0, glass = 0;
  double max_pitch = 0.0;
  for (std::uint64_t seed = 1; seed <= 200; ++seed) {
    const SceneParameters a = RandomScene(SceneKind::kTissue, seed);
    const SceneParameters b = RandomScene(SceneKind::kTissue, seed);
    CHECK(a.needle.p_VN_um == b.needle.p_VN_um);
    CHECK(a.needle.theta_z_rad == b.needle.theta_z_rad);
    CHECK_NOTHROW(a.Validate());
    CHECK(a.vitreous.present);
    max_pitch = std::max(max_pitch, a.needle.theta_y_rad);
    CHECK(a.needle.theta_y_rad <= std::numbers::pi / 4.0);
    glass += a.needle.kind == NeedleKind::kGlass;
    if (a.needle.punctured) {
      ++inserted;
    } else if (a.needle.p_VN_um.z() > a.retina.bruch_depth_um - 400.0) {
      ++touching;
    } else {
      ++above;
    }
    const SceneParameters air = RandomScene(SceneKind::kAir, seed);
    CHECK_FALSE(air.vitreous.present);
  }
  CHECK(max_pitch > 0.7);
  CHECK(inserted > 20);
  CHECK(touching > 20);
  CHECK(above > 20);
  CHECK(glass > 10);
  CHECK(RandomScene(SceneKind::kAir, 3, testing::SmallGeometry()).geometry == testing::SmallGeometry());
}

TEST_CASE("NeedleDirection follows the documented angle convention") {
  const Eigen::Vector3d along_y = NeedleDirection(0.0, 0.0);
  CHECK(along_y.y() == doctest::Approx(1.0));
  const Eigen::Vector3d along_x = NeedleDirection(std::numbers::pi / 2.0, 0.0);
  CHECK(along_x.x() == doctest::Approx(1.0));
  const Eigen::Vector3d down = NeedleDirection(0.0, std::numbers::pi / 4.0);
  CHECK(down.z() == doctest::Approx(std::sqrt(0.5)));
  CHECK(down.norm() == doctest::Approx(1.0));
}

}  // namespace ioct::sim
