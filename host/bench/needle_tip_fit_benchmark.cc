// The 3-D tip fit (needle_tip_fit.h) around a prior 200 um behind the tip: on the synthetic needle volume
// of the pipeline tests (280 x 60 x 320, 5 x 20 x 4 um, a round-nosed needle over a flat retina) and on
// the first real Laves volume of ../shared/data (64 x 64 x 512, 47 um lateral pitch; skipped with a
// message when the data is absent).

#include <benchmark/benchmark.h>

#include <filesystem>

#include "../../tests/host/synthetic_needle_volume.h"
#include "ioct/host/needle_tip_fit.h"
#include "ioct/host/volume_io.h"

namespace {

void BM_FitNeedleTipSynthetic(benchmark::State& state) {
  ioct::host::Volume volume;
  const ioct::host::testing::SyntheticNeedle needle;
  ioct::host::testing::RenderSyntheticNeedle(needle, &volume);
  const Eigen::Vector3d d(std::cos(needle.theta_y_rad) * std::sin(needle.theta_z_rad),
                          std::cos(needle.theta_y_rad) * std::cos(needle.theta_z_rad),
                          std::sin(needle.theta_y_rad));
  ioct::host::NeedleTipFitScratch scratch;
  ioct::host::NeedleTipFit fit;
  for (auto _ : state) {
    fit = ioct::host::FitNeedleTip(volume, needle.p_VN_um - 200.0 * d, d, {}, &scratch);
    benchmark::DoNotOptimize(fit.p_VN_um.data());
  }
  state.counters["ok"] = fit.ok() ? 1 : 0;
  state.counters["examined_ascans"] = fit.corridor_ascans;
  state.counters["footprint_ascans"] = fit.footprint_ascans;
}
BENCHMARK(BM_FitNeedleTipSynthetic)->Unit(benchmark::kMillisecond);

void BM_FitNeedleTipRealLaves(benchmark::State& state) {
  const std::filesystem::path file = std::filesystem::path(IOCT_DATA_DIR) /
                                     "laves_needle_oct/volumes/1565083725.747241.npz";
  ioct::host::Volume volume;
  ioct::host::VolumeFileInfo info;
  if (!std::filesystem::exists(file) || !ioct::host::ReadVolumeFile(file.string(), {}, &volume, &info).ok()) {
    state.SkipWithError(("real volume not available: " + file.string()).c_str());
    return;
  }
  // The pipeline's prior on this volume (mid-shaft, ~1 mm behind the tip) and its axis.
  const Eigen::Vector3d prior(1666.0, 971.0, 1172.0);
  const Eigen::Vector3d d = Eigen::Vector3d(0.72, 0.62, 0.31).normalized();
  ioct::host::NeedleTipFitScratch scratch;
  ioct::host::NeedleTipFit fit;
  for (auto _ : state) {
    fit = ioct::host::FitNeedleTip(volume, prior, d, {}, &scratch);
    benchmark::DoNotOptimize(fit.p_VN_um.data());
  }
  state.counters["ok"] = fit.ok() ? 1 : 0;
  state.counters["moved_um"] = fit.moved_along_um;
  state.counters["footprint_ascans"] = fit.footprint_ascans;
}
BENCHMARK(BM_FitNeedleTipRealLaves)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
