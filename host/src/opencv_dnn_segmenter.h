#pragma once
/// @file The OpenCV DNN implementation of Segmenter (issue 4): runs an ONNX model (opset 11) on the
/// CPU, or on CUDA / OpenCL where the OpenCV build has those backends. Built through MakeSegmenter().

#include <memory>
#include <opencv2/dnn.hpp>
#include <string>

#include "ioct/host/segmenter.h"
#include "ioct/host/segmenter_model.h"

namespace ioct::host {

/// Segmenter on cv::dnn::Net. Not thread-safe (one instance per thread). Note: the thread count is
/// OpenCV's process-wide cv::setNumThreads(options.threads).
class OpenCvDnnSegmenter final : public Segmenter {
 public:
  /// Loads options.model_path (.onnx) and its sidecar JSON and runs one warm-up inference. Throws
  /// std::invalid_argument for an unreadable model, a sidecar that does not match the graph, or a device
  /// this OpenCV build has no backend for (the message lists the targets it has).
  explicit OpenCvDnnSegmenter(const SegmenterOptions& options);

  SegmentStatus Segment(const cv::Mat& image, SegmentationOutput* output) override;
  int class_count() const override { return static_cast<int>(info_.class_names.size()); }
  cv::Size input_size() const override { return info_.input_size; }
  std::string description() const override { return description_; }

 private:
  SegmenterModelInfo info_;
  SegmenterPreprocessor preprocessor_;
  cv::dnn::Net net_;
  cv::Mat blob_;    ///< 1 x 1 x H x W view of the preprocessor's buffer
  cv::Mat logits_;  ///< 1 x C x H x W network output, reused
  std::string description_;
};

}  // namespace ioct::host
