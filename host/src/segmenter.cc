#include "ioct/host/segmenter.h"

#include <filesystem>
#include <stdexcept>
#include <string>

#include "opencv_dnn_segmenter.h"
#ifdef IOCT_HAVE_LIBTORCH
#include "libtorch_segmenter.h"
#endif

namespace ioct::host {
namespace {

constexpr int kMaxThreads = 256;

std::string EngineName(SegmenterEngine engine) {
  return engine == SegmenterEngine::kOpenCvDnn ? "kOpenCvDnn" : "kLibTorch";
}

}  // namespace

void SegmenterOptions::Validate() const {
  const auto fail = [](const std::string& what) {
    throw std::invalid_argument("SegmenterOptions::Validate: " + what);
  };
  if (engine != SegmenterEngine::kOpenCvDnn && engine != SegmenterEngine::kLibTorch) {
    fail("engine = " + std::to_string(static_cast<int>(engine)) + "; expected kOpenCvDnn or kLibTorch");
  }
  if (device != SegmenterDevice::kCpu && device != SegmenterDevice::kCuda &&
      device != SegmenterDevice::kOpenCl) {
    fail("device = " + std::to_string(static_cast<int>(device)) + "; expected kCpu, kCuda or kOpenCl");
  }
  if (threads < 1 || threads > kMaxThreads) {
    fail("threads = " + std::to_string(threads) + "; expected 1.." + std::to_string(kMaxThreads));
  }
  if (model_path.empty()) fail("model_path is empty; expected a .onnx or .pt file");
  const std::string extension = std::filesystem::path(model_path).extension().string();
  const std::string expected = engine == SegmenterEngine::kOpenCvDnn ? ".onnx" : ".pt";
  if (extension != expected) {
    fail("model_path '" + model_path + "' has extension '" + extension + "'; engine " + EngineName(engine) +
         " expects '" + expected + "'");
  }
  if (!std::filesystem::is_regular_file(model_path)) {
    fail("model_path '" + model_path + "' is not a readable file");
  }
}

std::unique_ptr<Segmenter> MakeSegmenter(const SegmenterOptions& options) {
  options.Validate();
  switch (options.engine) {
    case SegmenterEngine::kOpenCvDnn:
      return std::make_unique<OpenCvDnnSegmenter>(options);
    case SegmenterEngine::kLibTorch:
#ifdef IOCT_HAVE_LIBTORCH
      return MakeLibTorchSegmenter(options);
#else
      throw std::invalid_argument(
          "MakeSegmenter: engine kLibTorch is not in this build (CMake did not find Torch; install "
          "libtorch-dev or set Torch_DIR); available engines: kOpenCvDnn");
#endif
  }
  throw std::invalid_argument("MakeSegmenter: unknown engine " +
                              std::to_string(static_cast<int>(options.engine)));
}

}  // namespace ioct::host
