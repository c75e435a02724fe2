// Benchmarks of the two segmentation networks (issue 4) with both engines, at the input sizes the
// pipeline passes: the axial projection (100 B-scans x 1000 A-scans) and a needle-aligned virtual
// B-scan (1024 depth rows x 1000 columns). Timed: Segment() = preprocessing + inference + softmax.
// Inputs are the stored drift inputs, prepared outside the timed loop. Results: docs/networks.md.
#include <benchmark/benchmark.h>

#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

#include "ioct/host/segmenter.h"

namespace ioct::host {
namespace {

const std::string kModels = IOCT_HOST_MODELS_DIR;

cv::Mat Input(const std::string& name, cv::Size size) {
  // 8-bit B-scan (u8 / 255) or 16-bit simulator projection (mean u8 sample * 256).
  const cv::Mat stored = cv::imread(kModels + "/" + name + "_drift_input.png", cv::IMREAD_UNCHANGED);
  cv::Mat image;
  stored.convertTo(image, CV_32F, stored.depth() == CV_16U ? 1.0 / (255.0 * 256.0) : 1.0 / 255.0);
  if (image.size() != size) cv::resize(image, image, size, 0.0, 0.0, cv::INTER_LINEAR);
  return image;
}

void Run(benchmark::State& state, const std::string& name, SegmenterEngine engine, cv::Size size) {
  SegmenterOptions options;
  options.engine = engine;
  options.threads = static_cast<int>(state.range(0));
  options.model_path = kModels + "/" + name + (engine == SegmenterEngine::kOpenCvDnn ? ".onnx" : ".pt");
  std::unique_ptr<Segmenter> segmenter;
  try {
    segmenter = MakeSegmenter(options);
  } catch (const std::exception& e) {
    state.SkipWithError(e.what());
    return;
  }
  const cv::Mat image = Input(name, size);
  SegmentationOutput output;
  for (auto _ : state) {
    const SegmentStatus status = segmenter->Segment(image, &output);
    if (!status.ok) {
      state.SkipWithError(status.message.c_str());
      return;
    }
    benchmark::DoNotOptimize(output.probability.front().data);
  }
  state.SetLabel(segmenter->description() + " net " + std::to_string(segmenter->input_size().width) + "x" +
                 std::to_string(segmenter->input_size().height));
}

void BM_ProjectionOpenCvDnn(benchmark::State& state) {
  Run(state, "projection", SegmenterEngine::kOpenCvDnn, {1000, 100});
}
void BM_BScanOpenCvDnn(benchmark::State& state) {
  Run(state, "bscan", SegmenterEngine::kOpenCvDnn, {1000, 1024});
}
BENCHMARK(BM_ProjectionOpenCvDnn)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_BScanOpenCvDnn)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

#ifdef IOCT_HAVE_LIBTORCH
void BM_ProjectionLibTorch(benchmark::State& state) {
  Run(state, "projection", SegmenterEngine::kLibTorch, {1000, 100});
}
void BM_BScanLibTorch(benchmark::State& state) {
  Run(state, "bscan", SegmenterEngine::kLibTorch, {1000, 1024});
}
BENCHMARK(BM_ProjectionLibTorch)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_BScanLibTorch)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
#endif

}  // namespace
}  // namespace ioct::host

BENCHMARK_MAIN();
