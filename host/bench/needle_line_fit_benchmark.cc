// Huber IRLS line fit of 1000 points (DESIGN.md figure: 35-45 us), 10 % outliers, and the top-1 %
// pixel selection from a 256 x 256 probability map.

#include <benchmark/benchmark.h>

#include <random>

#include "ioct/host/needle_line_fit.h"

namespace {

void BM_FitLineHuber(benchmark::State& state) {
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 5.0);
  std::uniform_real_distribution<double> along(0.0, 2000.0), far(100.0, 500.0);
  std::vector<Eigen::Vector2d> points;
  const Eigen::Vector2d d = Eigen::Vector2d(1.0, 0.4).normalized(), n(-d.y(), d.x());
  for (int k = 0; k < state.range(0); ++k) {
    points.push_back(along(rng) * d + (k % 10 == 0 ? far(rng) : noise(rng)) * n);
  }
  ioct::host::LineFitResult fit;
  for (auto _ : state) {
    fit = ioct::host::FitLineHuber(points, {}, {});
    benchmark::DoNotOptimize(fit);
  }
  state.counters["iterations"] = fit.summary.iterations;
}
BENCHMARK(BM_FitLineHuber)->Arg(1000)->Arg(5000)->Unit(benchmark::kMicrosecond);

void BM_SelectTopProbabilityPixels(benchmark::State& state) {
  cv::Mat probability(256, 256, CV_32F);
  cv::randu(probability, 0.0, 1.0);
  std::vector<float> scratch;
  std::vector<ioct::host::ProbablePixel> pixels;
  for (auto _ : state) {
    ioct::host::SelectTopProbabilityPixels(probability, 0.01, 0.5f, &scratch, &pixels);
    benchmark::DoNotOptimize(pixels.data());
  }
}
BENCHMARK(BM_SelectTopProbabilityPixels)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
