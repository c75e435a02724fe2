#include "ioct/host/npz_reader.h"

#include <doctest/doctest.h>
#include <zlib.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <numeric>

#include "allocation_guard.h"
#include "test_skip.h"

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
void Put64(std::vector<std::uint8_t>* b, std::uint64_t v) {
  Put32(b, static_cast<std::uint32_t>(v));
  Put32(b, static_cast<std::uint32_t>(v >> 32));
}

// The fields shared by a local file header (after its signature) and a central directory entry (after
// its signature and "version made by"): version needed, flags, method, time/date, CRC-32, compressed
// and uncompressed sizes, name length, extra length.
void PutEntryFields(std::vector<std::uint8_t>* b, std::uint16_t method, std::uint32_t crc,
                    std::uint32_t compressed, std::uint32_t uncompressed, std::size_t name_length,
                    std::size_t extra_length) {
  Put16(b, 45);  // version needed: 4.5, zip64
  Put16(b, 0);   // flags
  Put16(b, method);
  Put32(b, 0);  // time, date
  Put32(b, crc);
  Put32(b, compressed);
  Put32(b, uncompressed);
  Put16(b, static_cast<std::uint32_t>(name_length));
  Put16(b, static_cast<std::uint32_t>(extra_length));
}

// A one-member archive built field by field, for malformed sizes: local header at offset 0 with
// `name`, then `data`, then one central directory entry (whose sizes and zip64 extra field `extra` are
// given separately from the local header's), then the end-of-central-directory record (EOCD).
std::vector<std::uint8_t> OneMemberZip(const std::string& name, std::uint16_t method,
                                       const std::vector<std::uint8_t>& data, std::uint32_t compressed,
                                       std::uint32_t uncompressed, const std::vector<std::uint8_t>& extra) {
  std::vector<std::uint8_t> zip;
  Put32(&zip, 0x04034b50);  // [0, 30): local file header, sizes as in the central entry
  PutEntryFields(&zip, method, 0, compressed, uncompressed, name.size(), 0);
  zip.insert(zip.end(), name.begin(), name.end());  // [30, 30 + name): the name
  zip.insert(zip.end(), data.begin(), data.end());  // then the member data
  const std::uint32_t directory_offset = static_cast<std::uint32_t>(zip.size());
  Put32(&zip, 0x02014b50);  // central directory entry: signature, version made by, common fields
  Put16(&zip, 45);
  PutEntryFields(&zip, method, 0, compressed, uncompressed, name.size(), extra.size());
  Put16(&zip, 0);  // comment length
  Put16(&zip, 0);  // disk number start
  Put16(&zip, 0);  // internal attributes
  Put32(&zip, 0);  // external attributes
  Put32(&zip, 0);  // local header offset
  zip.insert(zip.end(), name.begin(), name.end());
  zip.insert(zip.end(), extra.begin(), extra.end());
  const std::uint32_t directory_size = static_cast<std::uint32_t>(zip.size()) - directory_offset;
  Put32(&zip, 0x06054b50);  // EOCD: signature, disk numbers (0, 0), entries (1, 1), size, offset, comment
  Put16(&zip, 0);
  Put16(&zip, 0);
  Put16(&zip, 1);
  Put16(&zip, 1);
  Put32(&zip, directory_size);
  Put32(&zip, directory_offset);
  Put16(&zip, 0);
  return zip;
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
      PutEntryFields(b, compress ? 8 : 0, crc, static_cast<std::uint32_t>(payload.size()),
                     static_cast<std::uint32_t>(content.size()), name.size(), 0);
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

TEST_CASE("ReadNpz refuses a zip64 compressed size that wraps the member's end past 2^64") {
  // The central entry's compressed size is 0xFFFFFFFF, so the zip64 extra field (id 0x0001, 8 bytes)
  // gives it: 2^64 - 8. Offset + size wraps to a small number that once passed the bounds check, and
  // the member data, a stored deflate block announcing 65,535 bytes, made zlib read that far past the
  // end of this ~130-byte file (ASan: heap-buffer-overflow).
  const std::vector<std::uint8_t> stored_block = {0x01, 0xFF, 0xFF, 0x00, 0x00};  // BFINAL, LEN, NLEN
  std::vector<std::uint8_t> extra;
  Put16(&extra, 0x0001);  // zip64 extended information
  Put16(&extra, 8);       // one field follows: the compressed size (the uncompressed one is not 0xFFFFFFFF)
  Put64(&extra, ~std::uint64_t{0} - 7);
  const std::string path = WriteTemp("ioct_npz_zip64_wrap.npz",
                                     OneMemberZip("data.npy", 8, stored_block, 0xFFFFFFFF, 65535, extra));
  std::map<std::string, NpyArray> members;
  const FileStatus status = ReadNpz(path, &members);
  CHECK(status.code() == FileCode::kFormat);
  CHECK_MESSAGE(status.message().find("outside the file") != std::string::npos, status.message());
  std::filesystem::remove(path);
}

TEST_CASE("ReadNpz refuses a zip64 end-of-central-directory record offset that wraps past 2^64") {
  // [0, 20): zip64 EOCD locator (signature 0x07064b50, disk, record offset 2^64 - 16, disk count);
  // [20, 42): EOCD with every field 0xFFFF / 0xFFFFFFFF, which sends the reader to the zip64 record.
  std::vector<std::uint8_t> zip;
  Put32(&zip, 0x07064b50);
  Put32(&zip, 0);
  Put64(&zip, ~std::uint64_t{0} - 15);
  Put32(&zip, 1);
  Put32(&zip, 0x06054b50);
  Put16(&zip, 0);
  Put16(&zip, 0);
  Put16(&zip, 0xFFFF);
  Put16(&zip, 0xFFFF);
  Put32(&zip, 0xFFFFFFFF);
  Put32(&zip, 0xFFFFFFFF);
  Put16(&zip, 0);
  const std::string path = WriteTemp("ioct_npz_zip64_record.npz", zip);
  std::map<std::string, NpyArray> members;
  const FileStatus status = ReadNpz(path, &members);
  CHECK(status.code() == FileCode::kFormat);
  CHECK_MESSAGE(status.message().find("outside the") != std::string::npos, status.message());
  std::filesystem::remove(path);
}

TEST_CASE("ReadNpz refuses a deflate member declaring more than 1032 times its size, before allocating") {
  // A 116-byte archive whose 2-byte member (an empty final fixed-Huffman block) claims 4 GiB - 1
  // uncompressed: it once allocated all of it (12-17 s) before inflating. Allocations above 1 MiB are
  // refused in this test, so the old behaviour throws std::bad_alloc here instead.
  const std::vector<std::uint8_t> empty_block = {0x03, 0x00};
  const std::string path =
      WriteTemp("ioct_npz_bomb.npz", OneMemberZip("data.npy", 8, empty_block, 2, 0xFFFFFFFF, {}));
  std::map<std::string, NpyArray> members;
  const auto start = std::chrono::steady_clock::now();
  FileStatus status;
  {
    const testing::AllocationCap cap(std::size_t{1} << 20);
    status = ReadNpz(path, &members);
    CHECK(cap.refused() == 0);
  }
  CHECK(std::chrono::steady_clock::now() - start < std::chrono::seconds(1));
  CHECK(status.code() == FileCode::kFormat);
  CHECK_MESSAGE(status.message().find("1032") != std::string::npos, status.message());
  std::filesystem::remove(path);
}

TEST_CASE("ReadNpz inflates a member of several MiB into a buffer that grows as the data arrive") {
  std::vector<std::uint8_t> data(3u << 20);
  for (std::size_t n = 0; n < data.size(); ++n) data[n] = static_cast<std::uint8_t>(n % 251);
  const std::string path =
      WriteTemp("ioct_npz_large.npz", Zip({{"data.npy", Npy("|u1", false, "(3, 1024, 1024)", data)}}, true));
  std::map<std::string, NpyArray> members;
  REQUIRE(ReadNpz(path, &members).ok());
  const NpyArray& array = members.at("data");
  CHECK(array.element_count() == data.size());
  CHECK(array.bytes == data);
  std::filesystem::remove(path);
}

TEST_CASE("ParseNpy refuses a shape whose element count overflows 64 bits") {
  std::vector<std::uint8_t> data(16);
  NpyArray array;
  // 2^32 x 2^32 elements of one byte: the product is 2^64, 0 in 64-bit arithmetic.
  const FileStatus status = ParseNpy(Npy("|u1", false, "(4294967296, 4294967296)", data), &array);
  CHECK(status.code() == FileCode::kFormat);
  CHECK_MESSAGE(status.message().find("(4294967296, 4294967296)") != std::string::npos, status.message());
}

TEST_CASE("ReadNeedleVolumeNpz reads the real needle volumes with the dataset's mean and pose") {
  const std::filesystem::path file = test::DataDir() / "laves_needle_oct" / "volumes" / "1565083725.747241.npz";
  if (!test::PresentOrSkip({file}, "a real Laves needle volume")) return;
  const std::string path = file.string();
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
