// Tests of host/src/segmenter.cc (options, factory) and host/src/segmenter_model.cc (sidecar,
// preprocessing, softmax), against independent references.
#include "ioct/host/segmenter.h"

#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/dnn.hpp>
#include <random>
#include <string>

#include "ioct/host/segmenter_model.h"
#include "test_skip.h"

namespace ioct::host {
namespace {

const std::string kModels = IOCT_HOST_MODELS_DIR;

std::string ThrownMessage(const SegmenterOptions& options) {
  try {
    options.Validate();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

cv::Mat RandomImage(cv::Size size, unsigned seed) {
  cv::Mat image(size, CV_32FC1);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> uniform(0.0F, 1.0F);
  for (int r = 0; r < image.rows; ++r) {
    for (int c = 0; c < image.cols; ++c) image.at<float>(r, c) = uniform(rng);
  }
  return image;
}

}  // namespace

TEST_CASE("SegmenterOptions::Validate accepts the shipped models with the defaults") {
  SegmenterOptions options;
  options.model_path = kModels + "/projection.onnx";
  CHECK_NOTHROW(options.Validate());
  options.engine = SegmenterEngine::kLibTorch;
  options.model_path = kModels + "/bscan.pt";
  CHECK_NOTHROW(options.Validate());
}

TEST_CASE("SegmenterOptions::Validate names the thread count and its accepted range") {
  SegmenterOptions options;
  options.model_path = kModels + "/projection.onnx";
  options.threads = 0;
  const std::string message = ThrownMessage(options);
  CHECK(message.find("threads = 0") != std::string::npos);
  CHECK(message.find("1..256") != std::string::npos);
  options.threads = 257;
  CHECK_THROWS_AS(options.Validate(), std::invalid_argument);
}

TEST_CASE("SegmenterOptions::Validate rejects a model whose extension does not fit the engine") {
  SegmenterOptions options;
  options.model_path = kModels + "/projection.pt";
  CHECK(ThrownMessage(options).find("expects '.onnx'") != std::string::npos);
  options.engine = SegmenterEngine::kLibTorch;
  options.model_path = kModels + "/projection.onnx";
  CHECK(ThrownMessage(options).find("expects '.pt'") != std::string::npos);
}

TEST_CASE("SegmenterOptions::Validate rejects an empty or missing model path") {
  SegmenterOptions options;
  CHECK(ThrownMessage(options).find("model_path is empty") != std::string::npos);
  options.model_path = "/nonexistent/model.onnx";
  CHECK(ThrownMessage(options).find("not a readable file") != std::string::npos);
}

TEST_CASE("MakeSegmenter says which devices this OpenCV build has when CUDA is missing") {
  if (!cv::dnn::getAvailableTargets(cv::dnn::DNN_BACKEND_CUDA).empty()) {
    test::Skip("this OpenCV build has a CUDA backend");
    return;
  }
  SegmenterOptions options;
  options.model_path = kModels + "/projection.onnx";
  options.device = SegmenterDevice::kCuda;
  try {
    (void)MakeSegmenter(options);
    FAIL("MakeSegmenter accepted CUDA without an OpenCV CUDA backend");
  } catch (const std::invalid_argument& e) {
    const std::string message = e.what();
    CHECK(message.find("'cuda'") != std::string::npos);
    CHECK(message.find("it has: cpu") != std::string::npos);
  }
}

TEST_CASE("MakeSegmenter without libtorch in the build names the engines it has") {
#ifdef IOCT_HAVE_LIBTORCH
  test::Skip("this build has the libtorch engine (tests/host/libtorch_segmenter_test.cc)");
#else
  SegmenterOptions options;
  options.engine = SegmenterEngine::kLibTorch;
  options.model_path = kModels + "/projection.pt";
  CHECK_THROWS_WITH_AS((void)MakeSegmenter(options), doctest::Contains("available engines: kOpenCvDnn"),
                       std::invalid_argument);
#endif
}

TEST_CASE("LoadSegmenterModelInfo reads the shipped sidecars") {
  const SegmenterModelInfo projection = LoadSegmenterModelInfo(kModels + "/projection.onnx");
  CHECK(projection.name == "projection");
  CHECK(projection.class_names.size() == 2);
  CHECK(projection.class_names[1] == "needle");
  const SegmenterModelInfo bscan = LoadSegmenterModelInfo(kModels + "/bscan.pt");
  CHECK(bscan.class_names.size() == 4);
  CHECK(bscan.class_names[2] == "ilm");
  CHECK(bscan.class_names[3] == "rpe");
  CHECK(bscan.input_size.height % 8 == 0);
}

TEST_CASE("LoadSegmenterModelInfo names the file and the key of a bad sidecar") {
  const auto dir = std::filesystem::temp_directory_path() / "ioct_segmenter_test";
  std::filesystem::create_directories(dir);
  const std::string model = (dir / "bad.onnx").string();
  {
    std::ofstream(dir / "bad.json")
        << R"({"name": "x", "input_width_px": 12, "input_height_px": 64, "class_names": ["a", "b"],
              "std_floor": 0.001, "resize": "area_when_shrinking_linear_when_growing",
              "normalisation": "per_image_standardisation"})";
  }
  CHECK_THROWS_WITH_AS(LoadSegmenterModelInfo(model), doctest::Contains("multiples of 8"),
                       std::invalid_argument);
  { std::ofstream(dir / "bad.json") << R"({"name": "x"})"; }
  CHECK_THROWS_WITH_AS(LoadSegmenterModelInfo(model), doctest::Contains("bad.json"), std::invalid_argument);
  std::filesystem::remove_all(dir);
}

TEST_CASE(
    "LoadSegmenterModelInfo refuses sizes that are not whole pixel counts and a std_floor beyond a float") {
  // Found by ioct-fuzz-segmenter-model: "input_width_px": 1e10 went through nlohmann's unchecked cast to
  // int (undefined behaviour; UBSan: "outside the range of representable values of type 'int'"), and
  // 128.5 was read as 128.
  const auto dir = std::filesystem::temp_directory_path() / "ioct_segmenter_sizes_test";
  std::filesystem::create_directories(dir);
  const std::string model = (dir / "m.onnx").string();
  const auto sidecar = [&](const std::string& width, const std::string& std_floor) {
    std::ofstream(dir / "m.json") << R"({"name": "x", "input_width_px": )" << width
                                  << R"(, "input_height_px": 64, "class_names": ["a", "b"], "std_floor": )"
                                  << std_floor << R"(, "resize": "area_when_shrinking_linear_when_growing",
                                        "normalisation": "per_image_standardisation"})";
  };
  for (const char* width : {"1e10", "128.5", "-8", "4294967296", "true"}) {
    CAPTURE(width);
    sidecar(width, "0.001");
    CHECK_THROWS_WITH_AS(LoadSegmenterModelInfo(model), doctest::Contains("input_width_px"),
                         std::invalid_argument);
  }
  for (const char* std_floor : {"1e300", "1e-50", "0", "-1"}) {
    CAPTURE(std_floor);
    sidecar("128", std_floor);
    CHECK_THROWS_WITH_AS(LoadSegmenterModelInfo(model), doctest::Contains("std_floor"),
                         std::invalid_argument);
  }
  sidecar("128", "0.001");
  const SegmenterModelInfo info = LoadSegmenterModelInfo(model);
  CHECK(info.input_size == cv::Size(128, 64));
  CHECK(info.std_floor == doctest::Approx(0.001));
  std::filesystem::remove_all(dir);
}

TEST_CASE("SegmenterPreprocessor equals a brute-force block mean and standardisation") {
  // Integer shrink factors (1000 -> 125 columns, 96 -> 48 rows): area averaging is a block mean.
  const cv::Mat image = RandomImage({1000, 96}, 7);
  SegmenterPreprocessor preprocessor({125, 48}, 1e-3F);
  REQUIRE(preprocessor.Run(image).ok);
  const cv::Mat& out = preprocessor.network_input();
  REQUIRE(out.size() == cv::Size(125, 48));
  cv::Mat block(48, 125, CV_64FC1);
  for (int r = 0; r < 48; ++r) {
    for (int c = 0; c < 125; ++c) {
      double sum = 0.0;
      for (int dr = 0; dr < 2; ++dr) {
        for (int dc = 0; dc < 8; ++dc) sum += image.at<float>(2 * r + dr, 8 * c + dc);
      }
      block.at<double>(r, c) = sum / 16.0;
    }
  }
  double mean = cv::mean(block)[0];
  double variance = 0.0;
  for (int r = 0; r < 48; ++r) {
    for (int c = 0; c < 125; ++c) variance += std::pow(block.at<double>(r, c) - mean, 2);
  }
  const double stddev = std::sqrt(variance / (48.0 * 125.0));
  double max_error = 0.0;
  for (int r = 0; r < 48; ++r) {
    for (int c = 0; c < 125; ++c) {
      const double expected = (block.at<double>(r, c) - mean) / stddev;
      max_error = std::max(max_error, std::abs(expected - out.at<float>(r, c)));
    }
  }
  CHECK(max_error < 1e-4);
}

TEST_CASE("SegmenterPreprocessor keeps a flat image finite through the standard deviation floor") {
  SegmenterPreprocessor preprocessor({64, 64}, 1e-3F);
  REQUIRE(preprocessor.Run(cv::Mat(100, 1000, CV_32FC1, cv::Scalar(0.3))).ok);
  CHECK(cv::norm(preprocessor.network_input(), cv::NORM_INF) < 1e-3);
}

TEST_CASE("SegmenterPreprocessor reports NaN and wrong types without throwing") {
  SegmenterPreprocessor preprocessor({64, 64}, 1e-3F);
  cv::Mat image = RandomImage({200, 100}, 3);
  image.at<float>(50, 50) = std::numeric_limits<float>::quiet_NaN();
  SegmentStatus status = preprocessor.Run(image);
  CHECK_FALSE(status.ok);
  CHECK(status.message.find("NaN") != std::string::npos);
  status = preprocessor.Run(cv::Mat(64, 64, CV_8UC1, cv::Scalar(1)));
  CHECK_FALSE(status.ok);
  status = preprocessor.Run(cv::Mat());
  CHECK_FALSE(status.ok);
}

TEST_CASE("SegmenterPreprocessor reuses its network input buffer between calls") {
  SegmenterPreprocessor preprocessor({64, 128}, 1e-3F);
  REQUIRE(preprocessor.Run(RandomImage({500, 1024}, 1)).ok);
  const float* first = preprocessor.network_input().ptr<float>();
  REQUIRE(preprocessor.Run(RandomImage({300, 700}, 2)).ok);
  CHECK(preprocessor.network_input().ptr<float>() == first);
}

TEST_CASE("ProbabilitiesFromLogits equals the analytic softmax and sums to one per pixel") {
  const cv::Size size(16, 8);
  const int classes = 4;
  std::vector<float> logits(static_cast<std::size_t>(classes * size.area()));
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> uniform(-30.0F, 30.0F);
  for (float& l : logits) l = uniform(rng);
  SegmentationOutput output;
  ProbabilitiesFromLogits(logits.data(), classes, size, {64, 256}, &output);
  REQUIRE(output.probability.size() == 4);
  double max_error = 0.0;
  for (int p = 0; p < size.area(); ++p) {
    double denominator = 0.0;
    for (int c = 0; c < classes; ++c)
      denominator += std::exp(static_cast<double>(logits[c * size.area() + p]));
    double sum = 0.0;
    for (int c = 0; c < classes; ++c) {
      const double expected = std::exp(static_cast<double>(logits[c * size.area() + p])) / denominator;
      const double got = output.probability[c].ptr<float>()[p];
      max_error = std::max(max_error, std::abs(expected - got));
      sum += got;
    }
    CHECK(sum == doctest::Approx(1.0).epsilon(1e-5));
  }
  CHECK(max_error < 1e-6);
  CHECK(output.scale_x == doctest::Approx(4.0));
  CHECK(output.scale_y == doctest::Approx(32.0));
  // Pixel centres: network (0, 0) covers input columns 0..3, centre 1.5.
  CHECK(output.InputFromNetwork(0, 0).x == doctest::Approx(1.5));
  CHECK(output.InputFromNetwork(0, 0).y == doctest::Approx(15.5));
}

}  // namespace ioct::host
