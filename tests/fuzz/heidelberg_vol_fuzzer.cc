// libFuzzer target: arbitrary bytes as a Heidelberg .vol file through ReadHeidelbergVol and, when it
// reads, VolumeFromHeidelberg.
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "ioct/host/heidelberg_vol_reader.h"
#include "memory_file.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  ioct::host::HeidelbergVol vol;
  const ioct::host::FileStatus status =
      ioct::host::ReadHeidelbergVol(ioct::fuzz::MemoryFileWith(data, size), &vol);
  if (status.ok()) {
    ioct::host::Volume volume;
    ioct::host::VolumeFromHeidelberg(vol, &volume);
    if (volume.geometry().bscan_count != vol.header.bscan_count) std::abort();
  } else if (status.message().empty()) {
    std::abort();
  }
  return 0;
}
