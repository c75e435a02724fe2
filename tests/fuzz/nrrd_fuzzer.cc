// libFuzzer target: arbitrary bytes as an NRRD file (attached header; raw or gzip payload) through
// ReadNrrd. Every input must come back as a status, within the volume cap, without reading outside a
// buffer; a volume read must match its geometry.
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "ioct/host/nrrd_io.h"
#include "memory_file.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  ioct::host::Volume volume;
  ioct::host::NrrdHeaderInfo info;
  const ioct::host::FileStatus status =
      ioct::host::ReadNrrd(ioct::fuzz::MemoryFileWith(data, size), &volume, &info);
  if (status.ok()) {
    const ioct::host::VolumeGeometry& g = volume.geometry();
    if (volume.bytes().size() != g.voxel_count() * ioct::host::SampleBytes(volume.sample_type()))
      std::abort();
    (void)volume.At(g.ascan_count - 1, g.bscan_count - 1, g.samples_per_ascan - 1);
  } else if (status.message().empty()) {
    std::abort();  // every failure names the file and the problem
  }
  return 0;
}
