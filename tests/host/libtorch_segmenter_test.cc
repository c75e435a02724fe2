// Tests of host/src/libtorch_segmenter.cc: the TorchScript export run by libtorch gives the same masks
// (and probabilities within the drift tolerance) as the ONNX export run by OpenCV DNN.
#include <doctest/doctest.h>

#include <opencv2/core.hpp>
#include <string>

#include "ioct/host/segmenter.h"
#include "segmenter_test_data.h"
#include "test_skip.h"

namespace ioct::host {
namespace {

const std::string kModels = IOCT_HOST_MODELS_DIR;

}  // namespace

#ifdef IOCT_HAVE_LIBTORCH

TEST_CASE("libtorch and OpenCV DNN give the same masks on the stored inputs") {
  for (const std::string name : {"projection", "bscan"}) {
    CAPTURE(name);
    const testing::DriftReference reference = testing::LoadDriftReference(kModels, name);
    SegmenterOptions options;
    options.model_path = kModels + "/" + name + ".onnx";
    const auto opencv = MakeSegmenter(options);
    options.engine = SegmenterEngine::kLibTorch;
    options.model_path = kModels + "/" + name + ".pt";
    const auto torch = MakeSegmenter(options);
    CHECK(torch->description() == "libtorch/cpu");
    CHECK(torch->input_size() == opencv->input_size());
    SegmentationOutput from_opencv;
    SegmentationOutput from_torch;
    REQUIRE(opencv->Segment(reference.input, &from_opencv).ok);
    REQUIRE(torch->Segment(reference.input, &from_torch).ok);
    double max_difference = 0.0;
    for (std::size_t c = 0; c < from_torch.probability.size(); ++c) {
      max_difference = std::max(
          max_difference, cv::norm(from_torch.probability[c], from_opencv.probability[c], cv::NORM_INF));
      max_difference = std::max(max_difference,
                                cv::norm(from_torch.probability[c], reference.probability[c], cv::NORM_INF));
    }
    MESSAGE(name << ": max |libtorch - OpenCV|, |libtorch - PyTorch| = " << max_difference);
    CHECK(max_difference <= reference.tolerance);
    const cv::Mat differing =
        testing::ArgmaxMask(from_torch.probability) != testing::ArgmaxMask(from_opencv.probability);
    CHECK(cv::countNonZero(differing) == 0);
  }
}

TEST_CASE("LibTorchSegmenter names the devices it has when CUDA is missing") {
  SegmenterOptions options;
  options.engine = SegmenterEngine::kLibTorch;
  options.model_path = kModels + "/projection.pt";
  options.device = SegmenterDevice::kOpenCl;
  CHECK_THROWS_WITH_AS((void)MakeSegmenter(options), doctest::Contains("no OpenCL"), std::invalid_argument);
  options.device = SegmenterDevice::kCuda;
  try {
    const auto segmenter = MakeSegmenter(options);
    MESSAGE("CUDA present: " << segmenter->description());
    CHECK(segmenter->description() == "libtorch/cuda");
  } catch (const std::invalid_argument& e) {
    MESSAGE("skipped the CUDA run: " << std::string(e.what()));
    CHECK(std::string(e.what()).find("available devices: cpu") != std::string::npos);
  }
}

#else

TEST_CASE("libtorch segmenter tests are skipped: CMake did not find Torch") {
  ioct::test::Skip("this build has no libtorch (install libtorch-dev, tools/debian-packages-training.txt)");
}

#endif

}  // namespace ioct::host
