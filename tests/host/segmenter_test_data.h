#pragma once
// The stored export-drift reference of a shipped network (tools/train/export.py): an 8-bit input at
// its original size and PyTorch's class probabilities on it at network resolution.
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>
#include <string>
#include <vector>

namespace ioct::host::testing {

struct DriftReference {
  cv::Mat input;                     ///< CV_32F in [0, 1], the Segment() input
  std::vector<cv::Mat> probability;  ///< PyTorch's, one CV_32F map per class
  double tolerance = 0.0;            ///< max abs difference allowed
};

inline DriftReference LoadDriftReference(const std::string& models_dir, const std::string& name) {
  std::ifstream json_file(models_dir + "/" + name + "_drift.json");
  if (!json_file) throw std::runtime_error("missing " + name + "_drift.json in " + models_dir);
  const nlohmann::json json = nlohmann::json::parse(json_file);
  DriftReference reference;
  // 8-bit (u8 samples) or 16-bit (simulator projection, mean u8 sample * 256); input_scale -> [0, 1].
  const cv::Mat stored =
      cv::imread(models_dir + "/" + json.at("input_png").get<std::string>(), cv::IMREAD_UNCHANGED);
  if (stored.empty() || stored.channels() != 1) {
    throw std::runtime_error("cannot read the drift input of " + name + " as a single-channel PNG");
  }
  stored.convertTo(reference.input, CV_32F, json.at("input_scale").get<double>());
  const auto shape = json.at("shape_chw").get<std::vector<int>>();
  std::ifstream f32(models_dir + "/" + json.at("probability_f32").get<std::string>(), std::ios::binary);
  for (int c = 0; c < shape.at(0); ++c) {
    cv::Mat map(shape.at(1), shape.at(2), CV_32FC1);
    f32.read(reinterpret_cast<char*>(map.ptr<float>()),
             static_cast<std::streamsize>(map.total() * sizeof(float)));
    reference.probability.push_back(map);
  }
  if (!f32) throw std::runtime_error("short drift probability file of " + name);
  reference.tolerance = json.at("tolerance").get<double>();
  return reference;
}

/// Per-pixel argmax of class probability maps, CV_8U.
inline cv::Mat ArgmaxMask(const std::vector<cv::Mat>& probability) {
  cv::Mat mask(probability.at(0).size(), CV_8UC1, cv::Scalar(0));
  cv::Mat best = probability[0].clone();
  for (std::size_t c = 1; c < probability.size(); ++c) {
    const cv::Mat better = probability[c] > best;
    probability[c].copyTo(best, better);
    mask.setTo(static_cast<int>(c), better);
  }
  return mask;
}

}  // namespace ioct::host::testing
