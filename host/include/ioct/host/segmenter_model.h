#pragma once
/// @file What every segmentation engine shares (issue 4): the model's sidecar description
/// (host/models/NAME.json, written by tools/train/export.py), the preprocessing used in training and
/// the softmax that turns the network's logits into class probabilities. Stated once here so OpenCV DNN
/// and libtorch cannot drift apart; tools/train/preprocessing.py is its Python twin.
///
/// Frames and units: images are in pixels of their own grid (rows, columns); no physical units here.

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "ioct/host/segmenter.h"

namespace ioct::host {

/// The sidecar JSON of a model: network input size, classes and preprocessing constants.
struct SegmenterModelInfo {
  std::string name;                      ///< "projection" or "bscan"
  cv::Size input_size;                   ///< network input (width = columns, height = rows), pixels
  std::vector<std::string> class_names;  ///< index = class id
  float std_floor = 1e-3F;               ///< floor of the standard deviation in the standardisation
};

/// Path of the sidecar of `model_path`: the same path with its extension replaced by ".json".
std::string SegmenterSidecarPath(const std::string& model_path);

/// Reads and checks the sidecar of `model_path`. Throws std::invalid_argument naming the file and the
/// offending key (missing file, input size not a positive multiple of 8, fewer than 2 classes,
/// unknown resize or normalisation, std_floor not finite and > 0).
SegmenterModelInfo LoadSegmenterModelInfo(const std::string& model_path);

/// Preprocessing exactly as in training (tools/train/preprocessing.py):
///  1. resize: when no axis grows, one cv::resize INTER_AREA (area averaging); otherwise each axis
///     separately, x (columns) first, INTER_AREA where it shrinks and INTER_LINEAR where it grows;
///  2. per-image standardisation (x - mean) / max(std, std_floor), population statistics.
/// Keeps its buffers between calls. Not thread-safe.
class SegmenterPreprocessor {
 public:
  SegmenterPreprocessor(cv::Size input_size, float std_floor);

  /// Writes the network input (CV_32F, input_size) into `network_input()`. `image` must be a
  /// non-empty single-channel CV_32F image (values in [0, 1]). Returns not ok, without throwing, for
  /// a wrong type or size or a non-finite mean or standard deviation (NaN or inf in the image).
  SegmentStatus Run(const cv::Mat& image);

  /// The last network input, row-major CV_32F with input_size; valid until the next Run().
  const cv::Mat& network_input() const { return network_input_; }
  cv::Size input_size() const { return input_size_; }

 private:
  SegmentStatus Standardise();  ///< step 2, in place on network_input_

  cv::Size input_size_;
  float std_floor_;
  cv::Mat resized_x_;
  cv::Mat network_input_;
};

/// Softmax over classes of logits laid out (class, row, column) contiguously (NCHW with N = 1) into
/// `output->probability` (one CV_32F map per class, reused when the size already matches) and sets
/// output's scale from `input_size` (the image passed to Segment) and `network_size`.
void ProbabilitiesFromLogits(const float* logits, int class_count, cv::Size network_size, cv::Size input_size,
                             SegmentationOutput* output);

}  // namespace ioct::host
