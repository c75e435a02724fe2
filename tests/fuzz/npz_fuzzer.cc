// libFuzzer target: arbitrary bytes as an .npz archive through ReadNeedleVolumeNpz (zip directory,
// zip64 fields, stored and deflate members, CRC, .npy headers, the (depth, y, x) mapping) and as one
// .npy image through ParseNpy.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>

#include "ioct/host/npz_reader.h"
#include "memory_file.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  ioct::host::NpyArray array;
  if (ioct::host::ParseNpy(std::span<const std::uint8_t>(data, size), &array).ok()) {
    if (array.bytes.size() != array.element_count() * array.element_bytes()) std::abort();
    if (array.element_count() > 0) (void)array.FlatAt(array.element_count() - 1);
  }
  ioct::host::Volume volume;
  ioct::host::NeedleRobotPose pose;
  const ioct::host::FileStatus status =
      ioct::host::ReadNeedleVolumeNpz(ioct::fuzz::MemoryFileWith(data, size), {}, &volume, &pose);
  if (status.ok()) {
    const ioct::host::VolumeGeometry& g = volume.geometry();
    (void)volume.At(g.ascan_count - 1, g.bscan_count - 1, g.samples_per_ascan - 1);
  } else if (status.message().empty()) {
    std::abort();
  }
  return 0;
}
