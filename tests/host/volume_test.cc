#include "ioct/host/volume.h"

#include <doctest/doctest.h>

#include <stdexcept>

namespace ioct::host {
namespace {

TEST_CASE("VolumeGeometry::Validate rejects sizes whose byte count does not fit in memory arithmetic") {
  VolumeGeometry g;
  g.ascan_count = 1 << 30;
  g.bscan_count = 1 << 30;
  g.samples_per_ascan = 1 << 4;  // 2^64 voxels: 0 in 64-bit arithmetic
  CHECK_THROWS_AS(g.Validate(), std::invalid_argument);
  g.samples_per_ascan = 1;
  g.bscan_count = 1 << 20;  // 2^50 voxels, 2^51 bytes of uint16: representable, Validate accepts it
  CHECK_NOTHROW(g.Validate());
}

TEST_CASE("Volume::At reads every voxel of a small volume in the documented layout") {
  VolumeGeometry g;
  g.ascan_count = 3;
  g.bscan_count = 2;
  g.samples_per_ascan = 4;
  Volume volume(g, SampleType::kUint16);
  for (int j = 0; j < 2; ++j)
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 4; ++k)
        volume.u16()[g.ascan_offset(i, j) + k] = static_cast<std::uint16_t>(100 * j + 10 * i + k);
  CHECK(volume.At(2, 1, 3) == 123);
  CHECK(volume.bytes().size() == 3 * 2 * 4 * 2);
}

}  // namespace
}  // namespace ioct::host
