#include "opencv_dnn_segmenter.h"

#include <opencv2/core/ocl.hpp>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace ioct::host {
namespace {

struct BackendChoice {
  cv::dnn::Backend backend;
  cv::dnn::Target target;
  const char* name;
};

BackendChoice ChooseBackend(SegmenterDevice device) {
  switch (device) {
    case SegmenterDevice::kCpu:
      return {cv::dnn::DNN_BACKEND_OPENCV, cv::dnn::DNN_TARGET_CPU, "cpu"};
    case SegmenterDevice::kCuda:
      return {cv::dnn::DNN_BACKEND_CUDA, cv::dnn::DNN_TARGET_CUDA, "cuda"};
    case SegmenterDevice::kOpenCl:
      return {cv::dnn::DNN_BACKEND_OPENCV, cv::dnn::DNN_TARGET_OPENCL, "opencl"};
  }
  throw std::invalid_argument("OpenCvDnnSegmenter: unknown SegmenterDevice " +
                              std::to_string(static_cast<int>(device)));
}

std::string AvailableDevices() {
  std::string text = "cpu";
  if (!cv::dnn::getAvailableTargets(cv::dnn::DNN_BACKEND_CUDA).empty()) text += ", cuda";
  if (cv::ocl::haveOpenCL()) text += ", opencl";
  return text;
}

bool Available(const BackendChoice& choice) {
  if (choice.target == cv::dnn::DNN_TARGET_OPENCL && !cv::ocl::haveOpenCL()) return false;
  for (const cv::dnn::Target t : cv::dnn::getAvailableTargets(choice.backend)) {
    if (t == choice.target) return true;
  }
  return false;
}

}  // namespace

OpenCvDnnSegmenter::OpenCvDnnSegmenter(const SegmenterOptions& options)
    : info_(LoadSegmenterModelInfo(options.model_path)), preprocessor_(info_.input_size, info_.std_floor) {
  const BackendChoice choice = ChooseBackend(options.device);
  if (!Available(choice)) {
    throw std::invalid_argument(std::string("MakeSegmenter: device '") + choice.name +
                                "' has no OpenCV DNN backend in this OpenCV " + CV_VERSION +
                                " build; it has: " + AvailableDevices() +
                                " (use engine kLibTorch for CUDA with Debian's OpenCV)");
  }
  try {
    net_ = cv::dnn::readNetFromONNX(options.model_path);
  } catch (const cv::Exception& e) {
    throw std::invalid_argument("MakeSegmenter: cannot load ONNX model " + options.model_path + ": " +
                                e.what());
  }
  if (net_.empty()) {
    throw std::invalid_argument("MakeSegmenter: empty ONNX model " + options.model_path);
  }
  net_.setPreferableBackend(choice.backend);
  net_.setPreferableTarget(choice.target);
  cv::setNumThreads(options.threads);
  description_ = std::string("opencv-dnn/") + choice.name;

  // Warm-up, which also checks that the graph and the sidecar agree.
  const cv::Mat probe(info_.input_size, CV_32FC1, cv::Scalar(0.5));
  SegmentationOutput output;
  SegmentStatus status;
  try {
    status = Segment(probe, &output);
  } catch (const cv::Exception& e) {
    status = {false, e.what()};
  }
  if (!status.ok) {
    throw std::invalid_argument("MakeSegmenter: " + options.model_path +
                                " failed its first inference: " + status.message);
  }
}

SegmentStatus OpenCvDnnSegmenter::Segment(const cv::Mat& image, SegmentationOutput* output) {
  if (output == nullptr) return {false, "OpenCvDnnSegmenter::Segment: output is null"};
  if (SegmentStatus status = preprocessor_.Run(image); !status.ok) return status;
  const cv::Mat& input = preprocessor_.network_input();
  const int shape[] = {1, 1, input.rows, input.cols};
  // A 4-D header on the preprocessor's buffer: no copy.
  blob_ = cv::Mat(4, shape, CV_32F, const_cast<float*>(input.ptr<float>()));
  try {
    net_.setInput(blob_);
    net_.forward(logits_);
  } catch (const cv::Exception& e) {
    return {false, std::string("OpenCvDnnSegmenter::Segment: inference failed: ") + e.what()};
  }
  const int classes = class_count();
  if (logits_.dims != 4 || logits_.size[0] != 1 || logits_.size[1] != classes ||
      logits_.size[2] != input.rows || logits_.size[3] != input.cols || logits_.type() != CV_32F) {
    return {false, "OpenCvDnnSegmenter::Segment: network output shape does not match the sidecar (" +
                       std::to_string(classes) + " classes at " + std::to_string(input.cols) + " x " +
                       std::to_string(input.rows) + " px)"};
  }
  ProbabilitiesFromLogits(logits_.ptr<float>(), classes, input.size(), image.size(), output);
  return {};
}

}  // namespace ioct::host
