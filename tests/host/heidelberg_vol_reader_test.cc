#include "ioct/host/heidelberg_vol_reader.h"

#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "allocation_guard.h"
#include "test_skip.h"

namespace ioct::host {
namespace {

std::filesystem::path DataFolder() {
  return test::DataDir() / "heidelberg_vol";
}

template <typename T>
void Put(std::vector<std::uint8_t>* bytes, std::size_t offset, T value) {
  std::memcpy(bytes->data() + offset, &value, sizeof(T));
}

// A 4 x 3 (SizeX x SizeZ) single-B-scan .vol with a 2 x 2 SLO and two boundary lines.
std::vector<std::uint8_t> TinyVol() {
  const int header = 256 + 2 * 4 * 4;
  std::vector<std::uint8_t> bytes(2048 + 4 + header + 4 * 3 * 4, 0);
  std::memcpy(bytes.data(), "HSF-OCT-103", 11);
  Put<std::int32_t>(&bytes, 12, 4);
  Put<std::int32_t>(&bytes, 16, 1);
  Put<std::int32_t>(&bytes, 20, 3);
  Put<double>(&bytes, 24, 0.01);
  Put<double>(&bytes, 40, 0.004);
  Put<std::int32_t>(&bytes, 48, 2);
  Put<std::int32_t>(&bytes, 52, 2);
  Put<std::int32_t>(&bytes, 100, header);
  bytes[2048] = 7;
  const std::size_t b = 2048 + 4;
  std::memcpy(bytes.data() + b, "HSF-BS-103", 10);
  Put<std::int32_t>(&bytes, b + 48, 2);
  Put<std::int32_t>(&bytes, b + 52, 256);
  for (int x = 0; x < 4; ++x) {
    Put<float>(&bytes, b + 256 + 4 * x, x == 2 ? 3.4e38f : 1.0f + x);  // ILM, column 2 invalid
    Put<float>(&bytes, b + 256 + 16 + 4 * x, 2.5f);                    // BM
  }
  for (int z = 0; z < 3; ++z)
    for (int x = 0; x < 4; ++x) Put<float>(&bytes, b + header + 4 * (z * 4 + x), 0.0625f * (z + 1));
  return bytes;
}

std::string WriteTemp(const std::vector<std::uint8_t>& bytes) {
  const std::string path = (std::filesystem::temp_directory_path() / "ioct_vol_test.vol").string();
  std::ofstream(path, std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  return path;
}

TEST_CASE("ReadHeidelbergVol reads header, image and boundary lines of a constructed file") {
  const std::string path = WriteTemp(TinyVol());
  HeidelbergVol vol;
  REQUIRE(ReadHeidelbergVol(path, &vol).ok());
  CHECK(vol.header.size_x == 4);
  CHECK(vol.header.size_z == 3);
  CHECK(vol.header.spacing_x_um == doctest::Approx(10.0));
  CHECK(vol.header.spacing_z_um == doctest::Approx(4.0));
  CHECK(vol.slo.at<std::uint8_t>(0, 0) == 7);
  REQUIRE(vol.bscans.size() == 1);
  const HeidelbergBScan& scan = vol.bscans[0];
  CHECK(scan.reflectivity.at<float>(2, 1) == doctest::Approx(0.1875));
  CHECK(scan.ilm_px[1] == doctest::Approx(2.0));
  CHECK(std::isnan(scan.ilm_px[2]));
  CHECK(scan.bm_px[3] == doctest::Approx(2.5));
  CHECK(std::isnan(scan.rnfl_px[0]));  // only two lines in the file
  Volume volume;
  VolumeFromHeidelberg(vol, &volume);
  CHECK(volume.At(1, 0, 0) == std::lround(255 * 0.5));  // 0.0625^0.25 = 0.5
  std::filesystem::remove(path);
}

TEST_CASE("ReadHeidelbergVol rejects a truncated file and a wrong magic") {
  std::vector<std::uint8_t> bytes = TinyVol();
  bytes.resize(bytes.size() - 8);
  HeidelbergVol vol;
  std::string path = WriteTemp(bytes);
  CHECK(ReadHeidelbergVol(path, &vol).code() == FileCode::kFormat);
  bytes = TinyVol();
  bytes[0] = 'X';
  path = WriteTemp(bytes);
  CHECK(ReadHeidelbergVol(path, &vol).code() == FileCode::kFormat);
  CHECK(ReadHeidelbergVol("/nonexistent.vol", &vol).code() == FileCode::kIo);
  std::filesystem::remove(path);
}

TEST_CASE("ReadHeidelbergVol refuses sizes and boundary lines the file cannot hold, before allocating") {
  // Regression for the checked arithmetic: these were refused before it too (the header's ranges keep
  // the products far below 2^64), and must stay refused without a large allocation.
  const testing::AllocationCap cap(std::size_t{1} << 20);
  struct Case {
    std::size_t offset;  // into the file (header fields at 12..100) or B-scan header (2052 + 48, + 52)
    std::int32_t value;
    std::string says;
  };
  const Case cases[] = {
      {12, 8192, "announces"},                  // SizeX: 8192 x 3 x 4 image bytes per B-scan
      {16, 8192, "announces"},                  // NumBScans
      {48, 8192, "announces"},                  // SizeXSlo: 8192 x 2 SLO bytes
      {2052 + 48, 0x7FFFFFFF, "do not fit"},    // NumSeg: 2^31 - 1 lines of 16 bytes
      {2052 + 48, -1, "do not fit"},            // NumSeg negative
      {2052 + 52, 0x7FFFFFFF, "do not fit"},    // OffSeg past the 288-byte B-scan header
      {2052 + 52, 256 + 16 + 1, "do not fit"},  // OffSeg: the second line would end 1 byte past it
  };
  for (const Case& c : cases) {
    std::vector<std::uint8_t> bytes = TinyVol();
    Put<std::int32_t>(&bytes, c.offset, c.value);
    const std::string path = WriteTemp(bytes);
    HeidelbergVol vol;
    const FileStatus status = ReadHeidelbergVol(path, &vol);
    CHECK(status.code() == FileCode::kFormat);
    CHECK_MESSAGE(status.message().find(c.says) != std::string::npos, status.message());
    std::filesystem::remove(path);
  }
  CHECK(cap.refused() == 0);
}

TEST_CASE("ReadHeidelbergVol boundary lines match the dataset's segmentation CSV") {
  for (const char* stem : {"Willis_B_716_0", "Willis_B_716_2"}) {
    const std::filesystem::path vol_path = DataFolder() / (std::string(stem) + ".vol");
    const std::filesystem::path csv_path = DataFolder() / (std::string(stem) + "_segmentation.csv");
    if (!test::PresentOrSkip({vol_path, csv_path}, "a real Heidelberg B-scan and its segmentation")) return;
    HeidelbergVol vol;
    REQUIRE(ReadHeidelbergVol(vol_path.string(), &vol).ok());
    REQUIRE(vol.bscans.size() == 1);
    CHECK(vol.header.size_x == 768);
    CHECK(vol.header.size_z == 496);
    std::ifstream csv(csv_path);
    std::string line;
    std::getline(csv, line);  // x,ILM,BM,RNFL_outer
    int rows = 0, valid = 0;
    while (std::getline(csv, line)) {
      std::stringstream fields(line);
      std::string x, ilm, bm;
      std::getline(fields, x, ',');
      std::getline(fields, ilm, ',');
      std::getline(fields, bm, ',');
      const std::size_t column = std::stoul(x);
      const float read_ilm = vol.bscans[0].ilm_px[column];
      const float read_bm = vol.bscans[0].bm_px[column];
      if (ilm.empty()) {
        REQUIRE(std::isnan(read_ilm));
      } else {
        REQUIRE(read_ilm == doctest::Approx(std::stod(ilm)).epsilon(1e-4));
        ++valid;
      }
      if (bm.empty()) {
        REQUIRE(std::isnan(read_bm));
      } else {
        REQUIRE(read_bm == doctest::Approx(std::stod(bm)).epsilon(1e-4));
      }
      ++rows;
    }
    CHECK(rows == 768);
    CHECK(valid > 500);
  }
}

}  // namespace
}  // namespace ioct::host
