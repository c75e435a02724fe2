#include "ioct/sim/scene_json.h"

#include <doctest/doctest.h>

namespace ioct::sim {

TEST_CASE("SceneToJson and ApplySceneJson round-trip every field") {
  const SceneParameters scene = RandomScene(SceneKind::kTissue, 11);
  SceneParameters read;
  ApplySceneJson(SceneToJson(scene), &read);
  CHECK(SceneToJson(read) == SceneToJson(scene));
  CHECK(read.needle.p_VN_um == scene.needle.p_VN_um);
  CHECK(read.retina.vessels.size() == scene.retina.vessels.size());
}

TEST_CASE("ApplySceneJson overrides named fields and keeps the others") {
  SceneParameters scene = RandomScene(SceneKind::kTissue, 2);
  const double bruch = scene.retina.bruch_depth_um;
  ApplySceneJson(nlohmann::json::parse(R"({"needle": {"theta_y_rad": 0.2, "p_VN_um": [100, 200, 800]},
                                           "imaging": {"speckle_model": "gamma", "sample_type": "uint16"}})"),
                 &scene);
  CHECK(scene.needle.theta_y_rad == 0.2);
  CHECK(scene.needle.p_VN_um.z() == 800.0);
  CHECK(scene.imaging.speckle_model == SpeckleModel::kGamma);
  CHECK(scene.imaging.sample_type == host::SampleType::kUint16);
  CHECK(scene.retina.bruch_depth_um == bruch);
}

TEST_CASE("ApplySceneJson rejects unknown keys, wrong types and out-of-range values by name") {
  SceneParameters scene;
  CHECK_THROWS_WITH_AS(ApplySceneJson(nlohmann::json::parse(R"({"needle": {"tip_um": [1, 2, 3]}})"), &scene),
                       doctest::Contains("needle.tip_um: unknown key"), std::invalid_argument);
  CHECK_THROWS_WITH_AS(
      ApplySceneJson(nlohmann::json::parse(R"({"retina": {"layers": [{"thick": 3}]}})"), &scene),
      doctest::Contains("retina.layers[0].thick: unknown key"), std::invalid_argument);
  CHECK_THROWS_WITH_AS(ApplySceneJson(nlohmann::json::parse(R"({"seed": "x"})"), &scene),
                       doctest::Contains("seed"), std::invalid_argument);
  CHECK_THROWS_WITH_AS(ApplySceneJson(nlohmann::json::parse(R"({"kind": "water"})"), &scene),
                       doctest::Contains("accepted air, tissue"), std::invalid_argument);
  CHECK_THROWS_WITH_AS(ApplySceneJson(nlohmann::json::parse(R"({"refractive_index": 3.0})"), &scene),
                       doctest::Contains("refractive_index"), std::invalid_argument);
}

}  // namespace ioct::sim
