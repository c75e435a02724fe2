// Render time of the default 1000 x 100 x 1024 uint8 volume (issue 3: well under 1 s on 2 cores).
// Inputs (the scene) are prepared outside the timed loop; the output volume is reused as in a closed loop.
#include <benchmark/benchmark.h>

#include "ioct/sim/renderer.h"
#include "ioct/sim/scene_parameters.h"

namespace {

void BM_RenderVolume(benchmark::State& state, ioct::sim::SceneKind kind) {
  const ioct::sim::SceneParameters scene = ioct::sim::RandomScene(kind, 3);
  ioct::sim::RenderOptions options;
  options.threads = static_cast<int>(state.range(0));
  ioct::host::Volume volume;
  ioct::sim::GroundTruth truth;
  ioct::sim::RenderVolume(scene, &volume, &truth, options);  // first touch of the memory
  for (auto _ : state) {
    ioct::sim::RenderVolume(scene, &volume, &truth, options);
    benchmark::DoNotOptimize(volume.bytes().data());
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations()) *
                          static_cast<int64_t>(volume.bytes().size()));
  state.counters["voxels"] = static_cast<double>(volume.bytes().size());
}

BENCHMARK_CAPTURE(BM_RenderVolume, tissue, ioct::sim::SceneKind::kTissue)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_RenderVolume, air, ioct::sim::SceneKind::kAir)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
