#include "ioct/sim/needle_mount.h"

#include <doctest/doctest.h>

#include <cmath>
#include <stdexcept>

namespace ioct::sim {
namespace {

// The robot base upside down above the volume, turned 0.3 rad about z_V; the needle pitched 0.5 rad.
NeedleMount TiltedMount() {
  NeedleMount mount;
  mount.X_VR.linear() =
      (Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitY()))
          .toRotationMatrix();
  mount.X_VR.translation() = Eigen::Vector3d(-500.0, 1500.0, 3000.0);
  mount.needle_direction_R = Eigen::Vector3d(0.0, std::cos(0.5), -std::sin(0.5));
  mount.axis_nodes = {3, 1, 2};
  return mount;
}

}  // namespace

TEST_CASE("NeedleMount round-trips through JSON and bad mounts are refused with the field named") {
  const NeedleMount mount = TiltedMount();
  mount.Validate();
  const NeedleMount back = NeedleMountFromJson(NeedleMountToJson(mount));
  CHECK(back.X_VR.matrix() == mount.X_VR.matrix());
  CHECK(back.needle_direction_R == mount.needle_direction_R);
  CHECK(back.axis_nodes == mount.axis_nodes);
  nlohmann::json bad = NeedleMountToJson(mount);
  bad["needle_direction_R"] = {0.0, 2.0, 0.0};
  CHECK_THROWS_WITH_AS(NeedleMountFromJson(bad), doctest::Contains("unit vector"), std::invalid_argument);
  bad = NeedleMountToJson(mount);
  bad["tip_um"] = 1;
  CHECK_THROWS_WITH_AS(NeedleMountFromJson(bad), doctest::Contains("tip_um: unknown key"),
                       std::invalid_argument);
  bad = NeedleMountToJson(mount);
  bad["axis_nodes"] = {1, 1, 3};
  CHECK_THROWS_WITH_AS(NeedleMountFromJson(bad), doctest::Contains("different"), std::invalid_argument);
  // Pointing up out of the eye (negative pitch in V) cannot be rendered.
  NeedleMount upward = mount;
  upward.needle_direction_R = -mount.needle_direction_R;
  CHECK_THROWS_WITH_AS(upward.Validate(), doctest::Contains("pitch"), std::invalid_argument);
}

TEST_CASE("NeedleMountFromJson refuses axis nodes that are not whole numbers from 1 to 127") {
  // Found by ioct-fuzz-needle-mount: 1e10 was cast to int (undefined behaviour, UBSan), 1.9 became node 1.
  for (const double node : {1e10, -1e10, 1.9, 0.5, 0.0, 128.0, -1.0}) {
    CAPTURE(node);
    nlohmann::json bad = NeedleMountToJson(TiltedMount());
    bad["axis_nodes"] = {node, 1, 2};
    CHECK_THROWS_WITH_AS(NeedleMountFromJson(bad), doctest::Contains("axis_nodes"), std::invalid_argument);
  }
  nlohmann::json whole = NeedleMountToJson(TiltedMount());
  whole["axis_nodes"] = {127.0, 1, 2};  // a whole number written as a float is still that node
  CHECK(NeedleMountFromJson(whole).axis_nodes == std::array<int, 3>{127, 1, 2});
}

}  // namespace ioct::sim
