#include "ioct/host/bscan_assembler.h"

#include <doctest/doctest.h>

#include <algorithm>
#include <random>
#include <string>

#include "allocation_guard.h"

namespace ioct::host {
namespace {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

VolumeGeometry SmallGeometry() {
  VolumeGeometry g;
  g.ascan_count = 16;
  g.bscan_count = 10;
  g.samples_per_ascan = 40;
  return g;
}

Volume SourceVolume(unsigned seed) {
  Volume volume(SmallGeometry(), SampleType::kUint8);
  std::mt19937 rng(seed);
  for (auto& v : volume.u8()) v = static_cast<std::uint8_t>(rng());
  return volume;
}

ioct::v1::BScan Message(const Volume& source, std::uint64_t volume_id, int j) {
  const VolumeGeometry& g = source.geometry();
  ioct::v1::BScan bscan;
  bscan.set_volume_id(volume_id);
  bscan.set_bscan_index(static_cast<std::uint32_t>(j));
  bscan.set_bscan_count(static_cast<std::uint32_t>(g.bscan_count));
  bscan.set_ascan_count(static_cast<std::uint32_t>(g.ascan_count));
  bscan.set_samples_per_ascan(static_cast<std::uint32_t>(g.samples_per_ascan));
  bscan.set_sample_type(ioct::v1::SAMPLE_TYPE_UINT8);
  bscan.set_spacing_x_um(g.spacing_x_um);
  bscan.set_spacing_y_um(g.spacing_y_um);
  bscan.set_spacing_z_um(g.spacing_z_um);
  const std::size_t per = static_cast<std::size_t>(g.ascan_count) * g.samples_per_ascan;
  bscan.set_payload(reinterpret_cast<const char*>(source.u8().data() + per * j), per);
  return bscan;
}

TEST_CASE("BScanAssembler rebuilds a volume from shuffled B-scans with its projection and lost B-scans") {
  const Volume source = SourceVolume(1);
  BScanAssembler assembler;
  std::vector<int> order = {3, 9, 0, 1, 7, 5, 2, 8};  // 4 and 6 never arrive
  const Clock::time_point t0 = Clock::now();
  for (int j : order) REQUIRE(assembler.Add(Message(source, 7, j), t0).ok());
  CHECK_FALSE(assembler.ready());
  CHECK_FALSE(assembler.Poll(t0 + milliseconds(100)));
  CHECK(assembler.Poll(t0 + milliseconds(200)));  // default timeout 200 ms after the first B-scan
  Volume volume;
  AxialProjection projection;
  AssembledVolumeInfo info;
  REQUIRE(assembler.TakeVolume(&volume, &projection, &info));
  CHECK(info.volume_id == 7);
  CHECK_FALSE(info.complete);
  CHECK(info.present_count == 8);
  CHECK(volume.LostBScans() == std::vector<int>{4, 6});
  for (int j : order)
    for (int i = 0; i < 16; ++i)
      for (int k = 0; k < 40; ++k) REQUIRE(volume.At(i, j, k) == source.At(i, j, k));
  // The incremental projection equals the whole-volume one of the assembled volume.
  AxialProjection reference;
  reference.Compute(volume, 1);
  CHECK(cv::norm(reference.image(), projection.image(), cv::NORM_INF) == 0.0);
  CHECK_FALSE(projection.row_present(4));
}

TEST_CASE("BScanAssembler hands out a complete volume at its last B-scan, reusing buffers") {
  BScanAssembler assembler;
  Volume volume;
  AxialProjection projection;
  AssembledVolumeInfo info;
  const std::uint8_t* first_buffer = nullptr;
  for (std::uint64_t id = 1; id <= 4; ++id) {
    const Volume source = SourceVolume(static_cast<unsigned>(id));
    for (int j = 0; j < 10; ++j) {
      CHECK_FALSE(assembler.ready());
      REQUIRE(assembler.Add(Message(source, id, j), Clock::now()).ok());
    }
    REQUIRE(assembler.TakeVolume(&volume, &projection, &info));
    CHECK(info.complete);
    CHECK(info.volume_id == id);
    CHECK(std::equal(volume.u8().begin(), volume.u8().end(), source.u8().begin()));
    if (id == 1) first_buffer = volume.u8().data();
    // Three buffers rotate (filling, ready, the caller's): the fourth volume reuses the first's memory.
    if (id == 4) CHECK(volume.u8().data() == first_buffer);
  }
}

TEST_CASE("BScanAssembler after Restart accepts volume ids from the start again in the buffers it had") {
  BScanAssembler assembler;
  Volume volume;
  AxialProjection projection;
  AssembledVolumeInfo info;
  std::vector<const std::uint8_t*> buffers;
  for (std::uint64_t id = 5; id <= 7; ++id) {
    const Volume source = SourceVolume(static_cast<unsigned>(id));
    for (int j = 0; j < 10; ++j) REQUIRE(assembler.Add(Message(source, id, j), Clock::now()).ok());
    REQUIRE(assembler.TakeVolume(&volume, &projection, &info));
    buffers.push_back(volume.u8().data());
  }
  const Volume half = SourceVolume(8);
  REQUIRE(assembler.Add(Message(half, 8, 0), Clock::now()).ok());  // a volume being filled is forgotten

  assembler.Restart();  // a new microscope session: its ids start at 1
  CHECK_FALSE(assembler.ready());
  CHECK_FALSE(assembler.filling());
  const Volume source = SourceVolume(1);
  for (int j = 0; j < 10; ++j) REQUIRE(assembler.Add(Message(source, 1, j), Clock::now()).ok());
  REQUIRE(assembler.TakeVolume(&volume, &projection, &info));
  CHECK(info.volume_id == 1);
  CHECK(info.complete);
  CHECK(std::equal(volume.u8().begin(), volume.u8().end(), source.u8().begin()));
  CHECK(std::find(buffers.begin(), buffers.end(), volume.u8().data()) != buffers.end());
  CHECK(assembler.dropped_volumes() == 0);
}

TEST_CASE("BScanAssembler hands out the old volume when a newer one starts and rejects stale B-scans") {
  const Volume a = SourceVolume(1), b = SourceVolume(2);
  BScanAssembler assembler;
  const Clock::time_point now = Clock::now();
  REQUIRE(assembler.Add(Message(a, 10, 0), now).ok());
  REQUIRE(assembler.Add(Message(a, 10, 1), now).ok());
  REQUIRE(assembler.Add(Message(b, 11, 0), now).ok());
  REQUIRE(assembler.ready());
  const AssemblerStatus stale = assembler.Add(Message(a, 10, 2), now);
  CHECK(stale.code == AssemblerCode::kStale);
  CHECK(assembler.Add(Message(b, 11, 0), now).code == AssemblerCode::kDuplicate);
  Volume volume;
  AxialProjection projection;
  AssembledVolumeInfo info;
  REQUIRE(assembler.TakeVolume(&volume, &projection, &info));
  CHECK(info.volume_id == 10);
  CHECK(info.present_count == 2);
  CHECK(assembler.filling_volume_id() == 11);
}

TEST_CASE("BScanAssembler rejects malformed B-scans with the reason") {
  const Volume source = SourceVolume(1);
  BScanAssembler assembler;
  ioct::v1::BScan bad = Message(source, 1, 0);
  bad.mutable_payload()->pop_back();
  AssemblerStatus status = assembler.Add(bad, Clock::now());
  CHECK(status.code == AssemblerCode::kInvalid);
  CHECK(status.message.find("payload") != std::string::npos);
  bad = Message(source, 1, 0);
  bad.set_bscan_index(10);
  CHECK(assembler.Add(bad, Clock::now()).code == AssemblerCode::kInvalid);
  bad = Message(source, 1, 0);
  bad.set_spacing_y_um(-1.0);
  CHECK(assembler.Add(bad, Clock::now()).code == AssemblerCode::kInvalid);
  bad = Message(source, 1, 0);
  bad.set_sample_type(ioct::v1::SAMPLE_TYPE_UNSPECIFIED);
  CHECK(assembler.Add(bad, Clock::now()).code == AssemblerCode::kInvalid);
  CHECK_THROWS_AS(BScanAssembler(BScanAssemblerOptions{.volume_timeout = milliseconds(0)}),
                  std::invalid_argument);
}

TEST_CASE("BScanAssembler rejects one B-scan asking for a 4 GiB volume before allocating it") {
  // One 8 MiB message (8192 A-scans of 1024 uint8 samples, each size within its own limit) that says
  // its volume has 512 B-scans: 4 GiB. It was once allocated at the first B-scan; allocations above
  // 64 MiB are refused in this test, so that now throws instead.
  ioct::v1::BScan big;
  big.set_volume_id(1);
  big.set_bscan_index(0);
  big.set_bscan_count(512);
  big.set_ascan_count(8192);
  big.set_samples_per_ascan(1024);
  big.set_sample_type(ioct::v1::SAMPLE_TYPE_UINT8);
  big.set_spacing_x_um(2.5);
  big.set_spacing_y_um(25.0);
  big.set_spacing_z_um(3.3);
  big.set_payload(std::string(std::size_t{8192} * 1024, '\0'));
  BScanAssembler assembler;
  AssemblerStatus status;
  {
    const testing::AllocationCap cap(std::size_t{64} << 20);
    status = assembler.Add(big, Clock::now());
    CHECK(cap.refused() == 0);
  }
  CHECK(status.code == AssemblerCode::kInvalid);
  CHECK_MESSAGE(status.message.find("max_volume_bytes") != std::string::npos, status.message);
  CHECK_FALSE(assembler.filling());
}

}  // namespace
}  // namespace ioct::host
