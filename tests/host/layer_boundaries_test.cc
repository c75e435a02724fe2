#include "ioct/host/layer_boundaries.h"

#include <doctest/doctest.h>

#include <cmath>

namespace ioct::host {
namespace {

// Maps at half the input resolution (scale 2): ILM band network rows 10..12, RPE band rows 30..34.
SegmentationOutput Bands(int net_columns, int net_rows) {
  SegmentationOutput output;
  output.scale_x = 2.0;
  output.scale_y = 2.0;
  for (int c = 0; c < 4; ++c) output.probability.push_back(cv::Mat::zeros(net_rows, net_columns, CV_32F));
  for (int u = 0; u < net_columns; ++u) {
    if (u == 3) continue;  // a shadowed column: no layers
    for (int v = 10; v <= 12; ++v) output.probability[kBScanClassIlm].at<float>(v, u) = 0.9f;
    for (int v = 30; v <= 34; ++v) output.probability[kBScanClassRpe].at<float>(v, u) = 0.8f;
  }
  output.probability[kBScanClassRpe].at<float>(5, 0) = 0.9f;  // a speck above the ILM: ignored
  return output;
}

TEST_CASE("ExtractLayerBoundaries finds the ILM's upper and the RPE's lower edge in input pixels") {
  const SegmentationOutput output = Bands(8, 50);
  LayerBoundaries boundaries;
  REQUIRE(ExtractLayerBoundaries(output, 16, 100, {}, &boundaries));
  REQUIRE(boundaries.ilm_px.size() == 16);
  // Network row 10 covers input rows 19.5 .. 21.5 (pixel centres at integers): its upper edge is 19.5.
  CHECK(boundaries.ilm_px[0] == doctest::Approx(19.5));
  CHECK(boundaries.rpe_inner_px[0] == doctest::Approx(59.5));
  CHECK(boundaries.rpe_outer_px[0] == doctest::Approx(69.5));  // below network row 34
  CHECK(boundaries.rpe_outer_px[15] == doctest::Approx(69.5));
  // Input columns 6 and 7 read network column 3, which has no layers.
  CHECK(std::isnan(boundaries.ilm_px[6]));
  CHECK(std::isnan(boundaries.rpe_outer_px[7]));
}

TEST_CASE("ExtractLayerBoundaries ignores bands thinner than the minimum and rejects too few maps") {
  const SegmentationOutput output = Bands(8, 50);
  LayerBoundaries boundaries;
  REQUIRE(ExtractLayerBoundaries(output, 16, 100, LayerBoundaryOptions{.min_band_pixels = 4}, &boundaries));
  CHECK(std::isnan(boundaries.ilm_px[0]));                     // the ILM band is 3 pixels thick
  CHECK(boundaries.rpe_outer_px[0] == doctest::Approx(69.5));  // the RPE band 5
  SegmentationOutput two;
  two.probability.resize(2);
  CHECK_FALSE(ExtractLayerBoundaries(two, 16, 100, {}, &boundaries));
  CHECK_THROWS_AS((LayerBoundaryOptions{.min_probability = 0.0f}.Validate()), std::invalid_argument);
}

}  // namespace
}  // namespace ioct::host
