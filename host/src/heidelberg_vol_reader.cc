#include "ioct/host/heidelberg_vol_reader.h"

#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <optional>

#include "checked_size.h"

namespace ioct::host {
namespace {

constexpr std::size_t kFileHeaderBytes = 2048;
constexpr float kInvalidAbove = 1e30f;

template <typename T>
T Le(const std::vector<std::uint8_t>& bytes, std::size_t offset) {
  T value;
  std::memcpy(&value, bytes.data() + offset, sizeof(T));  // little-endian host (x86-64, arm64)
  return value;
}

float ValidOrNan(float value) {
  return std::isfinite(value) && value < kInvalidAbove ? value : std::numeric_limits<float>::quiet_NaN();
}

}  // namespace

FileStatus ReadHeidelbergVol(const std::string& path, HeidelbergVol* vol) {
  std::ifstream file(path, std::ios::binary | std::ios::ate);
  if (!file) return {FileCode::kIo, path + ": cannot open: " + std::strerror(errno)};
  const std::streamoff size = file.tellg();
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(std::max<std::streamoff>(size, 0)));
  file.seekg(0);
  if (!file.read(reinterpret_cast<char*>(bytes.data()), size)) return {FileCode::kIo, path + ": read failed"};
  const auto fail = [&](const std::string& what) {
    return FileStatus(FileCode::kFormat, path + ": " + what);
  };
  if (bytes.size() < kFileHeaderBytes) return fail("shorter than the 2048-byte .vol header");
  if (std::memcmp(bytes.data(), "HSF-OCT-", 8) != 0) return fail("not a Heidelberg .vol (magic)");
  HeidelbergVolHeader& h = vol->header;
  h.version.assign(reinterpret_cast<const char*>(bytes.data()),
                   strnlen(reinterpret_cast<const char*>(bytes.data()), 12));
  if (h.version.size() < 11 || h.version[8] != '1') {
    return {FileCode::kUnsupported, path + ": version '" + h.version + "'; accepted: HSF-OCT-1xx"};
  }
  h.size_x = Le<std::int32_t>(bytes, 12);
  h.bscan_count = Le<std::int32_t>(bytes, 16);
  h.size_z = Le<std::int32_t>(bytes, 20);
  h.spacing_x_um = 1000.0 * Le<double>(bytes, 24);
  h.distance_um = 1000.0 * Le<double>(bytes, 32);
  h.spacing_z_um = 1000.0 * Le<double>(bytes, 40);
  h.slo_width = Le<std::int32_t>(bytes, 48);
  h.slo_height = Le<std::int32_t>(bytes, 52);
  h.scan_pattern = Le<std::int32_t>(bytes, 96);
  h.bscan_header_bytes = Le<std::int32_t>(bytes, 100);
  auto in_range = [](int v, int low, int high) { return v >= low && v <= high; };
  if (!in_range(h.size_x, 1, 8192) || !in_range(h.bscan_count, 1, 8192) || !in_range(h.size_z, 1, 8192) ||
      !in_range(h.slo_width, 0, 8192) || !in_range(h.slo_height, 0, 8192) ||
      !in_range(h.bscan_header_bytes, 256, 1 << 20)) {
    return fail("header sizes out of range (SizeX " + std::to_string(h.size_x) + ", NumBScans " +
                std::to_string(h.bscan_count) + ", SizeZ " + std::to_string(h.size_z) + ", SLO " +
                std::to_string(h.slo_width) + " x " + std::to_string(h.slo_height) + ", BScanHdrSize " +
                std::to_string(h.bscan_header_bytes) + "); accepted sizes 1..8192, BScanHdrSize 256..1 MiB");
  }
  if (!std::isfinite(h.spacing_x_um) || !std::isfinite(h.spacing_z_um) || h.spacing_x_um <= 0.0 ||
      h.spacing_z_um <= 0.0 || !std::isfinite(h.distance_um) || h.distance_um < 0.0) {
    return fail("ScaleX, ScaleZ or Distance not finite and positive");
  }
  // Sizes x counts in checked arithmetic (the ranges above keep them far from 2^64 today; the check
  // keeps that true if the ranges change), all against the file's size before anything is allocated.
  const auto u64 = [](int value) { return static_cast<std::uint64_t>(value); };
  const std::optional<std::uint64_t> slo_size = CheckedProduct({u64(h.slo_width), u64(h.slo_height)});
  const std::optional<std::uint64_t> image_size = CheckedProduct({u64(h.size_x), u64(h.size_z), 4});
  const std::optional<std::uint64_t> per_bscan_size =
      image_size ? CheckedAdd(u64(h.bscan_header_bytes), *image_size) : std::nullopt;
  const std::optional<std::uint64_t> bscans_size =
      per_bscan_size ? CheckedMul(*per_bscan_size, u64(h.bscan_count)) : std::nullopt;
  const std::optional<std::uint64_t> payload_size =
      slo_size && bscans_size ? CheckedAdd(*slo_size, *bscans_size) : std::nullopt;
  if (!payload_size || !RangeInside(kFileHeaderBytes, *payload_size, bytes.size())) {
    return fail(std::to_string(bytes.size()) + " bytes; the header announces " +
                (payload_size ? std::to_string(kFileHeaderBytes + *payload_size) : std::string("over 2^64")) +
                " (2048 + SLO " + std::to_string(h.slo_width) + " x " + std::to_string(h.slo_height) + " + " +
                std::to_string(h.bscan_count) + " x (" + std::to_string(h.bscan_header_bytes) + " + " +
                std::to_string(h.size_x) + " x " + std::to_string(h.size_z) + " x 4))");
  }
  const std::size_t slo_bytes = static_cast<std::size_t>(*slo_size);
  const std::size_t image_bytes = static_cast<std::size_t>(*image_size);
  const std::size_t per_bscan = static_cast<std::size_t>(*per_bscan_size);
  vol->slo.create(h.slo_height, h.slo_width, CV_8U);
  if (slo_bytes > 0) std::memcpy(vol->slo.data, bytes.data() + kFileHeaderBytes, slo_bytes);
  vol->bscans.resize(static_cast<std::size_t>(h.bscan_count));
  for (int b = 0; b < h.bscan_count; ++b) {
    const std::size_t at = kFileHeaderBytes + slo_bytes + per_bscan * static_cast<std::size_t>(b);
    if (std::memcmp(bytes.data() + at, "HSF-BS-", 7) != 0) {
      return fail("B-scan " + std::to_string(b) + " header lacks the HSF-BS- magic");
    }
    HeidelbergBScan& scan = vol->bscans[static_cast<std::size_t>(b)];
    scan.start_x_um = 1000.0 * Le<double>(bytes, at + 16);
    scan.start_y_um = 1000.0 * Le<double>(bytes, at + 24);
    scan.end_x_um = 1000.0 * Le<double>(bytes, at + 32);
    scan.end_y_um = 1000.0 * Le<double>(bytes, at + 40);
    const int segment_count = Le<std::int32_t>(bytes, at + 48);
    const int segment_offset = Le<std::int32_t>(bytes, at + 52);
    scan.quality = Le<float>(bytes, at + 56);
    const std::size_t line_bytes = static_cast<std::size_t>(h.size_x) * 4;
    // Only the first three lines are read; all segment_count of them must lie inside this B-scan's header.
    const std::optional<std::uint64_t> lines_size =
        segment_count < 0 ? std::nullopt : CheckedMul(u64(segment_count), line_bytes);
    if (segment_offset < 0 || !lines_size ||
        !RangeInside(u64(segment_offset), *lines_size, u64(h.bscan_header_bytes))) {
      return fail("B-scan " + std::to_string(b) + ": " + std::to_string(segment_count) +
                  " boundary lines at offset " + std::to_string(segment_offset) + " do not fit its header");
    }
    std::vector<float>* lines[3] = {&scan.ilm_px, &scan.bm_px, &scan.rnfl_px};
    for (int s = 0; s < 3; ++s) {
      lines[s]->assign(static_cast<std::size_t>(h.size_x), std::numeric_limits<float>::quiet_NaN());
      if (s >= segment_count) continue;
      const std::size_t line_at = at + static_cast<std::size_t>(segment_offset) + s * line_bytes;
      for (int x = 0; x < h.size_x; ++x) {
        (*lines[s])[static_cast<std::size_t>(x)] = ValidOrNan(Le<float>(bytes, line_at + 4 * x));
      }
    }
    scan.reflectivity.create(h.size_z, h.size_x, CV_32F);
    const std::size_t image_at = at + static_cast<std::size_t>(h.bscan_header_bytes);
    std::memcpy(scan.reflectivity.data, bytes.data() + image_at, image_bytes);
    for (int z = 0; z < h.size_z; ++z) {
      float* row = scan.reflectivity.ptr<float>(z);
      for (int x = 0; x < h.size_x; ++x) row[x] = ValidOrNan(row[x]);
    }
  }
  return FileStatus::Ok();
}

void DisplayScaled(const cv::Mat& reflectivity, cv::Mat* display) {
  display->create(reflectivity.rows, reflectivity.cols, CV_32F);
  for (int z = 0; z < reflectivity.rows; ++z) {
    const float* in = reflectivity.ptr<float>(z);
    float* out = display->ptr<float>(z);
    for (int x = 0; x < reflectivity.cols; ++x) {
      const float v = in[x];
      out[x] = std::isfinite(v) && v > 0.0f ? std::min(1.0f, std::sqrt(std::sqrt(v))) : 0.0f;
    }
  }
}

void VolumeFromHeidelberg(const HeidelbergVol& vol, Volume* volume) {
  const HeidelbergVolHeader& h = vol.header;
  VolumeGeometry g;
  g.ascan_count = h.size_x;
  g.bscan_count = h.bscan_count;
  g.samples_per_ascan = h.size_z;
  g.spacing_x_um = h.spacing_x_um;
  g.spacing_y_um = h.distance_um > 0.0 ? h.distance_um : h.spacing_x_um;
  g.spacing_z_um = h.spacing_z_um;
  volume->Reset(g, SampleType::kUint8);
  std::uint8_t* data = volume->u8().data();
  cv::Mat display;
  for (int j = 0; j < h.bscan_count; ++j) {
    DisplayScaled(vol.bscans[static_cast<std::size_t>(j)].reflectivity, &display);
    for (int k = 0; k < h.size_z; ++k) {
      const float* row = display.ptr<float>(k);
      for (int i = 0; i < h.size_x; ++i) {
        data[g.ascan_offset(i, j) + k] = static_cast<std::uint8_t>(std::lround(255.0f * row[i]));
      }
    }
  }
}

}  // namespace ioct::host
