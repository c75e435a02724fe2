#include "ioct/host/npz_reader.h"

#include <doctest/doctest.h>
#include <zlib.h>

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <numeric>

namespace ioct::host {
namespace {

void Put16(std::vector<std::uint8_t>* b, std::uint32_t v) {
  b->push_back(v & 0xFF);
  b->push_back((v >> 8) & 0xFF);
}
void Put32(std::vector<std::uint8_t>* b, std::uint32_t v) {
  Put16(b, v & 0xFFFF);
  Put16(b, v >> 16);
}

// An .npy v1.0 image as numpy.lib.format writes it (header padded to a multiple of 64 bytes).
std::vector<std::uint8_t> Npy(const std::string& descr, bool fortran, const std::string& shape,
                              const std::vector<std::uint8_t>& data) {
  std::string header = "{'descr': '" + descr + "', 'fortran_order': " + (fortran ? "True" : "False") +
                       ", 'shape': " + shape + ", }";
  while ((10 + header.size() + 1) % 64 != 0) header += ' ';
  header += '\n';
  std::vector<std::uint8_t> out = {0x93, 'N', 'U', 'M', 'P', 'Y', 1, 0};
  Put16(&out, static_cast<std::uint32_t>(header.size()));
  out.insert(out.end(), header.begin(), header.end());
  out.insert(out.end(), data.begin(), data.end());
  return out;
}

// A minimal zip writer (PKWARE APPNOTE): local headers, data, central directory, EOCD.
std::vector<std::uint8_t> Zip(const std::vector<std::pair<std::string, std::vector<std::uint8_t>>>& files,
                              bool compress) {
  std::vector<std::uint8_t> zip, directory;
  for (const auto& [name, content] : files) {
    std::vector<std::uint8_t> payload = content;
    if (compress) {
      z_stream s{};
      REQUIRE(deflateInit2(&s, 6, Z_DEFLATED, -MAX_WBITS, 8, Z_DEFAULT_STRATEGY) == Z_OK);
      payload.resize(deflateBound(&s, content.size()));
      s.next_in = const_cast<Bytef*>(content.data());
      s.avail_in = static_cast<uInt>(content.size());
      s.next_out = payload.data();
      s.avail_out = static_cast<uInt>(payload.size());
      REQUIRE(::deflate(&s, Z_FINISH) == Z_STREAM_END);
      payload.resize(s.total_out);
      deflateEnd(&s);
    }
    const std::uint32_t crc = crc32(0, content.data(), static_cast<uInt>(content.size()));
    const std::uint32_t offset = static_cast<std::uint32_t>(zip.size());
    auto common = [&](std::vector<std::uint8_t>* b) {
      Put16(b, 20);
      Put16(b, 0);
      Put16(b, compress ? 8 : 0);
      Put32(b, 0);
      Put32(b, crc);
      Put32(b, static_cast<std::uint32_t>(payload.size()));
      Put32(b, static_cast<std::uint32_t>(content.size()));
      Put16(b, static_cast<std::uint32_t>(name.size()));
      Put16(b, 0);
    };
    Put32(&zip, 0x04034b50);
    common(&zip);
    zip.insert(zip.end(), name.begin(), name.end());
    zip.insert(zip.end(), payload.begin(), payload.end());
    Put32(&directory, 0x02014b50);
    Put16(&directory, 20);
    common(&directory);
    Put16(&directory, 0);
    Put16(&directory, 0);
    Put16(&directory, 0);
    Put32(&directory, 0);
    Put32(&directory, offset);
    directory.insert(directory.end(), name.begin(), name.end());
  }
  const std::uint32_t directory_offset = static_cast<std::uint32_t>(zip.size());
  zip.insert(zip.end(), directory.begin(), directory.end());
  Put32(&zip, 0x06054b50);
  Put16(&zip, 0);
  Put16(&zip, 0);
  Put16(&zip, static_cast<std::uint32_t>(files.size()));
  Put16(&zip, static_cast<std::uint32_t>(files.size()));
  Put32(&zip, static_cast<std::uint32_t>(directory.size()));
  Put32(&zip, directory_offset);
  Put16(&zip, 0);
  return zip;
}

std::string WriteTemp(const std::string& name, const std::vector<std::uint8_t>& bytes) {
  const std::string path = (std::filesystem::temp_directory_path() / name).string();
  std::ofstream(path, std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  return path;
}

// A (depth 4, y 3, x 2) uint8 array with value 100 k + 10 y + x, in C or Fortran memory order.
std::vector<std::uint8_t> Samples(bool fortran) {
  std::vector<std::uint8_t> data;
  if (fortran) {
    for (int x = 0; x < 2; ++x)
      for (int y = 0; y < 3; ++y)
        for (int k = 0; k < 4; ++k) data.push_back(static_cast<std::uint8_t>(50 * k + 10 * y + x));
  } else {
    for (int k = 0; k < 4; ++k)
      for (int y = 0; y < 3; ++y)
        for (int x = 0; x < 2; ++x) data.push_back(static_cast<std::uint8_t>(50 * k + 10 * y + x));
  }
  return data;
}

TEST_CASE("ReadNeedleVolumeNpz maps (depth, y, x) to the volume layout in both memory orders") {
  for (bool fortran : {false, true}) {
    for (bool deflate : {false, true}) {
      std::vector<std::uint8_t> pose_bytes(48);
      const double pose[6] = {0.5, -0.25, 1.0, 2.0, 3.0, 4.0};
      std::memcpy(pose_bytes.data(), pose, 48);  // little-endian host (x86, arm64)
      const std::string path = WriteTemp(
          "ioct_npz_test.npz", Zip({{"data.npy", Npy("|u1", fortran, "(4, 3, 2)", Samples(fortran))},
                                    {"pos.npy", Npy("<f8", false, "(6,)", pose_bytes)}},
                                   deflate));
      Volume volume;
      NeedleRobotPose robot;
      REQUIRE(ReadNeedleVolumeNpz(path, NeedleNpzOptions{.spacing_x_um = 10.0}, &volume, &robot).ok());
      CHECK(volume.geometry().samples_per_ascan == 4);
      CHECK(volume.geometry().bscan_count == 3);
      CHECK(volume.geometry().ascan_count == 2);
      CHECK(volume.geometry().spacing_x_um == 10.0);
      for (int j = 0; j < 3; ++j)
        for (int i = 0; i < 2; ++i)
          for (int k = 0; k < 4; ++k) REQUIRE(volume.At(i, j, k) == 50 * k + 10 * j + i);
      REQUIRE(robot.present);
      CHECK(robot.values[1] == -0.25);
      CHECK(robot.values[5] == 4.0);
      std::filesystem::remove(path);
    }
  }
}

TEST_CASE("ParseNpy reads float and uint16 arrays and rejects big-endian ones") {
  std::vector<std::uint8_t> data(8);
  const float values[2] = {1.5f, -2.0f};
  std::memcpy(data.data(), values, 8);
  NpyArray array;
  REQUIRE(ParseNpy(Npy("<f4", false, "(2,)", data), &array).ok());
  CHECK(array.FlatAt(1) == -2.0);
  REQUIRE(ParseNpy(Npy("<u2", true, "(2, 2)", data), &array).ok());
  CHECK(array.shape == std::vector<std::size_t>{2, 2});
  CHECK(array.element_count() == 4);
  const FileStatus big = ParseNpy(Npy(">u2", false, "(2, 2)", data), &array);
  CHECK(big.code() == FileCode::kUnsupported);
  CHECK(ParseNpy(Npy("<f8", false, "(4,)", data), &array).code() == FileCode::kFormat);  // short data
}

TEST_CASE("ReadNpz reports a corrupt member, a missing file and a non-zip file") {
  std::vector<std::uint8_t> zip = Zip({{"data.npy", Npy("|u1", false, "(4, 3, 2)", Samples(false))}}, false);
  zip[60] ^= 0xFF;  // a byte inside the stored member: CRC mismatch
  std::map<std::string, NpyArray> members;
  const std::string path = WriteTemp("ioct_npz_corrupt.npz", zip);
  const FileStatus corrupt = ReadNpz(path, &members);
  CHECK(corrupt.code() == FileCode::kFormat);
  CHECK(corrupt.message().find("CRC") != std::string::npos);
  CHECK(ReadNpz("/nonexistent/file.npz", &members).code() == FileCode::kIo);
  const std::string text = WriteTemp("ioct_npz_text.npz", std::vector<std::uint8_t>(100, 'a'));
  CHECK(ReadNpz(text, &members).code() == FileCode::kFormat);
  std::filesystem::remove(path);
  std::filesystem::remove(text);
}

TEST_CASE("ReadNeedleVolumeNpz reads the real needle volumes with the dataset's mean and pose") {
  const std::filesystem::path folder =
      std::filesystem::path(IOCT_SOURCE_DIR) / ".." / "shared" / "data" / "laves_needle_oct" / "volumes";
  const std::string path = (folder / "1565083725.747241.npz").string();
  if (!std::filesystem::exists(path)) {
    MESSAGE("skipped: " << path << " not present");
    return;
  }
  Volume volume;
  NeedleRobotPose pose;
  REQUIRE(ReadNeedleVolumeNpz(path, {}, &volume, &pose).ok());
  CHECK(volume.geometry().samples_per_ascan == 512);
  CHECK(volume.geometry().ascan_count == 64);
  CHECK(volume.geometry().bscan_count == 64);
  const auto u8 = volume.u8();
  const double mean = std::accumulate(u8.begin(), u8.end(), 0.0) / static_cast<double>(u8.size());
  CHECK(mean == doctest::Approx(4.964744567871094).epsilon(1e-9));  // volumes_summary.csv
  REQUIRE(pose.present);
  CHECK(pose.values[0] == doctest::Approx(0.83397).epsilon(1e-4));
  CHECK(pose.values[5] == doctest::Approx(3.06605).epsilon(1e-4));
}

}  // namespace
}  // namespace ioct::host
