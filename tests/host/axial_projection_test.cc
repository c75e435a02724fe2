#include "ioct/host/axial_projection.h"

#include <doctest/doctest.h>

#include <random>

namespace ioct::host {
namespace {

Volume RandomVolume(int ascans, int bscans, int samples, SampleType type, unsigned seed) {
  VolumeGeometry g;
  g.ascan_count = ascans;
  g.bscan_count = bscans;
  g.samples_per_ascan = samples;
  Volume volume(g, type);
  std::mt19937 rng(seed);
  if (type == SampleType::kUint8) {
    for (auto& v : volume.u8()) v = static_cast<std::uint8_t>(rng() & 0xFF);
  } else {
    for (auto& v : volume.u16()) v = static_cast<std::uint16_t>(rng() & 0xFFFF);
  }
  return volume;
}

double BruteForceMean(const Volume& volume, int i, int j) {
  double sum = 0.0;
  for (int k = 0; k < volume.geometry().samples_per_ascan; ++k) sum += volume.At(i, j, k);
  return sum / volume.geometry().samples_per_ascan;
}

TEST_CASE("AxialProjection equals the brute-force mean over depth for odd sizes and both types") {
  for (SampleType type : {SampleType::kUint8, SampleType::kUint16}) {
    for (int samples : {1, 15, 37, 64, 1000, 1024}) {
      const Volume volume = RandomVolume(13, 7, samples, type, static_cast<unsigned>(samples));
      AxialProjection projection;
      projection.Compute(volume, 2);
      REQUIRE(projection.present_count() == 7);
      for (int j = 0; j < 7; ++j)
        for (int i = 0; i < 13; ++i)
          REQUIRE(projection.image().at<float>(j, i) ==
                  doctest::Approx(BruteForceMean(volume, i, j)).epsilon(1e-6));
    }
  }
}

TEST_CASE("AxialProjection built B-scan by B-scan equals the whole-volume computation") {
  const Volume volume = RandomVolume(20, 9, 100, SampleType::kUint8, 3);
  AxialProjection whole, incremental;
  whole.Compute(volume, 1);
  incremental.Reset(volume.geometry());
  const std::size_t per_bscan = 20 * 100;
  for (int j : {4, 0, 8, 1, 2, 3, 5, 6, 7}) {
    CHECK_FALSE(incremental.row_present(j));
    incremental.AddBScan(j, volume.u8().subspan(per_bscan * j, per_bscan));
    CHECK(incremental.row_present(j));
  }
  CHECK(cv::norm(whole.image(), incremental.image(), cv::NORM_INF) == 0.0);
}

TEST_CASE("AxialProjection masks lost B-scans and fills them from neighbours for the network") {
  Volume volume = RandomVolume(10, 8, 32, SampleType::kUint8, 4);
  for (int j : {0, 3, 4, 7}) volume.set_bscan_present(j, false);
  AxialProjection projection;
  projection.Compute(volume, 2);
  CHECK(projection.present_count() == 4);
  CHECK_FALSE(projection.row_present(3));
  CHECK(projection.image().at<float>(3, 5) == 0.0f);
  cv::Mat filled;
  projection.FilledForNetwork(255.0, &filled);
  for (int i = 0; i < 10; ++i) {
    const double row2 = BruteForceMean(volume, i, 2) / 255.0;
    const double row5 = BruteForceMean(volume, i, 5) / 255.0;
    CHECK(filled.at<float>(2, i) == doctest::Approx(row2).epsilon(1e-5));
    CHECK(filled.at<float>(3, i) == doctest::Approx(row2 + (row5 - row2) / 3.0).epsilon(1e-5));
    CHECK(filled.at<float>(4, i) == doctest::Approx(row2 + 2.0 * (row5 - row2) / 3.0).epsilon(1e-5));
    CHECK(filled.at<float>(0, i) == doctest::Approx(BruteForceMean(volume, i, 1) / 255.0).epsilon(1e-5));
    CHECK(filled.at<float>(7, i) == doctest::Approx(BruteForceMean(volume, i, 6) / 255.0).epsilon(1e-5));
  }
}

}  // namespace
}  // namespace ioct::host
