// libFuzzer target: a stream of ioct.v1.BScan messages through BScanAssembler::Add, Poll and
// TakeVolume. Input: records of [length: 2 bytes little-endian][serialized BScan]; the arrival time
// advances 30 ms per record, so the volume timeout (100 ms here) is reached too. The volume cap is
// lowered to 64 MiB so that memory stays within libFuzzer's limit while the cap's check is exercised.
#include <algorithm>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "ioct/host/bscan_assembler.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using Clock = ioct::host::BScanAssembler::Clock;
  ioct::host::BScanAssemblerOptions options;
  options.volume_timeout = std::chrono::milliseconds(100);
  options.max_volume_bytes = std::uint64_t{64} << 20;
  ioct::host::BScanAssembler assembler(options);
  ioct::host::Volume volume;
  ioct::host::AxialProjection projection;
  ioct::host::AssembledVolumeInfo info;
  Clock::time_point now{};
  ioct::v1::BScan bscan;
  for (std::size_t at = 0; at + 2 <= size;) {
    const std::size_t length = std::min<std::size_t>(data[at] | (data[at + 1] << 8), size - at - 2);
    at += 2;
    if (bscan.ParseFromArray(data + at, static_cast<int>(length))) (void)assembler.Add(bscan, now);
    at += length;
    now += std::chrono::milliseconds(30);
    if (assembler.Poll(now) && assembler.TakeVolume(&volume, &projection, &info)) {
      if (info.present_count > info.bscan_count) std::abort();
      const ioct::host::VolumeGeometry& g = volume.geometry();
      (void)volume.At(g.ascan_count - 1, g.bscan_count - 1, g.samples_per_ascan - 1);
    }
  }
  return 0;
}
