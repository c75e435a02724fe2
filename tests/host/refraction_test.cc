#include "ioct/host/refraction.h"

#include <doctest/doctest.h>

#include <random>
#include <stdexcept>

namespace ioct::host {
namespace {

LayerProfile FlatProfile(double ilm_um, double rpe_um, int columns) {
  LayerProfile profile;
  profile.origin_V_um = {0.0, 0.0};
  profile.direction_V = {0.0, 1.0};
  profile.column_spacing_um = 10.0;
  profile.ilm_depth_um.assign(static_cast<std::size_t>(columns), ilm_um);
  profile.rpe_depth_um.assign(static_cast<std::size_t>(columns), rpe_um);
  return profile;
}

TEST_CASE("GeometricDepthFromOptical divides only the part below the ILM by the tissue index") {
  const RefractionOptions air{1.0, 1.38};
  CHECK(GeometricDepthFromOptical(300.0, 500.0, air) == doctest::Approx(300.0));
  CHECK(GeometricDepthFromOptical(638.0, 500.0, air) == doctest::Approx(600.0));
  CHECK(GeometricDepthFromOptical(638.0, std::nullopt, air) == doctest::Approx(638.0));
  const RefractionOptions vitreous{1.38, 1.38};
  CHECK(GeometricDepthFromOptical(690.0, 500.0, vitreous) == doctest::Approx(500.0));
}

TEST_CASE("OpticalDepthFromGeometric inverts GeometricDepthFromOptical for random depths and indices") {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> depth(0.0, 3000.0);
  std::uniform_real_distribution<double> index(1.0, 1.6);
  for (int trial = 0; trial < 500; ++trial) {
    const RefractionOptions options{index(rng), index(rng)};
    const double ilm = depth(rng);
    const double z = depth(rng);
    const double g = GeometricDepthFromOptical(z, ilm, options);
    CHECK(OpticalDepthFromGeometric(g, ilm, options) == doctest::Approx(z).epsilon(1e-12));
  }
}

TEST_CASE("RefractionCorrection uses the ILM of the profile under the point") {
  LayerMap layers(15.0);
  layers.Add(FlatProfile(500.0, 750.0, 101));
  const RefractionCorrection correction(layers, {1.0, 1.38});
  const Eigen::Vector3d p_V(3.0, 400.0, 638.0);
  CHECK((correction.GeometricFromOptical(p_V) - Eigen::Vector3d(3.0, 400.0, 600.0)).norm() < 1e-9);
  CHECK((correction.OpticalFromGeometric({3.0, 400.0, 600.0}) - p_V).norm() < 1e-9);
  // Far from the profile line there is no ILM: the point stays in air.
  CHECK(correction.GeometricFromOptical({200.0, 400.0, 638.0}).z() == doctest::Approx(638.0));
  // A direction in tissue has its depth component shortened by 1.38 before normalisation.
  const Eigen::Vector3d d_G = correction.GeometricDirection(p_V, Eigen::Vector3d(0, 1, 1).normalized());
  CHECK((d_G - Eigen::Vector3d(0, 1, 1 / 1.38).normalized()).norm() < 1e-12);
}

TEST_CASE("RefractionOptions rejects indices outside one to three") {
  const RefractionOptions below_one{0.9, 1.38};
  CHECK_THROWS_AS(below_one.Validate(), std::invalid_argument);
  const RefractionOptions not_a_number{1.0, std::nan("")};
  CHECK_THROWS_AS(not_a_number.Validate(), std::invalid_argument);
  const RefractionOptions air{1.0, 1.38};
  CHECK_NOTHROW(air.Validate());
}

}  // namespace
}  // namespace ioct::host
