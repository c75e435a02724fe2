#pragma once
/// @file The segmentation network interface (issue 4). Two networks implement it through the same
/// code: the projection network (classes: background, needle) on the axial projection image, and the
/// B-scan network (classes: background, needle, ILM, RPE) on a needle-aligned virtual B-scan.
/// Implementations: OpenCV DNN on ONNX (CPU default; CUDA/OpenCL where the OpenCV build has them) and
/// libtorch on TorchScript (CPU or CUDA), chosen by SegmenterOptions.
///
/// Frames and units: images are in pixels of their own grid. Output maps are at the network's
/// resolution; `SegmentationOutput::InputFromNetwork` maps a network pixel to an input pixel.

#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace ioct::host {

/// Which inference engine runs the network.
enum class SegmenterEngine { kOpenCvDnn, kLibTorch };
/// Where it runs.
enum class SegmenterDevice { kCpu, kCuda, kOpenCl };

/// Options for building a Segmenter. Aggregate with defaults; Validate() throws std::invalid_argument
/// naming the field and the accepted values.
struct SegmenterOptions {
  std::string model_path;          ///< .onnx for OpenCV DNN, .pt (TorchScript) for libtorch
  SegmenterEngine engine = SegmenterEngine::kOpenCvDnn;
  SegmenterDevice device = SegmenterDevice::kCpu;
  int threads = 2;                 ///< CPU threads for inference
  void Validate() const;
};

/// Probabilities per class at network resolution.
struct SegmentationOutput {
  std::vector<cv::Mat> probability;  ///< one CV_32F map per class, values in [0, 1], sum 1 per pixel
  double scale_x = 1.0;              ///< input pixels per network pixel along x (columns)
  double scale_y = 1.0;              ///< input pixels per network pixel along y (rows)
  /// Network pixel centre (u, v) -> input pixel coordinate (continuous, pixel centres at integers).
  cv::Point2d InputFromNetwork(double u, double v) const {
    return {(u + 0.5) * scale_x - 0.5, (v + 0.5) * scale_y - 0.5};
  }
};

/// Result status of one inference.
struct [[nodiscard]] SegmentStatus {
  bool ok = true;
  std::string message;  ///< why not ok
};

/// A segmentation network. Not thread-safe: one instance per thread. Buffers are reused between calls,
/// so `output`'s maps stay valid until the next Segment() call of the same instance.
class Segmenter {
 public:
  virtual ~Segmenter() = default;
  /// Segments a single-channel CV_32F image with values in [0, 1] (any size: resized to the network's
  /// input size inside, with the preprocessing used in training). Never throws.
  virtual SegmentStatus Segment(const cv::Mat& image, SegmentationOutput* output) = 0;
  virtual int class_count() const = 0;
  /// Network input size (width = columns, height = rows).
  virtual cv::Size input_size() const = 0;
  /// e.g. "opencv-dnn/cpu" or "libtorch/cuda".
  virtual std::string description() const = 0;
};

/// Builds the configured implementation. Throws std::invalid_argument (bad options, unreadable model,
/// or an engine/device this build lacks, saying which ones it has).
std::unique_ptr<Segmenter> MakeSegmenter(const SegmenterOptions& options);

}  // namespace ioct::host
