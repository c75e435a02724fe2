#include "ioct/host/plane_slice.h"

#include <doctest/doctest.h>

#include <Eigen/Geometry>
#include <random>

#include "ioct/host/virtual_bscan.h"

namespace ioct::host {
namespace {

// Samples affine in the voxel index: trilinear interpolation reproduces them exactly.
double Analytic(double i, double j, double k) { return 2.0 * i + 30.0 * j + 2.0 * k + 50.0; }

Volume AffineVolume() {
  VolumeGeometry g;
  g.ascan_count = 30;
  g.bscan_count = 10;
  g.samples_per_ascan = 40;
  Volume volume(g, SampleType::kUint16);
  for (int j = 0; j < g.bscan_count; ++j)
    for (int i = 0; i < g.ascan_count; ++i)
      for (int k = 0; k < g.samples_per_ascan; ++k)
        volume.u16()[g.ascan_offset(i, j) + k] = static_cast<std::uint16_t>(Analytic(i, j, k));
  return volume;
}

TEST_CASE("SamplePlaneSlice matches an analytic affine field on random oblique planes") {
  VolumeGeometry g;
  g.ascan_count = 30;
  g.bscan_count = 10;
  g.samples_per_ascan = 40;
  Volume volume(g, SampleType::kUint16);
  for (int j = 0; j < g.bscan_count; ++j)
    for (int i = 0; i < g.ascan_count; ++i)
      for (int k = 0; k < g.samples_per_ascan; ++k)
        volume.u16()[g.ascan_offset(i, j) + k] = static_cast<std::uint16_t>(Analytic(i, j, k));
  volume.set_bscan_present(6, false);  // affine across the gap: still exact
  std::mt19937 rng(11);
  std::normal_distribution<double> normal;
  PlaneSlice slice;
  int valid_pixels = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const Eigen::Vector3d a = Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
    const Eigen::Vector3d b = a.unitOrthogonal();
    PlaneSliceOptions plane{.origin_um = {36.0, 110.0, 60.0},
                            .axis_u = a,
                            .axis_v = b,
                            .columns = 40,
                            .rows = 30,
                            .pitch_u_um = 3.0,
                            .pitch_v_um = 4.0};
    SamplePlaneSlice(volume, plane, &slice);
    for (int r = 0; r < plane.rows; ++r) {
      for (int c = 0; c < plane.columns; ++c) {
        const Eigen::Vector3d p = slice.PointFromPixel(c, r);
        const VoxelIndex v = g.VoxelFromPoint(p);
        const bool inside = v.i >= 0 && v.i <= 29 && v.j >= 0 && v.j <= 9 && v.k >= 0 && v.k <= 39;
        REQUIRE((slice.valid.at<std::uint8_t>(r, c) != 0) == inside);
        if (!inside) continue;
        ++valid_pixels;
        REQUIRE(slice.image.at<float>(r, c) == doctest::Approx(Analytic(v.i, v.j, v.k)).epsilon(1e-5));
      }
    }
  }
  CHECK(valid_pixels > 1000);
}

TEST_CASE("SamplePlaneSlice on a vertical plane agrees with SampleVirtualBScan") {
  Volume volume = AffineVolume();
  volume.set_bscan_present(3, false);
  volume.set_bscan_present(4, false);
  const Eigen::Vector2d a(5.0, 20.0), b(70.0, 200.0);
  VirtualBScan bscan;
  SampleVirtualBScan(volume, a, b, VirtualBScanOptions{.column_pitch_um = 2.0}, &bscan);
  PlaneSlice slice;
  SamplePlaneSlice(volume, VerticalPlaneThroughLine(volume.geometry(), a, b, 2.0), &slice);
  REQUIRE(slice.image.size() == bscan.image.size());
  const double difference = cv::norm(slice.image, bscan.image, cv::NORM_INF);
  CHECK(difference < 1e-2);
}

TEST_CASE("PlaneSliceOptions rejects non-orthonormal axes and empty grids") {
  CHECK_THROWS_AS((PlaneSliceOptions{.axis_u = {1.0, 1.0, 0.0}}.Validate()), std::invalid_argument);
  CHECK_THROWS_AS((PlaneSliceOptions{.axis_v = Eigen::Vector3d::UnitX()}.Validate()), std::invalid_argument);
  CHECK_THROWS_AS((PlaneSliceOptions{.columns = 0}.Validate()), std::invalid_argument);
  CHECK_NOTHROW(PlaneSliceOptions{}.Validate());
}

}  // namespace
}  // namespace ioct::host
