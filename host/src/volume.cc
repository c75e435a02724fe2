#include "ioct/host/volume.h"

#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>
#include <utility>

#include "checked_size.h"
#include "ioct/proto/check.h"

namespace ioct::host {

std::size_t SampleBytes(SampleType type) { return type == SampleType::kUint16 ? 2 : 1; }

void VolumeGeometry::Validate() const {
  auto check_size = [](const char* name, int value) {
    if (value < 1) {
      throw std::invalid_argument("VolumeGeometry::Validate: " + std::string(name) + " = " +
                                  std::to_string(value) + "; expected >= 1");
    }
  };
  auto check_spacing = [](const char* name, double value) {
    if (!std::isfinite(value) || value <= 0.0) {
      throw std::invalid_argument("VolumeGeometry::Validate: " + std::string(name) + " = " +
                                  std::to_string(value) + "; expected a finite value > 0 um");
    }
  };
  check_size("ascan_count", ascan_count);
  check_size("bscan_count", bscan_count);
  check_size("samples_per_ascan", samples_per_ascan);
  check_spacing("spacing_x_um", spacing_x_um);
  check_spacing("spacing_y_um", spacing_y_um);
  check_spacing("spacing_z_um", spacing_z_um);
  // Sizes straight from a file or a message: their product in bytes (uint16) must not wrap, or the
  // buffer would be smaller than the geometry and At() would read outside it.
  if (!CheckedProduct({static_cast<std::uint64_t>(ascan_count), static_cast<std::uint64_t>(bscan_count),
                       static_cast<std::uint64_t>(samples_per_ascan), 2})) {
    throw std::invalid_argument("VolumeGeometry::Validate: " + std::to_string(ascan_count) + " x " +
                                std::to_string(bscan_count) + " x " + std::to_string(samples_per_ascan) +
                                " samples: the byte count overflows 64 bits; expected a product below 2^63");
  }
}

std::size_t VolumeGeometry::voxel_count() const {
  return static_cast<std::size_t>(ascan_count) * bscan_count * samples_per_ascan;
}

Volume::Volume(const VolumeGeometry& geometry, SampleType type) { Reset(geometry, type); }

void Volume::Reset(const VolumeGeometry& geometry, SampleType type) {
  geometry.Validate();
  geometry_ = geometry;
  type_ = type;
  bytes_.assign(geometry.voxel_count() * SampleBytes(type), 0);
  bscan_present_.assign(static_cast<std::size_t>(geometry.bscan_count), 1);
}

void Volume::Reset(const VolumeGeometry& geometry, SampleType type, std::vector<std::uint8_t>&& samples) {
  geometry.Validate();
  IOCT_CHECK(samples.size() == geometry.voxel_count() * SampleBytes(type),
             "Volume::Reset: " + std::to_string(samples.size()) + " bytes for " +
                 std::to_string(geometry.voxel_count()) + " samples of " + std::to_string(SampleBytes(type)));
  geometry_ = geometry;
  type_ = type;
  bytes_ = std::move(samples);
  bscan_present_.assign(static_cast<std::size_t>(geometry.bscan_count), 1);
}

std::span<std::uint8_t> Volume::u8() {
  IOCT_CHECK(type_ == SampleType::kUint8, std::string("u8() on a uint16 volume"));
  return bytes_;
}
std::span<const std::uint8_t> Volume::u8() const {
  IOCT_CHECK(type_ == SampleType::kUint8, std::string("u8() on a uint16 volume"));
  return bytes_;
}
std::span<std::uint16_t> Volume::u16() {
  IOCT_CHECK(type_ == SampleType::kUint16, std::string("u16() on a uint8 volume"));
  return {reinterpret_cast<std::uint16_t*>(bytes_.data()), bytes_.size() / 2};
}
std::span<const std::uint16_t> Volume::u16() const {
  IOCT_CHECK(type_ == SampleType::kUint16, std::string("u16() on a uint8 volume"));
  return {reinterpret_cast<const std::uint16_t*>(bytes_.data()), bytes_.size() / 2};
}

double Volume::At(int i, int j, int k) const {
  const bool inside = i >= 0 && i < geometry_.ascan_count && j >= 0 && j < geometry_.bscan_count && k >= 0 &&
                      k < geometry_.samples_per_ascan;
  IOCT_CHECK(inside, "Volume::At(" + std::to_string(i) + ", " + std::to_string(j) + ", " + std::to_string(k) +
                         ") outside " + std::to_string(geometry_.ascan_count) + " x " +
                         std::to_string(geometry_.bscan_count) + " x " +
                         std::to_string(geometry_.samples_per_ascan));
  const std::size_t offset = geometry_.ascan_offset(i, j) + static_cast<std::size_t>(k);
  if (type_ == SampleType::kUint8) return bytes_[offset];
  std::uint16_t value;
  std::memcpy(&value, bytes_.data() + 2 * offset, 2);
  return value;
}

std::vector<int> Volume::LostBScans() const {
  std::vector<int> lost;
  for (int j = 0; j < geometry_.bscan_count; ++j) {
    if (!bscan_present_[static_cast<std::size_t>(j)]) lost.push_back(j);
  }
  return lost;
}

}  // namespace ioct::host
