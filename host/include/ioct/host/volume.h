#pragma once
/// @file The iOCT volume container.
///
/// Frames and units (docs/architecture.md): I = voxel index grid, i along X (A-scan within a B-scan),
/// j along Y (B-scan index), k along Z (sample along the A-scan, into the eye). V = volume frame in
/// micrometres with the same axes and origin at the centre of voxel (0, 0, 0). Depth (Z) spacing is an
/// optical path length per sample; geometric depth is optical depth / n below the first interface.
/// Memory layout, stated once: each A-scan contiguous (k fastest), then i, then j:
///   offset(i, j, k) = (j * ascan_count + i) * samples_per_ascan + k.

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace ioct::host {

/// Sample type of the volume's voxels.
enum class SampleType { kUint8, kUint16 };

/// Bytes per sample of `type`.
std::size_t SampleBytes(SampleType type);

/// A continuous voxel coordinate (frame I). Distinct from a physical point (Eigen::Vector3d in um).
struct VoxelIndex {
  double i = 0.0;  ///< along X, A-scan index
  double j = 0.0;  ///< along Y, B-scan index
  double k = 0.0;  ///< along Z, sample index
};

/// Size and spacing of a volume.
struct VolumeGeometry {
  int ascan_count = 1000;        ///< X size: A-scans per B-scan
  int bscan_count = 100;         ///< Y size: B-scans per volume
  int samples_per_ascan = 1024;  ///< Z size: samples per A-scan
  double spacing_x_um = 2.5;
  double spacing_y_um = 25.0;
  double spacing_z_um = 3.3;  ///< optical path length per sample

  /// Throws std::invalid_argument naming the field when a size is < 1 or a spacing not finite and > 0,
  /// or when the sizes' product in bytes (2 per sample) overflows 64 bits.
  void Validate() const;
  std::size_t voxel_count() const;
  std::size_t ascan_offset(int i, int j) const {
    return (static_cast<std::size_t>(j) * ascan_count + i) * samples_per_ascan;
  }
  /// T_VI: voxel coordinate -> point in V (um, optical depth). Not a rigid transform.
  Eigen::Vector3d PointFromVoxel(const VoxelIndex& v) const {
    return {v.i * spacing_x_um, v.j * spacing_y_um, v.k * spacing_z_um};
  }
  /// T_IV: point in V (um, optical depth) -> continuous voxel coordinate.
  VoxelIndex VoxelFromPoint(const Eigen::Vector3d& p_V) const {
    return {p_V.x() / spacing_x_um, p_V.y() / spacing_y_um, p_V.z() / spacing_z_um};
  }
  bool operator==(const VolumeGeometry&) const = default;
};

/// A volume of samples with the layout above and a record of which B-scans are present.
/// Owns its memory; reuse one Volume across acquisitions to avoid allocation. Not thread-safe.
class Volume {
 public:
  Volume() = default;
  /// Allocates a zero-filled volume; all B-scans marked present. Throws on an invalid geometry.
  Volume(const VolumeGeometry& geometry, SampleType type);

  /// Re-shapes to `geometry`/`type`, reusing memory when large enough; contents zeroed, all present.
  void Reset(const VolumeGeometry& geometry, SampleType type);
  /// Re-shapes to `geometry`/`type` with `samples` (moved in, not copied) as its bytes; all present.
  /// Precondition: samples.size() == geometry.voxel_count() * SampleBytes(type) (checked, aborts).
  void Reset(const VolumeGeometry& geometry, SampleType type, std::vector<std::uint8_t>&& samples);

  const VolumeGeometry& geometry() const { return geometry_; }
  SampleType sample_type() const { return type_; }

  /// Raw bytes in the layout above (little-endian for uint16).
  std::span<std::uint8_t> bytes() { return bytes_; }
  std::span<const std::uint8_t> bytes() const { return bytes_; }

  /// Typed views; precondition: sample_type() matches (checked, aborts otherwise).
  std::span<std::uint8_t> u8();
  std::span<const std::uint8_t> u8() const;
  std::span<std::uint16_t> u16();
  std::span<const std::uint16_t> u16() const;

  /// Sample (i, j, k) as a double in the type's own scale; precondition: indices in range (checked).
  double At(int i, int j, int k) const;

  /// Whether B-scan j arrived (false: lost on the network or never acquired).
  bool bscan_present(int j) const { return bscan_present_.at(static_cast<std::size_t>(j)) != 0; }
  void set_bscan_present(int j, bool present) { bscan_present_.at(static_cast<std::size_t>(j)) = present; }
  /// Indices j of B-scans not present.
  std::vector<int> LostBScans() const;

 private:
  VolumeGeometry geometry_{};
  SampleType type_ = SampleType::kUint8;
  std::vector<std::uint8_t> bytes_;
  std::vector<std::uint8_t> bscan_present_;
};

}  // namespace ioct::host
