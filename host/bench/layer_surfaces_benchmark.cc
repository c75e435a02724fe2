// The layer-surface search (layer_surfaces.h) on synthetic B-scans (tests/host/synthetic_bscan.h) of the
// simulator's virtual B-scan size (1024 rows x 1000 columns, 3.3 x 2.5 um) and a Spectralis B-scan's
// (496 x 768, 3.9 x 11.8 um), and on the first shared Heidelberg .vol B-scan (skipped with a message
// when the data is absent).

#include <benchmark/benchmark.h>

#include <filesystem>

#include "../../tests/host/synthetic_bscan.h"
#include "ioct/host/heidelberg_vol_reader.h"
#include "ioct/host/layer_surfaces.h"

namespace {

void RunSearch(benchmark::State& state, const cv::Mat& image, const ioct::host::BScanSpacing& spacing) {
  ioct::host::LayerSurfaceWorkspace workspace;
  ioct::host::LayerBoundaries found;
  ioct::host::LayerSurfaceSummary summary;
  for (auto _ : state) {
    const bool ok = ioct::host::FindLayerSurfaces(image, spacing, {}, nullptr, nullptr, &found, &summary, &workspace);
    benchmark::DoNotOptimize(ok);
    benchmark::DoNotOptimize(found.ilm_px.data());
  }
  state.counters["ilm_seen"] = summary.ilm_confident;
  state.counters["rpe_seen"] = summary.rpe_confident;
}

void BM_LayerSurfacesSimulatorSize(benchmark::State& state) {
  ioct::host::testing::SyntheticBScanSpec spec;
  spec.rows = 1024;
  spec.columns = 1000;
  spec.row_pitch_um = 3.3;
  spec.column_pitch_um = 2.5;
  spec.ilm_um = [](int c) { return 1500.0 + 0.0002 * (c - 500.0) * (c - 500.0); };
  ioct::host::testing::SyntheticBScanTruth truth;
  RunSearch(state, ioct::host::testing::RenderSyntheticBScan(spec, &truth), {spec.row_pitch_um, spec.column_pitch_um});
}
BENCHMARK(BM_LayerSurfacesSimulatorSize)->Unit(benchmark::kMillisecond);

void BM_LayerSurfacesSpectralisSize(benchmark::State& state) {
  ioct::host::testing::SyntheticBScanSpec spec;
  spec.rows = 496;
  spec.columns = 768;
  spec.row_pitch_um = 3.9;
  spec.column_pitch_um = 11.8;
  ioct::host::testing::SyntheticBScanTruth truth;
  RunSearch(state, ioct::host::testing::RenderSyntheticBScan(spec, &truth), {spec.row_pitch_um, spec.column_pitch_um});
}
BENCHMARK(BM_LayerSurfacesSpectralisSize)->Unit(benchmark::kMillisecond);

void BM_LayerSurfacesRealHeidelberg(benchmark::State& state) {
  const std::filesystem::path file =
      std::filesystem::path(IOCT_DATA_DIR) / "heidelberg_vol/Willis_B_716_2.vol";
  ioct::host::HeidelbergVol vol;
  if (!std::filesystem::exists(file) || !ioct::host::ReadHeidelbergVol(file.string(), &vol).ok()) {
    state.SkipWithError(("real B-scan not available: " + file.string()).c_str());
    return;
  }
  cv::Mat display;
  ioct::host::DisplayScaled(vol.bscans[0].reflectivity, &display);
  RunSearch(state, display, {vol.header.spacing_z_um, vol.header.spacing_x_um});
}
BENCHMARK(BM_LayerSurfacesRealHeidelberg)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
