#include "libtorch_segmenter.h"

#include <ATen/Parallel.h>
#include <torch/cuda.h>
#include <torch/script.h>

#include <stdexcept>
#include <string>
#include <vector>

namespace ioct::host {
namespace {

/// Segmenter on a TorchScript module. Not thread-safe (one instance per thread).
class LibTorchSegmenter final : public Segmenter {
 public:
  explicit LibTorchSegmenter(const SegmenterOptions& options)
      : info_(LoadSegmenterModelInfo(options.model_path)),
        preprocessor_(info_.input_size, info_.std_floor),
        device_(torch::kCPU) {
    if (options.device == SegmenterDevice::kOpenCl) {
      throw std::invalid_argument("MakeSegmenter: libtorch has no OpenCL device; use kCpu or kCuda");
    }
    if (options.device == SegmenterDevice::kCuda) {
      if (!torch::cuda::is_available()) {
        throw std::invalid_argument(
            "MakeSegmenter: libtorch sees no CUDA device (a CPU-only libtorch such as Debian's, or no "
            "GPU); available devices: cpu. On a GPU machine build against its CUDA libtorch: "
            "-DTorch_DIR from python3 -c 'import torch; print(torch.utils.cmake_prefix_path)'");
      }
      device_ = torch::Device(torch::kCUDA);
    }
    at::set_num_threads(options.threads);
    try {
      module_ = torch::jit::load(options.model_path, device_);
    } catch (const c10::Error& e) {
      throw std::invalid_argument("MakeSegmenter: cannot load TorchScript model " + options.model_path +
                                  ": " + e.what_without_backtrace());
    }
    module_.eval();
    description_ = std::string("libtorch/") + (device_.is_cuda() ? "cuda" : "cpu");
    const cv::Mat probe(info_.input_size, CV_32FC1, cv::Scalar(0.5));
    SegmentationOutput output;
    if (SegmentStatus status = Segment(probe, &output); !status.ok) {
      throw std::invalid_argument("MakeSegmenter: " + options.model_path +
                                  " failed its first inference: " + status.message);
    }
  }

  SegmentStatus Segment(const cv::Mat& image, SegmentationOutput* output) override {
    if (output == nullptr) return {false, "LibTorchSegmenter::Segment: output is null"};
    if (SegmentStatus status = preprocessor_.Run(image); !status.ok) return status;
    const cv::Mat& input = preprocessor_.network_input();
    const int classes = class_count();
    try {
      c10::InferenceMode inference_mode;
      // A tensor on the preprocessor's buffer: no copy on the CPU.
      torch::Tensor x = torch::from_blob(const_cast<float*>(input.ptr<float>()),
                                         {1, 1, input.rows, input.cols}, torch::kFloat32);
      if (device_.is_cuda()) x = x.to(device_);
      inputs_.clear();
      inputs_.emplace_back(x);
      torch::Tensor logits = module_.forward(inputs_).toTensor();
      if (logits.dim() != 4 || logits.size(0) != 1 || logits.size(1) != classes ||
          logits.size(2) != input.rows || logits.size(3) != input.cols) {
        return {false, "LibTorchSegmenter::Segment: network output shape does not match the sidecar"};
      }
      logits_ = logits.to(torch::kCPU, torch::kFloat32).contiguous();
    } catch (const c10::Error& e) {
      return {false,
              std::string("LibTorchSegmenter::Segment: inference failed: ") + e.what_without_backtrace()};
    }
    ProbabilitiesFromLogits(logits_.data_ptr<float>(), classes, input.size(), image.size(), output);
    return {};
  }

  int class_count() const override { return static_cast<int>(info_.class_names.size()); }
  cv::Size input_size() const override { return info_.input_size; }
  std::string description() const override { return description_; }

 private:
  SegmenterModelInfo info_;
  SegmenterPreprocessor preprocessor_;
  torch::Device device_;
  torch::jit::script::Module module_;
  std::vector<torch::jit::IValue> inputs_;
  torch::Tensor logits_;
  std::string description_;
};

}  // namespace

std::unique_ptr<Segmenter> MakeLibTorchSegmenter(const SegmenterOptions& options) {
  return std::make_unique<LibTorchSegmenter>(options);
}

}  // namespace ioct::host
