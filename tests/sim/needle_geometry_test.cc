#include "ioct/sim/needle_geometry.h"

#include <doctest/doctest.h>

#include "ioct/sim/random_streams.h"

namespace ioct::sim {

TEST_CASE("NeedleGeometry's tip is the innermost point of the solid for random poses") {
  Xoshiro256 random(3, RandomEffect::kScene, 9);
  for (int trial = 0; trial < 20; ++trial) {
    NeedleParameters p;
    p.p_VN_um = {random.Uniform(0, 2500), random.Uniform(0, 2500), random.Uniform(200, 2000)};
    p.theta_z_rad = random.Uniform(-3.14, 3.14);
    p.theta_y_rad = random.Uniform(0.0, 0.78);
    p.bevel_roll_rad = random.Uniform(-0.5, 0.5);
    const NeedleGeometry needle(p);
    CHECK(needle.Contains(p.p_VN_um));
    const Eigen::Vector3d d = needle.direction();
    double best = -1e30;
    for (int n = 0; n < 20000; ++n) {
      const Eigen::Vector3d q = p.p_VN_um + Eigen::Vector3d(random.Uniform(-80, 80), random.Uniform(-80, 80),
                                                            random.Uniform(-80, 80));
      if (needle.Contains(q)) best = std::max(best, (q - p.p_VN_um).dot(d));
    }
    CHECK(best <= 1e-6);
  }
}

TEST_CASE("NeedleGeometry::Intersect agrees with Contains along the ray") {
  NeedleParameters p;
  p.p_VN_um = {1000.0, 1000.0, 800.0};
  p.theta_z_rad = 0.4;
  p.theta_y_rad = 0.3;
  const NeedleGeometry needle(p);
  int hits = 0;
  for (double x = 850.0; x <= 1150.0; x += 7.0) {
    for (double y = 500.0; y <= 1100.0; y += 11.0) {
      const NeedleHit hit = needle.Intersect(x, y);
      int inside = 0;
      double first = 0.0, last = 0.0;
      for (double z = 500.0; z <= 1100.0; z += 0.25) {
        if (needle.Contains({x, y, z})) {
          if (!inside++) first = z;
          last = z;
        }
      }
      CHECK(hit.hit == (inside > 0));
      if (hit.hit && inside > 4) {
        ++hits;
        CHECK(std::abs(hit.enter_um - first) <= 0.3);
        CHECK(std::abs(hit.exit_um - last) <= 0.3);
      }
    }
  }
  CHECK(hits > 50);
}

TEST_CASE(
    "A horizontal needle's shaft is one outer diameter thick on its axis, with normal incidence on top") {
  NeedleParameters p;
  p.p_VN_um = {0.0, 0.0, 1000.0};
  p.theta_z_rad = 0.0;
  p.theta_y_rad = 0.0;
  const NeedleGeometry needle(p);
  // The axis is one radius above the tip (bevel up), far behind the bevel.
  const NeedleHit hit = needle.Intersect(0.0, -1000.0);
  REQUIRE(hit.hit);
  CHECK(hit.exit_um - hit.enter_um == doctest::Approx(p.outer_diameter_um));
  CHECK(hit.exit_um == doctest::Approx(1000.0));
  CHECK(hit.entry_cos_incidence == doctest::Approx(1.0));
  CHECK_FALSE(needle.Intersect(60.0, -1000.0).hit);
  CHECK_FALSE(needle.Intersect(0.0, 10.0).hit);
}

}  // namespace ioct::sim
