// The intelligent virtual B-scan through the default volume (1000 x 100 x 1024 uint8) along a diagonal
// needle line, pitch 2.5 um, and a general plane slice of the same size for comparison.

#include <benchmark/benchmark.h>

#include <random>

#include "ioct/host/plane_slice.h"
#include "ioct/host/virtual_bscan.h"

namespace {

const ioct::host::Volume& DefaultVolume() {
  static const ioct::host::Volume volume = [] {
    ioct::host::Volume v(ioct::host::VolumeGeometry{}, ioct::host::SampleType::kUint8);
    std::mt19937 rng(2);
    for (auto& s : v.u8()) s = static_cast<std::uint8_t>(rng());
    v.set_bscan_present(40, false);
    return v;
  }();
  return volume;
}

void BM_VirtualBScanDiagonal(benchmark::State& state) {
  const ioct::host::Volume& volume = DefaultVolume();
  ioct::host::VirtualBScan slice;
  const Eigen::Vector2d a(100.0, 50.0), b(2300.0, 2400.0);
  for (auto _ : state) {
    ioct::host::SampleVirtualBScan(volume, a, b, {.column_pitch_um = 2.5}, &slice);
    benchmark::DoNotOptimize(slice.image.data);
  }
  state.counters["columns"] = slice.columns();
}
BENCHMARK(BM_VirtualBScanDiagonal)->Unit(benchmark::kMillisecond);

// As in the closed loop: every volume's needle line has another length, so the slice has another
// column count each time (the buffers must not be allocated anew, each fresh page costs a fault).
void BM_VirtualBScanChangingLine(benchmark::State& state) {
  const ioct::host::Volume& volume = DefaultVolume();
  ioct::host::VirtualBScan slice;
  const Eigen::Vector2d a(100.0, 50.0);
  double end_x_um = 2300.0;
  for (auto _ : state) {
    end_x_um = end_x_um == 2300.0 ? 2290.0 : 2300.0;
    ioct::host::SampleVirtualBScan(volume, a, {end_x_um, 2400.0}, {.column_pitch_um = 2.5}, &slice);
    benchmark::DoNotOptimize(slice.image.data);
  }
  state.counters["columns"] = slice.columns();
}
BENCHMARK(BM_VirtualBScanChangingLine)->Unit(benchmark::kMillisecond);

void BM_PlaneSliceVerticalDiagonal(benchmark::State& state) {
  const ioct::host::Volume& volume = DefaultVolume();
  ioct::host::PlaneSlice slice;
  const auto plane =
      ioct::host::VerticalPlaneThroughLine(volume.geometry(), {100.0, 50.0}, {2300.0, 2400.0}, 2.5);
  for (auto _ : state) {
    ioct::host::SamplePlaneSlice(volume, plane, &slice);
    benchmark::DoNotOptimize(slice.image.data);
  }
}
BENCHMARK(BM_PlaneSliceVerticalDiagonal)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
