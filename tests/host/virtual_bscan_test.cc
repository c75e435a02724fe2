#include "ioct/host/virtual_bscan.h"

#include <doctest/doctest.h>

#include <cmath>
#include <random>

namespace ioct::host {
namespace {

// A uint16 volume whose samples are an affine function of the voxel index: bilinear interpolation of
// an affine function is exact, so every virtual B-scan pixel has an analytic value.
constexpr double kA = 3.0, kB = 20.0, kC = 1.0, kD = 100.0;
double Analytic(double i, double j, double k) { return kA * i + kB * j + kC * k + kD; }

Volume AffineVolume() {
  VolumeGeometry g;
  g.ascan_count = 40;
  g.bscan_count = 12;
  g.samples_per_ascan = 32;
  g.spacing_x_um = 2.5;
  g.spacing_y_um = 25.0;
  g.spacing_z_um = 3.3;
  Volume volume(g, SampleType::kUint16);
  auto data = volume.u16();
  for (int j = 0; j < g.bscan_count; ++j)
    for (int i = 0; i < g.ascan_count; ++i)
      for (int k = 0; k < g.samples_per_ascan; ++k)
        data[g.ascan_offset(i, j) + k] = static_cast<std::uint16_t>(Analytic(i, j, k));
  return volume;
}

void CheckAgainstAnalytic(const Volume& volume, const VirtualBScan& slice) {
  const VolumeGeometry& g = volume.geometry();
  for (int c = 0; c < slice.columns(); ++c) {
    if (!slice.column_valid[c]) continue;
    const Eigen::Vector2d xy = slice.column_xy_um[c];
    for (int r = 0; r < slice.rows(); r += 7) {
      const double expected = Analytic(xy.x() / g.spacing_x_um, xy.y() / g.spacing_y_um, r);
      REQUIRE(slice.image.at<float>(r, c) == doctest::Approx(expected).epsilon(1e-5));
    }
  }
}

TEST_CASE("SampleVirtualBScan reproduces an affine volume exactly along oblique lines") {
  const Volume volume = AffineVolume();
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> x(0.0, 39 * 2.5), y(0.0, 11 * 25.0);
  VirtualBScan slice;
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::Vector2d a(x(rng), y(rng)), b(x(rng), y(rng));
    SampleVirtualBScan(volume, a, b, VirtualBScanOptions{.column_pitch_um = 1.7}, &slice);
    REQUIRE(slice.rows() == 32);
    REQUIRE(slice.columns() == static_cast<int>(std::floor((b - a).norm() / 1.7 + 1e-9)) + 1);
    for (int c = 0; c < slice.columns(); ++c) REQUIRE(slice.column_valid[c] == 1);
    CheckAgainstAnalytic(volume, slice);
    // The pixel-to-volume map agrees with the per-column positions.
    const Eigen::Vector3d p = slice.PointFromPixel(slice.columns() - 1, 10);
    CHECK(p.head<2>().isApprox(slice.column_xy_um.back(), 1e-9));
    CHECK(p.z() == doctest::Approx(10 * 3.3));
  }
}

TEST_CASE("SampleVirtualBScan never reads a lost B-scan and bridges the gap between present ones") {
  Volume volume = AffineVolume();
  const VolumeGeometry& g = volume.geometry();
  // Lose B-scans 4 and 5 and fill them with garbage: the slice must still match the affine field,
  // because linear interpolation between B-scans 3 and 6 of an affine function is exact.
  for (int j : {4, 5}) {
    volume.set_bscan_present(j, false);
    for (int i = 0; i < g.ascan_count; ++i)
      for (int k = 0; k < g.samples_per_ascan; ++k) volume.u16()[g.ascan_offset(i, j) + k] = 65535;
  }
  VirtualBScan slice;
  SampleVirtualBScan(volume, {10.0, 0.0}, {60.0, 275.0}, {}, &slice);
  CheckAgainstAnalytic(volume, slice);
  // Between the present B-scans 3 and 6 the span is 3 B-scans (75 um); elsewhere at most one.
  for (int c = 0; c < slice.columns(); ++c) {
    const double j = slice.column_xy_um[c].y() / 25.0;
    const float expected = j > 3.0 && j < 6.0 ? 75.0f : 25.0f;
    if (std::abs(j - std::round(j)) > 1e-9) REQUIRE(slice.column_bscan_span_um[c] == expected);
  }
}

TEST_CASE("SampleVirtualBScan uses the one present neighbour when the edge B-scan is lost") {
  Volume volume = AffineVolume();
  volume.set_bscan_present(0, false);
  VirtualBScan slice;
  SampleVirtualBScan(volume, {5.0, 0.0}, {5.0, 10.0}, VirtualBScanOptions{.column_pitch_um = 5.0}, &slice);
  REQUIRE(slice.columns() == 3);
  for (int c = 0; c < 3; ++c) {
    REQUIRE(slice.column_valid[c] == 1);
    CHECK(slice.image.at<float>(3, c) == doctest::Approx(Analytic(2.0, 1.0, 3.0)));
  }
}

TEST_CASE("SampleVirtualBScan marks columns outside the volume invalid and zero") {
  const Volume volume = AffineVolume();
  VirtualBScan slice;
  SampleVirtualBScan(volume, {-20.0, 100.0}, {20.0, 100.0}, VirtualBScanOptions{.column_pitch_um = 2.0},
                     &slice);
  REQUIRE(slice.columns() == 21);
  CHECK(slice.column_valid[0] == 0);
  CHECK(slice.image.at<float>(5, 0) == 0.0f);
  CHECK(slice.column_valid[10] == 1);
  CHECK(slice.column_valid[20] == 1);
}

TEST_CASE("ClipLineToVolume returns the chord of the volume's XY extent") {
  VolumeGeometry g;  // 1000 x 100 A-scans, 2.5 x 25 um: extent 2497.5 x 2475 um
  Eigen::Vector2d a, b;
  REQUIRE(ClipLineToVolume(g, {1000.0, 1000.0}, {0.0, -2.0}, &a, &b));
  CHECK(a.isApprox(Eigen::Vector2d(1000.0, 2475.0)));
  CHECK(b.isApprox(Eigen::Vector2d(1000.0, 0.0)));
  REQUIRE(ClipLineToVolume(g, {0.0, 0.0}, {1.0, 1.0}, &a, &b));
  CHECK(a.norm() == doctest::Approx(0.0).epsilon(1e-9));
  CHECK(b.isApprox(Eigen::Vector2d(2475.0, 2475.0)));
  CHECK_FALSE(ClipLineToVolume(g, {-10.0, 0.0}, {0.0, 1.0}, &a, &b));
}

TEST_CASE("VirtualBScanOptions rejects a non-positive pitch") {
  CHECK_THROWS_AS((VirtualBScanOptions{.column_pitch_um = 0.0}.Validate()), std::invalid_argument);
  CHECK_THROWS_AS((VirtualBScanOptions{.column_pitch_um = NAN}.Validate()), std::invalid_argument);
}

}  // namespace
}  // namespace ioct::host
