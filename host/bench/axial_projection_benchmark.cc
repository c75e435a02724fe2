// Axial projection of the default volume (1000 x 100 x 1024 uint8, DESIGN.md) against this machine's
// memory read bandwidth, measured in the same run by a plain sum over a buffer of the same size.
// Goal (issue 5): projection bytes/s >= 80 % of the plain read's. Both report bytes_per_second.

#include <benchmark/benchmark.h>

#include <cstdint>
#include <cstring>
#include <random>
#include <thread>
#include <vector>

#include "ioct/host/axial_projection.h"

namespace {

const ioct::host::Volume& DefaultVolume() {
  static const ioct::host::Volume volume = [] {
    ioct::host::Volume v(ioct::host::VolumeGeometry{}, ioct::host::SampleType::kUint8);
    std::mt19937 rng(1);
    for (auto& s : v.u8()) s = static_cast<std::uint8_t>(rng());
    return v;
  }();
  return volume;
}

// The reference: sum every 64-bit word of the buffer (the compiler vectorises it), on `threads` threads.
std::uint64_t PlainSum(const std::uint64_t* words, std::size_t count, int threads) {
  std::vector<std::uint64_t> partial(static_cast<std::size_t>(threads), 0);
  auto work = [&](int t) {
    const std::size_t begin = count * t / threads, end = count * (t + 1) / threads;
    std::uint64_t a = 0, b = 0, c = 0, d = 0;
    std::size_t n = begin;
    for (; n + 4 <= end; n += 4) {
      a += words[n];
      b += words[n + 1];
      c += words[n + 2];
      d += words[n + 3];
    }
    for (; n < end; ++n) a += words[n];
    partial[static_cast<std::size_t>(t)] = a + b + c + d;
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(work, t);
  work(0);
  for (auto& thread : pool) thread.join();
  std::uint64_t sum = 0;
  for (auto p : partial) sum += p;
  return sum;
}

void BM_MemoryReadBandwidth(benchmark::State& state) {
  const auto bytes = DefaultVolume().bytes();
  const std::size_t words = bytes.size() / 8;
  std::vector<std::uint64_t> buffer(words);
  std::memcpy(buffer.data(), bytes.data(), words * 8);
  const int threads = static_cast<int>(state.range(0));
  for (auto _ : state) benchmark::DoNotOptimize(PlainSum(buffer.data(), words, threads));
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) *
                          static_cast<std::int64_t>(words * 8));
}
BENCHMARK(BM_MemoryReadBandwidth)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_AxialProjectionDefaultVolume(benchmark::State& state) {
  const ioct::host::Volume& volume = DefaultVolume();
  ioct::host::AxialProjection projection;
  projection.Compute(volume, 1);
  const int threads = static_cast<int>(state.range(0));
  for (auto _ : state) {
    projection.Compute(volume, threads);
    benchmark::DoNotOptimize(projection.image().data);
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) *
                          static_cast<std::int64_t>(volume.bytes().size()));
}
BENCHMARK(BM_AxialProjectionDefaultVolume)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// One B-scan as it arrives (the incremental update per message).
void BM_AxialProjectionOneBScan(benchmark::State& state) {
  const ioct::host::Volume& volume = DefaultVolume();
  ioct::host::AxialProjection projection;
  projection.Reset(volume.geometry());
  const std::size_t per = 1000 * 1024;
  for (auto _ : state) {
    projection.AddBScan(50, volume.u8().subspan(50 * per, per));
    benchmark::DoNotOptimize(projection.image().data);
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) * static_cast<std::int64_t>(per));
}
BENCHMARK(BM_AxialProjectionOneBScan)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
