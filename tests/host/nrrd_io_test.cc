#include "ioct/host/nrrd_io.h"

#include <doctest/doctest.h>
#include <unistd.h>
#include <zlib.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "allocation_guard.h"

namespace ioct::host {
namespace {

std::filesystem::path TestDir() {
  const auto dir = std::filesystem::temp_directory_path() / ("ioct_nrrd_test_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  return dir;
}

Volume PatternVolume(SampleType type) {
  VolumeGeometry g;
  g.ascan_count = 7;
  g.bscan_count = 5;
  g.samples_per_ascan = 11;
  g.spacing_x_um = 2.5;
  g.spacing_y_um = 25.0;
  g.spacing_z_um = 3.3;
  Volume volume(g, type);
  for (int j = 0; j < g.bscan_count; ++j) {
    for (int i = 0; i < g.ascan_count; ++i) {
      for (int k = 0; k < g.samples_per_ascan; ++k) {
        const std::size_t offset = g.ascan_offset(i, j) + k;
        const int value = (k * 31 + i * 7 + j * 13) % (type == SampleType::kUint8 ? 256 : 65536);
        if (type == SampleType::kUint8) {
          volume.u8()[offset] = static_cast<std::uint8_t>(value);
        } else {
          volume.u16()[offset] = static_cast<std::uint16_t>(value * 250);
        }
      }
    }
  }
  return volume;
}

void WriteText(const std::filesystem::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

}  // namespace

TEST_CASE("WriteNrrd and ReadNrrd round-trip raw and gzip volumes with their lost B-scans") {
  for (SampleType type : {SampleType::kUint8, SampleType::kUint16}) {
    for (NrrdEncoding encoding : {NrrdEncoding::kRaw, NrrdEncoding::kGzip}) {
      Volume volume = PatternVolume(type);
      volume.set_bscan_present(1, false);
      volume.set_bscan_present(3, false);
      const auto path = TestDir() / "roundtrip.nrrd";
      NrrdWriteOptions options;
      options.encoding = encoding;
      options.key_values["ioct_scene"] = "tissue";
      REQUIRE(WriteNrrd(path.string(), volume, options).ok());
      Volume read;
      NrrdHeaderInfo info;
      const FileStatus status = ReadNrrd(path.string(), &read, &info);
      REQUIRE_MESSAGE(status.ok(), status.message());
      CHECK(read.geometry() == volume.geometry());
      CHECK(read.sample_type() == type);
      CHECK(
          std::equal(read.bytes().begin(), read.bytes().end(), volume.bytes().begin(), volume.bytes().end()));
      CHECK(read.LostBScans() == std::vector<int>{1, 3});
      CHECK(info.key_values.at("ioct_scene") == "tissue");
      CHECK(info.encoding == (encoding == NrrdEncoding::kGzip ? "gzip" : "raw"));
      CHECK(info.space == "left-posterior-superior");
      CHECK(info.space_directions_mm[0][2] == doctest::Approx(-0.0033));
    }
  }
}

TEST_CASE(
    "ReadNrrd accepts a Slicer-style header with spacings, comments, origin, byte skip and big endian") {
  const auto path = TestDir() / "slicer.nrrd";
  std::string header =
      "NRRD0005\n# Complete NRRD file format specification at:\n# "
      "http://teem.sourceforge.net/nrrd/format.html\n"
      "type: unsigned short\ndimension: 3\nspace: left-posterior-superior\nsizes: 3 2 2\n"
      "spacings: 0.004 0.002 0.02\nkinds: domain domain domain\nendian: big\nencoding: raw\n"
      "space origin: (1.5,-2,3)\ncenterings: cell cell cell\nbyte skip: 4\n\n";
  std::string data = "SKIP";
  for (int n = 0; n < 12; ++n) {
    data.push_back(static_cast<char>(n));  // big-endian high byte
    data.push_back(static_cast<char>(1));  // low byte
  }
  WriteText(path, header + data);
  Volume volume;
  NrrdHeaderInfo info;
  const FileStatus status = ReadNrrd(path.string(), &volume, &info);
  REQUIRE_MESSAGE(status.ok(), status.message());
  CHECK(volume.geometry().samples_per_ascan == 3);
  CHECK(volume.geometry().spacing_z_um == doctest::Approx(4.0));
  CHECK(volume.geometry().spacing_x_um == doctest::Approx(2.0));
  CHECK(volume.geometry().spacing_y_um == doctest::Approx(20.0));
  CHECK(volume.At(0, 0, 0) == 1.0);
  CHECK(volume.At(1, 1, 2) == 11 * 256 + 1);
  CHECK(info.space_origin_mm[0] == doctest::Approx(1.5));
  CHECK(info.space_origin_mm[1] == doctest::Approx(-2.0));
  CHECK(volume.LostBScans().empty());
}

TEST_CASE("ReadNrrd reads a detached data file named relative to the header") {
  const auto dir = TestDir();
  WriteText(dir / "detached.nhdr",
            "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 1\nspacings: 0.001 0.001 0.001\n"
            "encoding: raw\ndata file: detached.raw\n");
  WriteText(dir / "detached.raw", std::string("\x01\x02\x03\x04", 4));
  Volume volume;
  const FileStatus status = ReadNrrd((dir / "detached.nhdr").string(), &volume);
  REQUIRE_MESSAGE(status.ok(), status.message());
  CHECK(volume.At(1, 0, 1) == 4.0);
}

TEST_CASE("ReadNrrd names the unsupported field, type or encoding and the truncated data") {
  const auto path = TestDir() / "bad.nrrd";
  const std::string base = "NRRD0004\ndimension: 3\nsizes: 2 2 2\nspacings: 0.001 0.001 0.001\n";
  struct Case {
    std::string header;
    FileCode code;
    std::string says;
  };
  const Case cases[] = {
      {base + "type: float\nencoding: raw\n\n", FileCode::kUnsupported, "type 'float'"},
      {base + "type: uchar\nencoding: bzip2\n\n", FileCode::kUnsupported, "encoding 'bzip2'"},
      {base + "type: uchar\nencoding: raw\nfancy field: 1\n\n", FileCode::kUnsupported, "fancy field"},
      {base + "type: uchar\nencoding: raw\n\nabc", FileCode::kFormat, "8 needed"},
      {"NRRD0004\ntype: uchar\ndimension: 2\nsizes: 2 2\nspacings: 1 1\nencoding: raw\n\n",
       FileCode::kUnsupported, "dimension 2"},
      {"P5\n", FileCode::kFormat, "magic"},
      {base + "type: uchar\nencoding: raw\nioct_lost_bscans:=0 9\n\n12345678", FileCode::kFormat, "'9'"},
  };
  for (const Case& c : cases) {
    WriteText(path, c.header);
    Volume volume;
    const FileStatus status = ReadNrrd(path.string(), &volume);
    CHECK(status.code() == c.code);
    CHECK_MESSAGE(status.message().find(c.says) != std::string::npos, status.message());
  }
  Volume volume;
  CHECK(ReadNrrd((TestDir() / "missing.nrrd").string(), &volume).code() == FileCode::kIo);
}

TEST_CASE("ReadNrrd refuses sizes whose byte count overflows 64 bits") {
  // 2^24 x 2^24 x 2^16 one-byte samples = 2^64 bytes, 0 in 64-bit arithmetic: once read as an empty
  // volume of that geometry, whose Volume::At then faulted.
  const auto path = TestDir() / "overflow.nrrd";
  WriteText(path,
            "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 16777216 16777216 65536\n"
            "spacings: 0.001 0.001 0.001\nencoding: raw\n\n");
  Volume volume;
  const FileStatus status = ReadNrrd(path.string(), &volume);
  CHECK(status.code() == FileCode::kUnsupported);
  CHECK_MESSAGE(status.message().find("limit 4 GiB") != std::string::npos, status.message());
}

TEST_CASE("ReadNrrd refuses a gzip payload too small for the declared volume, before allocating it") {
  // Header: 2048 x 2048 x 1024 uchar (4 GiB) with gzip encoding; data: a zlib stream of 16 zero
  // bytes (about 11 bytes). The 120-byte file once allocated the whole 4 GiB (12-17 s) before
  // inflating. Allocations above 16 MiB are refused in this test, so that now throws instead.
  std::vector<std::uint8_t> zeros(16, 0);
  std::vector<std::uint8_t> compressed(compressBound(zeros.size()));
  uLongf compressed_size = compressed.size();
  REQUIRE(compress(compressed.data(), &compressed_size, zeros.data(), zeros.size()) == Z_OK);
  compressed.resize(compressed_size);
  const auto path = TestDir() / "bomb.nrrd";
  WriteText(path,
            "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2048 2048 1024\n"
            "spacings: 0.001 0.001 0.001\nencoding: gzip\n\n" +
                std::string(compressed.begin(), compressed.end()));
  const auto start = std::chrono::steady_clock::now();
  Volume volume;
  FileStatus status;
  {
    const testing::AllocationCap cap(std::size_t{16} << 20);
    status = ReadNrrd(path.string(), &volume);
    CHECK(cap.refused() == 0);
  }
  CHECK(std::chrono::steady_clock::now() - start < std::chrono::seconds(1));
  CHECK(status.code() == FileCode::kFormat);
  CHECK_MESSAGE(status.message().find("1032") != std::string::npos, status.message());
}

TEST_CASE("ReadNrrd refuses a byte skip past the end of the file without overflowing the offset") {
  const auto path = TestDir() / "skip.nrrd";
  for (const char* skip : {"9223372036854775807", "100"}) {
    WriteText(path, std::string("NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\n"
                                "spacings: 0.001 0.001 0.001\nencoding: raw\nbyte skip: ") +
                        skip + "\n\n12345678");
    Volume volume;
    const FileStatus status = ReadNrrd(path.string(), &volume);
    CHECK(status.code() == FileCode::kFormat);
    CHECK_MESSAGE(status.message().find("8 needed") != std::string::npos, status.message());
  }
}

TEST_CASE("ReadNrrd refuses a detached data file that is not a regular file") {
  // A header naming /dev/zero (or a FIFO, or /dev/stdin) made the reader read a device that never
  // ends or blocks (noticed while writing the NRRD fuzz target, whose input lives in /proc/self/fd).
  const auto path = TestDir() / "device.nhdr";
  WriteText(path,
            "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nspacings: 0.001 0.001 0.001\n"
            "encoding: gzip\ndata file: /dev/zero\n\n");
  Volume volume;
  const FileStatus status = ReadNrrd(path.string(), &volume);
  CHECK(status.code() == FileCode::kUnsupported);
  CHECK_MESSAGE(status.message().find("not a regular file") != std::string::npos, status.message());
}

TEST_CASE("NrrdWriteOptions rejects a gzip level outside 1..9") {
  NrrdWriteOptions options;
  options.gzip_level = 0;
  CHECK_THROWS_AS(options.Validate(), std::invalid_argument);
}

}  // namespace ioct::host
