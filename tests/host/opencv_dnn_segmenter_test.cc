// Tests of host/src/opencv_dnn_segmenter.cc on the shipped models: export drift against PyTorch,
// buffer reuse, output geometry.
#include <doctest/doctest.h>

#include <opencv2/core.hpp>
#include <string>

#include "ioct/host/segmenter.h"
#include "segmenter_test_data.h"

namespace ioct::host {
namespace {

const std::string kModels = IOCT_HOST_MODELS_DIR;

std::unique_ptr<Segmenter> MakeOpenCv(const std::string& name) {
  SegmenterOptions options;
  options.model_path = kModels + "/" + name + ".onnx";
  return MakeSegmenter(options);
}

}  // namespace

TEST_CASE("OpenCV DNN reproduces PyTorch's probabilities on the stored inputs within 1e-4") {
  for (const std::string name : {"projection", "bscan"}) {
    CAPTURE(name);
    const testing::DriftReference reference = testing::LoadDriftReference(kModels, name);
    REQUIRE(reference.tolerance <= 1e-4);
    const auto segmenter = MakeOpenCv(name);
    SegmentationOutput output;
    const SegmentStatus status = segmenter->Segment(reference.input, &output);
    REQUIRE_MESSAGE(status.ok, status.message);
    REQUIRE(output.probability.size() == reference.probability.size());
    double max_difference = 0.0;
    for (std::size_t c = 0; c < output.probability.size(); ++c) {
      REQUIRE(output.probability[c].size() == reference.probability[c].size());
      max_difference =
          std::max(max_difference, cv::norm(output.probability[c], reference.probability[c], cv::NORM_INF));
    }
    MESSAGE(name << ": max |OpenCV - PyTorch| = " << max_difference);
    CHECK(max_difference <= reference.tolerance);
  }
}

TEST_CASE("OpenCvDnnSegmenter returns maps at network size that sum to one") {
  const auto segmenter = MakeOpenCv("bscan");
  CHECK(segmenter->class_count() == 4);
  CHECK(segmenter->description() == "opencv-dnn/cpu");
  const cv::Mat image(1024, 700, CV_32FC1, cv::Scalar(0.2));
  cv::randu(image, 0.0, 1.0);
  SegmentationOutput output;
  REQUIRE(segmenter->Segment(image, &output).ok);
  REQUIRE(output.probability.size() == 4);
  cv::Mat sum = cv::Mat::zeros(segmenter->input_size(), CV_32FC1);
  for (const cv::Mat& map : output.probability) {
    CHECK(map.size() == segmenter->input_size());
    sum += map;
  }
  CHECK(cv::norm(sum - 1.0F, cv::NORM_INF) < 1e-5);
  CHECK(output.scale_x == doctest::Approx(700.0 / segmenter->input_size().width));
  CHECK(output.scale_y == doctest::Approx(1024.0 / segmenter->input_size().height));
}

TEST_CASE("OpenCvDnnSegmenter reuses its output maps between calls") {
  const auto segmenter = MakeOpenCv("projection");
  cv::Mat image(100, 1000, CV_32FC1);
  cv::randu(image, 0.0, 1.0);
  SegmentationOutput output;
  REQUIRE(segmenter->Segment(image, &output).ok);
  const float* first = output.probability[1].ptr<float>();
  cv::randu(image, 0.0, 1.0);
  REQUIRE(segmenter->Segment(image, &output).ok);
  CHECK(output.probability[1].ptr<float>() == first);
}

TEST_CASE("OpenCvDnnSegmenter reports a bad input as a status, not an exception") {
  const auto segmenter = MakeOpenCv("projection");
  SegmentationOutput output;
  SegmentStatus status = segmenter->Segment(cv::Mat(100, 1000, CV_8UC1, cv::Scalar(3)), &output);
  CHECK_FALSE(status.ok);
  CHECK(status.message.find("CV_32F") != std::string::npos);
  status = segmenter->Segment(cv::Mat(100, 1000, CV_32FC1, cv::Scalar(0.5)), nullptr);
  CHECK_FALSE(status.ok);
}

}  // namespace ioct::host
