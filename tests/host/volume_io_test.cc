#include "ioct/host/volume_io.h"

#include <doctest/doctest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <vector>

#include "allocation_guard.h"
#include "ioct/host/nrrd_io.h"
#include "test_skip.h"

namespace ioct::host {
namespace {

TEST_CASE("VolumeFormatFromPath dispatches by extension, case-insensitively") {
  VolumeFormat format;
  REQUIRE(VolumeFormatFromPath("/a/b/scan.NRRD", &format));
  CHECK(format == VolumeFormat::kNrrd);
  REQUIRE(VolumeFormatFromPath("x.npz", &format));
  CHECK(format == VolumeFormat::kNpz);
  REQUIRE(VolumeFormatFromPath("x.vol", &format));
  CHECK(format == VolumeFormat::kHeidelbergVol);
  CHECK_FALSE(VolumeFormatFromPath("x.tif", &format));
}

TEST_CASE("ReadVolumeFile reads an NRRD written by WriteNrrd and names unknown extensions") {
  VolumeGeometry g;
  g.ascan_count = 5;
  g.bscan_count = 4;
  g.samples_per_ascan = 6;
  Volume written(g, SampleType::kUint8);
  for (std::size_t n = 0; n < written.u8().size(); ++n) written.u8()[n] = static_cast<std::uint8_t>(n);
  written.set_bscan_present(2, false);
  const std::string path = (std::filesystem::temp_directory_path() / "ioct_volume_io_test.nrrd").string();
  REQUIRE(WriteNrrd(path, written).ok());
  Volume read;
  VolumeFileInfo info;
  REQUIRE(ReadVolumeFile(path, {}, &read, &info).ok());
  CHECK(info.format == VolumeFormat::kNrrd);
  CHECK(read.geometry() == g);
  CHECK(read.LostBScans() == std::vector<int>{2});
  CHECK(read.At(4, 3, 5) == written.At(4, 3, 5));
  std::filesystem::remove(path);
  const FileStatus unknown = ReadVolumeFile("scan.tif", {}, &read);
  CHECK(unknown.code() == FileCode::kUnsupported);
  CHECK(unknown.message().find(".npz") != std::string::npos);
  CHECK(ReadVolumeFile("/nonexistent.npz", {}, &read).code() == FileCode::kIo);
}

TEST_CASE("ReadVolumeFile answers every prefix of the fuzz seeds with a status naming the file") {
  // The seeds (tests/fuzz/seeds: small valid .nrrd, .npz, .vol) cut at every length: each must read or
  // fail with a message that starts with the path, within 1 s, allocating no more than 16 MiB at once
  // (the contract ioct-host relies on for its exit status 2 and one-line message).
  const std::filesystem::path seeds = std::filesystem::path(IOCT_SOURCE_DIR) / "tests" / "fuzz" / "seeds";
  int files = 0;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(seeds)) {
    VolumeFormat format;
    if (!entry.is_regular_file() || !VolumeFormatFromPath(entry.path().string(), &format)) continue;
    ++files;
    std::ifstream in(entry.path(), std::ios::binary);
    const std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::string path =
        (std::filesystem::temp_directory_path() / ("ioct_prefix" + entry.path().extension().string()))
            .string();
    for (std::size_t length = 0; length <= bytes.size(); ++length) {
      std::ofstream(path, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(length));
      Volume volume;
      const auto start = std::chrono::steady_clock::now();
      FileStatus status;
      {
        const testing::AllocationCap cap(std::size_t{16} << 20);
        status = ReadVolumeFile(path, {}, &volume);
        REQUIRE(cap.refused() == 0);
      }
      REQUIRE(std::chrono::steady_clock::now() - start < std::chrono::seconds(1));
      if (length == bytes.size()) {
        CHECK_MESSAGE(status.ok(), status.message());
      } else if (!status.ok()) {
        REQUIRE_MESSAGE(status.message().rfind(path, 0) == 0, status.message());
      }
    }
    std::filesystem::remove(path);
  }
  CHECK(files >= 4);
}

TEST_CASE("ReadVolumeFile reads the real .vol and .npz files of the shared data") {
  const std::filesystem::path vol = test::DataDir() / "heidelberg_vol" / "Willis_B_716_0.vol";
  const std::filesystem::path npz = test::DataDir() / "laves_needle_oct" / "volumes" / "1565077565.9816186.npz";
  if (!test::PresentOrSkip({vol, npz}, "a real Heidelberg .vol and a real Laves .npz")) return;
  Volume volume;
  VolumeFileInfo info;
  REQUIRE(ReadVolumeFile(vol.string(), {}, &volume, &info).ok());
  CHECK(volume.geometry().ascan_count == 768);
  CHECK(volume.geometry().samples_per_ascan == 496);
  CHECK(info.heidelberg.bscans.size() == 1);
  REQUIRE(ReadVolumeFile(npz.string(), {}, &volume, &info).ok());
  CHECK(info.format == VolumeFormat::kNpz);
  CHECK(volume.geometry().spacing_z_um == doctest::Approx(3000.0 / 512.0));
  CHECK(info.robot_pose.present);
}

}  // namespace
}  // namespace ioct::host
