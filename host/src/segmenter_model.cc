#include "ioct/host/segmenter_model.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>

#include "ioct/proto/check.h"

namespace ioct::host {
namespace {

// The preprocessing names tools/train/ioct_nets.py writes; anything else is a model this code would
// feed differently from training.
constexpr const char* kResize = "area_when_shrinking_linear_when_growing";
constexpr const char* kNormalisation = "per_image_standardisation";
constexpr int kMaxClasses = 16;

[[noreturn]] void Fail(const std::string& path, const std::string& what) {
  throw std::invalid_argument("LoadSegmenterModelInfo: " + path + ": " + what);
}

int Interpolation(int from, int to) { return to < from ? cv::INTER_AREA : cv::INTER_LINEAR; }

// An input size in pixels: a whole number checked before it becomes an int (nlohmann's get<int>() casts
// a double such as 1e10 unchecked, undefined behaviour found by ioct-fuzz-segmenter-model).
int SizePx(const std::string& path, const nlohmann::json& json, const char* key) {
  constexpr int kMaxSizePx = 1 << 16;
  const nlohmann::json& value = json.at(key);
  if (!value.is_number_integer() || value.get<std::int64_t>() < 0 || value.get<std::int64_t>() > kMaxSizePx) {
    Fail(path, std::string(key) + " = " + value.dump() + "; expected a whole number of pixels, 8.." +
                   std::to_string(kMaxSizePx) + " and a multiple of 8");
  }
  return static_cast<int>(value.get<std::int64_t>());
}

}  // namespace

std::string SegmenterSidecarPath(const std::string& model_path) {
  return std::filesystem::path(model_path).replace_extension(".json").string();
}

SegmenterModelInfo LoadSegmenterModelInfo(const std::string& model_path) {
  const std::string path = SegmenterSidecarPath(model_path);
  std::ifstream file(path);
  if (!file) Fail(path, "cannot open the model's sidecar JSON (written by tools/train/export.py)");
  nlohmann::json json;
  try {
    json = nlohmann::json::parse(file);
  } catch (const nlohmann::json::exception& e) {
    Fail(path, std::string("not valid JSON: ") + e.what());
  }
  SegmenterModelInfo info;
  double std_floor = 0.0;
  try {
    info.name = json.at("name").get<std::string>();
    info.input_size = {SizePx(path, json, "input_width_px"), SizePx(path, json, "input_height_px")};
    info.class_names = json.at("class_names").get<std::vector<std::string>>();
    std_floor = json.at("std_floor").get<double>();  // to a float below, once it is known to fit
    const auto resize = json.at("resize").get<std::string>();
    const auto normalisation = json.at("normalisation").get<std::string>();
    const auto output = json.value("output", std::string("logits"));
    if (resize != kResize) Fail(path, "resize = '" + resize + "'; expected '" + kResize + "'");
    if (normalisation != kNormalisation) {
      Fail(path, "normalisation = '" + normalisation + "'; expected '" + kNormalisation + "'");
    }
    if (output != "logits") Fail(path, "output = '" + output + "'; expected 'logits'");
  } catch (const nlohmann::json::exception& e) {
    Fail(path, std::string("missing or mistyped key: ") + e.what());
  }
  auto multiple_of_8 = [](int v) { return v >= 8 && v % 8 == 0; };
  if (!multiple_of_8(info.input_size.width) || !multiple_of_8(info.input_size.height)) {
    Fail(path, "input size " + std::to_string(info.input_size.width) + " x " +
                   std::to_string(info.input_size.height) + " px; expected positive multiples of 8");
  }
  if (info.class_names.size() < 2 || info.class_names.size() > kMaxClasses) {
    Fail(path, "class_names has " + std::to_string(info.class_names.size()) + "; expected 2.." +
                   std::to_string(kMaxClasses));
  }
  const bool fits_float =
      std::isfinite(std_floor) && std_floor > 0.0 && std_floor <= std::numeric_limits<float>::max();
  if (fits_float) info.std_floor = static_cast<float>(std_floor);
  if (!fits_float || !(info.std_floor > 0.0F)) {  // 1e-50 becomes 0.0F
    Fail(path, "std_floor = " + std::to_string(std_floor) + "; expected a finite value > 0 (a float)");
  }
  return info;
}

SegmenterPreprocessor::SegmenterPreprocessor(cv::Size input_size, float std_floor)
    : input_size_(input_size), std_floor_(std_floor) {
  if (input_size.width < 1 || input_size.height < 1 || !(std_floor > 0.0F)) {
    throw std::invalid_argument("SegmenterPreprocessor: input size " + std::to_string(input_size.width) +
                                " x " + std::to_string(input_size.height) + ", std_floor " +
                                std::to_string(std_floor) + "; expected sizes >= 1 and std_floor > 0");
  }
  network_input_.create(input_size_, CV_32FC1);
}

SegmentStatus SegmenterPreprocessor::Run(const cv::Mat& image) {
  if (image.empty() || image.type() != CV_32FC1) {
    return {false, "SegmenterPreprocessor: expected a non-empty single-channel CV_32F image, got type " +
                       std::to_string(image.type()) + " size " + std::to_string(image.cols) + " x " +
                       std::to_string(image.rows)};
  }
  // Same steps as tools/train/preprocessing.py resize_axes().
  if (image.cols >= input_size_.width && image.rows >= input_size_.height) {
    if (image.size() == input_size_) {
      image.copyTo(network_input_);
    } else {
      // Both axes shrink: one area resize (OpenCV's fast path for integer factors).
      cv::resize(image, network_input_, input_size_, 0.0, 0.0, cv::INTER_AREA);
    }
    return Standardise();
  }
  const cv::Mat* source = &image;
  if (image.cols != input_size_.width) {
    cv::resize(image, resized_x_, {input_size_.width, image.rows}, 0.0, 0.0,
               Interpolation(image.cols, input_size_.width));
    source = &resized_x_;
  }
  if (source->rows != input_size_.height) {
    cv::resize(*source, network_input_, input_size_, 0.0, 0.0,
               Interpolation(source->rows, input_size_.height));
  } else {
    source->copyTo(network_input_);
  }
  return Standardise();
}

SegmentStatus SegmenterPreprocessor::Standardise() {
  IOCT_CHECK(network_input_.isContinuous() && network_input_.size() == input_size_,
             "network input buffer lost its shape");
  cv::Scalar mean;
  cv::Scalar stddev;
  cv::meanStdDev(network_input_, mean, stddev);
  if (!std::isfinite(mean[0]) || !std::isfinite(stddev[0])) {
    return {false, "SegmenterPreprocessor: the image holds NaN or infinite values"};
  }
  const double scale = 1.0 / std::max(stddev[0], static_cast<double>(std_floor_));
  network_input_.convertTo(network_input_, CV_32F, scale, -mean[0] * scale);
  return {};
}

void ProbabilitiesFromLogits(const float* logits, int class_count, cv::Size network_size, cv::Size input_size,
                             SegmentationOutput* output) {
  IOCT_CHECK(logits != nullptr && output != nullptr && class_count >= 1 && class_count <= kMaxClasses,
             "ProbabilitiesFromLogits: null pointer or class_count " + std::to_string(class_count));
  output->probability.resize(static_cast<std::size_t>(class_count));
  std::array<float*, kMaxClasses> maps{};
  for (int c = 0; c < class_count; ++c) {
    cv::Mat& map = output->probability[static_cast<std::size_t>(c)];
    map.create(network_size, CV_32FC1);
    maps[static_cast<std::size_t>(c)] = map.ptr<float>();
  }
  const std::size_t pixels = static_cast<std::size_t>(network_size.area());
  for (std::size_t p = 0; p < pixels; ++p) {
    float max_logit = logits[p];
    for (int c = 1; c < class_count; ++c) max_logit = std::max(max_logit, logits[c * pixels + p]);
    float sum = 0.0F;
    for (int c = 0; c < class_count; ++c) {
      const float e = std::exp(logits[c * pixels + p] - max_logit);
      maps[static_cast<std::size_t>(c)][p] = e;
      sum += e;
    }
    const float inverse = 1.0F / sum;
    for (int c = 0; c < class_count; ++c) maps[static_cast<std::size_t>(c)][p] *= inverse;
  }
  output->scale_x = static_cast<double>(input_size.width) / network_size.width;
  output->scale_y = static_cast<double>(input_size.height) / network_size.height;
}

}  // namespace ioct::host
