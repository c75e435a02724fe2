#pragma once
// Test-only Segmenter implementations for the geometry tests of the vision pipeline: they threshold the
// synthetic volumes of synthetic_needle_volume.h instead of running a network. Never shipped: the
// ioct-host executable loads the trained networks through MakeSegmenter.

#include <opencv2/imgproc.hpp>

#include "ioct/host/segmenter.h"

namespace ioct::host::testing {

// Resizes `image` to `size` (pixel-centre aligned, as the real networks do) and sets the scales.
inline void ResizeToNetwork(const cv::Mat& image, cv::Size size, cv::Mat* resized,
                            SegmentationOutput* output) {
  cv::resize(image, *resized, size, 0, 0, cv::INTER_LINEAR);
  output->scale_x = static_cast<double>(image.cols) / size.width;
  output->scale_y = static_cast<double>(image.rows) / size.height;
}

// Projection "network": needle where the normalised projection is darker than a threshold (the shadow).
class ShadowThresholdSegmenter final : public Segmenter {
 public:
  ShadowThresholdSegmenter(float threshold, cv::Size size) : threshold_(threshold), size_(size) {}
  SegmentStatus Segment(const cv::Mat& image, SegmentationOutput* output) override {
    if (image.type() != CV_32F || image.empty()) return {false, "expected a non-empty CV_32F image"};
    ResizeToNetwork(image, size_, &resized_, output);
    output->probability.resize(2);
    cv::threshold(resized_, output->probability[1], threshold_, 1.0, cv::THRESH_BINARY_INV);
    cv::subtract(1.0, output->probability[1], output->probability[0]);
    return {};
  }
  int class_count() const override { return 2; }
  cv::Size input_size() const override { return size_; }
  std::string description() const override { return "test-threshold/projection"; }

 private:
  float threshold_;
  cv::Size size_;
  cv::Mat resized_;
};

// B-scan "network": classes by intensity band of the synthetic volume (needle brightest, RPE, ILM).
class IntensityBandSegmenter final : public Segmenter {
 public:
  explicit IntensityBandSegmenter(cv::Size size) : size_(size) {}
  SegmentStatus Segment(const cv::Mat& image, SegmentationOutput* output) override {
    if (image.type() != CV_32F || image.empty()) return {false, "expected a non-empty CV_32F image"};
    ResizeToNetwork(image, size_, &resized_, output);
    output->probability.resize(4);
    cv::inRange(resized_, 0.90, 1.01, mask_);
    mask_.convertTo(output->probability[1], CV_32F, 1.0 / 255.0);
    cv::inRange(resized_, 0.58, 0.68, mask_);
    mask_.convertTo(output->probability[2], CV_32F, 1.0 / 255.0);
    cv::inRange(resized_, 0.74, 0.83, mask_);
    mask_.convertTo(output->probability[3], CV_32F, 1.0 / 255.0);
    output->probability[0] = 1.0 - output->probability[1] - output->probability[2] - output->probability[3];
    return {};
  }
  int class_count() const override { return 4; }
  cv::Size input_size() const override { return size_; }
  std::string description() const override { return "test-bands/bscan"; }

 private:
  cv::Size size_;
  cv::Mat resized_, mask_;
};

// A network that always fails, for the error path.
class FailingSegmenter final : public Segmenter {
 public:
  explicit FailingSegmenter(int classes) : classes_(classes) {}
  SegmentStatus Segment(const cv::Mat&, SegmentationOutput*) override { return {false, "inference failed"}; }
  int class_count() const override { return classes_; }
  cv::Size input_size() const override { return {64, 64}; }
  std::string description() const override { return "test-failing"; }

 private:
  int classes_;
};

}  // namespace ioct::host::testing
