#include "ioct/host/intensity_bscan_classifier.h"

#include <doctest/doctest.h>

#include <stdexcept>

namespace ioct::host {
namespace {

// Columns 0..19: a needle surface (rows 100-102) over a full shadow; columns 20..63: a retina from
// row 300 (ILM) with a bright RPE band at rows 380-389 over a darker choroid.
cv::Mat SyntheticBScan() {
  cv::Mat image(600, 64, CV_32F, cv::Scalar(0.05f));
  for (int c = 0; c < 64; ++c) {
    if (c < 20) {
      for (int r = 100; r <= 102; ++r) image.at<float>(r, c) = 1.0f;
      for (int r = 103; r < 600; ++r) image.at<float>(r, c) = 0.02f;
    } else {
      for (int r = 300; r < 380; ++r) image.at<float>(r, c) = 0.5f;
      for (int r = 380; r < 390; ++r) image.at<float>(r, c) = 0.9f;
      for (int r = 390; r < 450; ++r) image.at<float>(r, c) = 0.3f;
    }
  }
  return image;
}

TEST_CASE("IntensityBScanClassifier finds the needle over its shadow, the ILM and the RPE band") {
  auto classifier = MakeIntensityBScanClassifier();
  SegmentationOutput output;
  REQUIRE(classifier->Segment(SyntheticBScan(), &output).ok);
  REQUIRE(output.probability.size() == 4);
  CHECK(output.probability[1].at<float>(101, 5) == 1.0f);   // needle
  CHECK(output.probability[1].at<float>(300, 40) == 0.0f);  // the retina is not needle
  CHECK(output.probability[2].at<float>(300, 40) == 1.0f);  // ILM band starts at the rise
  CHECK(output.probability[2].at<float>(299, 40) == 0.0f);
  CHECK(output.probability[3].at<float>(385, 40) == 1.0f);  // RPE band
  CHECK(output.probability[3].at<float>(340, 40) == 0.0f);
  CHECK(output.probability[2].at<float>(300, 5) == 0.0f);  // nothing is seen under the shadow
  const cv::Mat sum =
      output.probability[0] + output.probability[1] + output.probability[2] + output.probability[3];
  double low = 0.0, high = 0.0;
  cv::minMaxLoc(sum, &low, &high);
  CHECK(low == doctest::Approx(1.0));
  CHECK(high == doctest::Approx(1.0));
}

TEST_CASE("IntensityBScanClassifier rejects a wrong image type and invalid options") {
  auto classifier = MakeIntensityBScanClassifier();
  SegmentationOutput output;
  CHECK_FALSE(classifier->Segment(cv::Mat(10, 10, CV_8U, cv::Scalar(0)), &output).ok);
  IntensityBScanOptions options;
  options.shadow_level = 1.0f;
  CHECK_THROWS_AS(options.Validate(), std::invalid_argument);
}

}  // namespace
}  // namespace ioct::host
