#include "ioct/host/layer_probe.h"

#include <doctest/doctest.h>

#include <cmath>
#include <stdexcept>

#include "synthetic_bscan.h"

namespace ioct::host {
namespace {

using testing::RenderSyntheticBScan;
using testing::SyntheticBScanSpec;
using testing::SyntheticBScanTruth;
using testing::SyntheticShadow;

constexpr double kPitchXUm = 5.0;
constexpr double kPitchYUm = 20.0;
constexpr int kBScans = 31;
constexpr int kCentreBScan = 15;

// A volume of synthetic B-scans (a flat-ish retina, ILM at 300 um) with a metal needle lying along x in
// the centre B-scans (|y - y_centre| <= 40 um) from column 150 to the border, 150 um above the retina.
SyntheticBScanSpec SliceSpec(int j) {
  SyntheticBScanSpec spec;
  spec.columns = 300;
  spec.rows = 300;
  spec.row_pitch_um = 3.3;
  spec.column_pitch_um = kPitchXUm;
  spec.ilm_um = [](int c) { return 300.0 + 0.05 * c; };
  spec.seed = 100 + static_cast<std::uint64_t>(j);
  if (std::abs(j - kCentreBScan) * kPitchYUm <= 40.0) {
    spec.shadows = {SyntheticShadow{.first_column = 150, .last_column = 299, .depth_um = 150.0,
                                    .attenuation_db = 40.0, .needle_surface = true}};
  }
  return spec;
}

void RenderVolume(Volume* volume, SyntheticBScanTruth* centre_truth) {
  VolumeGeometry g;
  g.ascan_count = 300;
  g.bscan_count = kBScans;
  g.samples_per_ascan = 300;
  g.spacing_x_um = kPitchXUm;
  g.spacing_y_um = kPitchYUm;
  g.spacing_z_um = 3.3;
  volume->Reset(g, SampleType::kUint8);
  auto data = volume->u8();
  for (int j = 0; j < kBScans; ++j) {
    SyntheticBScanTruth truth;
    const cv::Mat image = RenderSyntheticBScan(SliceSpec(j), &truth);
    if (j == kCentreBScan) *centre_truth = truth;
    for (int i = 0; i < g.ascan_count; ++i) {
      for (int k = 0; k < g.samples_per_ascan; ++k) {
        data[g.ascan_offset(i, j) + static_cast<std::size_t>(k)] =
            static_cast<std::uint8_t>(std::lround(255.0f * image.at<float>(k, i)));
      }
    }
  }
}

TEST_CASE("LayerProbe fills the needle's shadow from the neighbouring slices, marked interpolated") {
  Volume volume;
  SyntheticBScanTruth truth;
  RenderVolume(&volume, &truth);
  const Eigen::Vector2d through(1100.0, kCentreBScan * kPitchYUm);  // column 220, in the shadow
  LayerProfile profile;
  LayerProbe probe(nullptr);
  REQUIRE(probe.Probe(volume, through, Eigen::Vector2d::UnitX(), &profile).ok);
  REQUIRE(profile.column_count() == 300);
  CHECK(probe.columns_from_neighbours() > 100);  // the neighbours cover columns 140..299 (+-400 um)
  double worst_um = 0.0;
  float max_under = 0.0f, min_seen = 1.0f;
  for (std::size_t c = 160; c < 290; ++c) {
    REQUIRE(std::isfinite(profile.rpe_depth_um[c]));
    REQUIRE(std::isfinite(profile.ilm_depth_um[c]));
    CHECK(profile.rpe_interpolated[c] == 1);
    worst_um = std::max(worst_um, std::abs(profile.rpe_depth_um[c] - truth.rpe_inner_px[c] * 3.3));
    worst_um = std::max(worst_um, std::abs(profile.ilm_depth_um[c] - truth.ilm_px[c] * 3.3));
    max_under = std::max(max_under, profile.rpe_confidence[c]);
  }
  for (std::size_t c = 20; c < 130; ++c) min_seen = std::min(min_seen, profile.rpe_confidence[c]);
  CHECK(worst_um <= 3.0 * 3.3);  // within 3 rows everywhere under the shadow
  CHECK(max_under < min_seen);
  // The planner counts the filled columns as found with its default confidence (0.2)...
  CHECK(profile.FoundFraction(220.0, 20.0, 0.2) == doctest::Approx(1.0));
  // ... but not when it asks for seen layers only.
  CHECK(profile.FoundFraction(220.0, 20.0, 0.9) == doctest::Approx(0.0));

  // With the centre slice only, the shadow that runs to the border cannot be bridged: missing.
  LayerProbe single(nullptr, LayerProbeOptions{.neighbour_offset_um = 0.0});
  REQUIRE(single.Probe(volume, through, Eigen::Vector2d::UnitX(), &profile).ok);
  CHECK(single.columns_from_neighbours() == 0);
  int missing = 0;
  for (std::size_t c = 160; c < 290; ++c) missing += std::isnan(profile.rpe_depth_um[c]) ? 1 : 0;
  CHECK(missing >= 120);
}

TEST_CASE("LayerProbe rejects bad options and reports a line that misses the volume") {
  CHECK_THROWS_AS(LayerProbe(nullptr, LayerProbeOptions{.neighbour_offset_um = -1.0}), std::invalid_argument);
  CHECK_THROWS_AS(LayerProbe(nullptr, LayerProbeOptions{.column_pitch_um = std::nan("")}), std::invalid_argument);
  Volume volume;
  SyntheticBScanTruth truth;
  RenderVolume(&volume, &truth);
  LayerProbe probe(nullptr);
  LayerProfile profile;
  const LayerProbeStatus missed = probe.Probe(volume, {-5000.0, -5000.0}, Eigen::Vector2d::UnitX(), &profile);
  CHECK_FALSE(missed.ok);
  CHECK(missed.message.find("misses") != std::string::npos);
  CHECK_FALSE(probe.Probe(volume, {100.0, 100.0}, Eigen::Vector2d::Zero(), &profile).ok);
}

}  // namespace
}  // namespace ioct::host
