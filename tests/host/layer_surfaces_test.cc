#include "ioct/host/layer_surfaces.h"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>
#include <vector>

#include "synthetic_bscan.h"

namespace ioct::host {
namespace {

using testing::RenderSyntheticBScan;
using testing::SyntheticBScanSpec;
using testing::SyntheticBScanTruth;
using testing::SyntheticShadow;

// Median absolute error (px) over columns [first, last] where both are finite, and the share found.
struct Errors {
  double median_px = 1e9;
  double found = 0.0;
};
Errors Compare(const std::vector<float>& found, const std::vector<float>& truth, int first, int last) {
  std::vector<double> errors;
  int columns = 0;
  for (int c = first; c <= last; ++c) {
    ++columns;
    if (std::isfinite(found[static_cast<std::size_t>(c)])) {
      errors.push_back(std::abs(found[static_cast<std::size_t>(c)] - truth[static_cast<std::size_t>(c)]));
    }
  }
  Errors out;
  out.found = static_cast<double>(errors.size()) / std::max(columns, 1);
  if (!errors.empty()) {
    std::nth_element(errors.begin(), errors.begin() + static_cast<std::ptrdiff_t>(errors.size() / 2), errors.end());
    out.median_px = errors[errors.size() / 2];
  }
  return out;
}

LayerBoundaries Find(const SyntheticBScanSpec& spec, SyntheticBScanTruth* truth, LayerSurfaceSummary* summary = nullptr,
                     const LayerSurfaceOptions& options = {}) {
  const cv::Mat image = RenderSyntheticBScan(spec, truth);
  LayerBoundaries found;
  REQUIRE(FindLayerSurfaces(image, {spec.row_pitch_um, spec.column_pitch_um}, options, nullptr, nullptr, &found,
                            summary));
  REQUIRE(found.column_count() == static_cast<std::size_t>(spec.columns));
  return found;
}

TEST_CASE("FindLayerSurfaces finds ILM, RPE inner edge and BM within a pixel at three devices' spacings") {
  struct Device {
    double row_um, column_um;
    int columns;
  };
  for (const Device device : {Device{3.9, 11.0, 300}, Device{2.0, 12.0, 300}, Device{3.3, 2.5, 800}}) {
    CAPTURE(device.row_um);
    CAPTURE(device.column_um);
    SyntheticBScanSpec spec;
    spec.row_pitch_um = device.row_um;
    spec.column_pitch_um = device.column_um;
    spec.columns = device.columns;
    spec.rows = static_cast<int>(1200.0 / device.row_um);
    const double centre = device.columns * device.column_um / 2.0;
    spec.ilm_um = [&](int c) {
      const double x = c * device.column_um - centre;
      return 400.0 + x * x / (2.0 * 12000.0);  // a 12 mm sphere's sag
    };
    SyntheticBScanTruth truth;
    LayerSurfaceSummary summary;
    const LayerBoundaries found = Find(spec, &truth, &summary);
    CHECK_FALSE(summary.linear_input);
    for (const auto& [what, errors] :
         {std::pair{std::string("ilm"), Compare(found.ilm_px, truth.ilm_px, 0, spec.columns - 1)},
          std::pair{std::string("rpe inner"), Compare(found.rpe_inner_px, truth.rpe_inner_px, 0, spec.columns - 1)},
          std::pair{std::string("bm"), Compare(found.rpe_outer_px, truth.bm_px, 0, spec.columns - 1)}}) {
      CAPTURE(what);
      CHECK(errors.found >= 0.98);
      // The inner edge (a 10 dB rise under the outer segments) is the least sharp of the three.
      CHECK(errors.median_px <= (what == "rpe inner" ? 1.5 : 1.0));
    }
    CHECK(summary.ilm_interpolated <= spec.columns / 50);
    const float mean_confidence =
        std::accumulate(found.ilm_confidence.begin(), found.ilm_confidence.end(), 0.0f) / spec.columns;
    CHECK(mean_confidence > 0.7f);
  }
}

TEST_CASE("FindLayerSurfaces recognises raw linear reflectivity and finds the same boundaries") {
  SyntheticBScanSpec spec;
  spec.linear = true;
  SyntheticBScanTruth truth;
  LayerSurfaceSummary summary;
  const LayerBoundaries found = Find(spec, &truth, &summary);
  CHECK(summary.linear_input);
  CHECK(Compare(found.ilm_px, truth.ilm_px, 0, spec.columns - 1).median_px <= 1.0);
  CHECK(Compare(found.rpe_outer_px, truth.bm_px, 0, spec.columns - 1).median_px <= 1.0);
  // Forcing the log interpretation on linear data is the caller's choice: it still runs.
  LayerBoundaries forced;
  const cv::Mat image = RenderSyntheticBScan(spec, &truth);
  CHECK(FindLayerSurfaces(image, {spec.row_pitch_um, spec.column_pitch_um},
                          LayerSurfaceOptions{.scale = IntensityScale::kLog}, nullptr, nullptr, &forced, &summary));
  CHECK_FALSE(summary.linear_input);
}

TEST_CASE("FindLayerSurfaces follows a steep pit in the ILM without jumping to inner layers") {
  SyntheticBScanSpec spec;
  spec.column_pitch_um = 5.0;
  spec.columns = 400;
  // A cup 200 um deep with walls of slope ~1 (45 degrees), centred at column 200.
  spec.ilm_um = [](int c) {
    const double x = std::abs((c - 200) * 5.0);
    return 300.0 + (x < 100.0 ? 200.0 : x < 300.0 ? 200.0 - (x - 100.0) : 0.0);
  };
  SyntheticBScanTruth truth;
  const LayerBoundaries found = Find(spec, &truth);
  const Errors ilm = Compare(found.ilm_px, truth.ilm_px, 0, spec.columns - 1);
  CHECK(ilm.found >= 0.95);
  CHECK(ilm.median_px <= 1.0);
  // On the walls themselves (columns 140..160 and 240..260).
  CHECK(Compare(found.ilm_px, truth.ilm_px, 140, 160).median_px <= 2.0);
  CHECK(Compare(found.ilm_px, truth.ilm_px, 240, 260).median_px <= 2.0);
  CHECK(Compare(found.rpe_outer_px, truth.bm_px, 0, spec.columns - 1).median_px <= 1.0);
}

TEST_CASE("FindLayerSurfaces bridges a vessel's and a needle's shadow, marked interpolated with lower confidence") {
  SyntheticBScanSpec spec;
  spec.column_pitch_um = 5.0;
  spec.columns = 400;
  spec.ilm_um = [](int c) { return 300.0 + 0.1 * c; };
  // A vessel in the nerve fibre layer (40 um wide) and a metal needle 200 um above the retina (250 um wide).
  spec.shadows = {SyntheticShadow{.first_column = 80, .last_column = 87, .depth_um = 340.0, .attenuation_db = 25.0},
                  SyntheticShadow{.first_column = 250, .last_column = 299, .depth_um = 120.0,
                                  .attenuation_db = 40.0, .needle_surface = true}};
  SyntheticBScanTruth truth;
  const LayerBoundaries found = Find(spec, &truth);
  // Under the needle: the BM is interpolated, within 2 px, with a confidence below the seen columns'.
  const Errors under = Compare(found.rpe_outer_px, truth.bm_px, 252, 297);
  CHECK(under.found == doctest::Approx(1.0));
  CHECK(under.median_px <= 2.0);
  int interpolated = 0;
  float max_under = 0.0f, min_seen = 1.0f;
  for (int c = 252; c <= 297; ++c) {
    interpolated += found.rpe_interpolated[static_cast<std::size_t>(c)];
    max_under = std::max(max_under, found.rpe_confidence[static_cast<std::size_t>(c)]);
  }
  for (int c = 150; c <= 200; ++c) min_seen = std::min(min_seen, found.rpe_confidence[static_cast<std::size_t>(c)]);
  CHECK(interpolated >= 40);
  CHECK(max_under < min_seen);
  CHECK(max_under > 0.0f);
  // The ILM is not put on the needle: under the needle it is interpolated too, near the truth.
  CHECK(Compare(found.ilm_px, truth.ilm_px, 252, 297).median_px <= 2.0);
  // Under the vessel.
  CHECK(Compare(found.rpe_outer_px, truth.bm_px, 80, 87).median_px <= 2.0);
  CHECK(Compare(found.ilm_px, truth.ilm_px, 0, spec.columns - 1).median_px <= 1.0);
}

TEST_CASE("FindLayerSurfaces declares columns missing rather than guessing") {
  SyntheticBScanSpec spec;
  spec.columns = 300;
  spec.column_pitch_um = 5.0;
  for (int c = 0; c < 30; ++c) spec.blank_columns.push_back(c);  // no data at the left edge
  // A shadow wider than max_gap_um (400 um): 100 columns x 5 um.
  spec.shadows = {SyntheticShadow{.first_column = 150, .last_column = 249, .depth_um = 100.0,
                                  .attenuation_db = 45.0}};
  SyntheticBScanTruth truth;
  LayerSurfaceSummary summary;
  const LayerBoundaries found = Find(spec, &truth, &summary);
  CHECK(summary.valid_columns == spec.columns - 30);
  for (int c = 0; c < 30; ++c) {
    CHECK(std::isnan(found.ilm_px[static_cast<std::size_t>(c)]));
    CHECK(std::isnan(found.rpe_outer_px[static_cast<std::size_t>(c)]));
    CHECK(found.ilm_confidence[static_cast<std::size_t>(c)] == 0.0f);
  }
  int missing_under = 0;
  for (int c = 160; c <= 240; ++c) missing_under += std::isnan(found.rpe_outer_px[static_cast<std::size_t>(c)]) ? 1 : 0;
  CHECK(missing_under >= 75);
  CHECK(Compare(found.rpe_outer_px, truth.bm_px, 40, 140).median_px <= 1.0);
}

TEST_CASE("FindLayerSurfaces separates an RPE only 12 um thick from the BM") {
  SyntheticBScanSpec spec;
  spec.row_pitch_um = 2.0;
  spec.rows = 600;
  spec.rpe_um = 12.0;
  SyntheticBScanTruth truth;
  const LayerBoundaries found = Find(spec, &truth);
  CHECK(Compare(found.rpe_inner_px, truth.rpe_inner_px, 0, spec.columns - 1).median_px <= 1.5);
  CHECK(Compare(found.rpe_outer_px, truth.bm_px, 0, spec.columns - 1).median_px <= 1.0);
  for (std::size_t c = 0; c < found.column_count(); ++c) {
    if (std::isfinite(found.rpe_inner_px[c]) && std::isfinite(found.rpe_outer_px[c])) {
      CHECK(found.rpe_inner_px[c] < found.rpe_outer_px[c]);
    }
  }
}

TEST_CASE("FindLayerSurfaces finds no layer in noise alone") {
  SyntheticBScanSpec spec;
  spec.ilm_um = [](int) { return 1e6; };  // below the image: vitreous only
  SyntheticBScanTruth truth;
  const cv::Mat image = RenderSyntheticBScan(spec, &truth);
  LayerBoundaries found;
  LayerSurfaceSummary summary;
  REQUIRE(FindLayerSurfaces(image, {spec.row_pitch_um, spec.column_pitch_um}, {}, nullptr, nullptr, &found, &summary));
  CHECK(summary.ilm_confident + summary.ilm_interpolated <= spec.columns / 20);
  CHECK(summary.rpe_confident + summary.rpe_interpolated <= spec.columns / 20);
}

TEST_CASE("FindLayerSurfaces rejects bad options and spacing, and reports an empty image") {
  LayerBoundaries found;
  LayerSurfaceSummary summary;
  const cv::Mat image(100, 50, CV_32F, cv::Scalar(0.1f));
  CHECK_THROWS_AS((void)FindLayerSurfaces(image, {0.0, 10.0}, {}, nullptr, nullptr, &found), std::invalid_argument);
  CHECK_THROWS_AS((void)FindLayerSurfaces(image, {3.0, 10.0}, LayerSurfaceOptions{.max_slope = 0.0}, nullptr, nullptr,
                                          &found),
                  std::invalid_argument);
  CHECK_THROWS_WITH_AS(LayerSurfaceOptions{.min_retina_um = 1000.0}.Validate(),
                       doctest::Contains("min_retina_um"), std::invalid_argument);
  CHECK_FALSE(FindLayerSurfaces(cv::Mat(), {3.0, 10.0}, {}, nullptr, nullptr, &found, &summary));
  CHECK_FALSE(summary.message.empty());
  const std::vector<std::uint8_t> wrong_size(10, 1);
  CHECK_FALSE(FindLayerSurfaces(image, {3.0, 10.0}, {}, nullptr, &wrong_size, &found, &summary));
  CHECK(summary.message.find("column_valid") != std::string::npos);
}

}  // namespace
}  // namespace ioct::host
