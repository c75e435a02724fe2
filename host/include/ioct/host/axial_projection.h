#pragma once
/// @file The axial projection image (DESIGN.md step 2; Dehghani et al., section on needle detection):
/// the mean of every A-scan over depth, an X x Y image in which the needle's shadow (or, in air, its
/// reflection) shows as a line. Updated one B-scan at a time as B-scans stream in, so it is ready when
/// the last one lands. Lost B-scans are masked (never mistaken for shadow) and, for the network, filled
/// by linear interpolation between the nearest present B-scans.
///
/// Frames and units: image pixel (column i, row j) = A-scan i of B-scan j (frame I); pixel (i, j) lies
/// at (i * spacing_x_um, j * spacing_y_um) in V. Values are in the volume's sample scale (0..255 for
/// uint8). The projection touches every voxel once: memory bandwidth is its limit.

#include <cstdint>
#include <opencv2/core.hpp>
#include <span>
#include <vector>

#include "ioct/host/volume.h"

namespace ioct::host {

/// Mean over depth of `ascan_count` contiguous A-scans of `samples_per_ascan` samples each (one B-scan
/// in the volume layout), written to `row[0..ascan_count)`. Uses SSE2 / AVX2 where available.
void ProjectBScanU8(const std::uint8_t* samples, int ascan_count, int samples_per_ascan, float* row);
/// The same for uint16 samples.
void ProjectBScanU16(const std::uint16_t* samples, int ascan_count, int samples_per_ascan, float* row);

/// The incremental axial projection of one volume. Not thread-safe (one owner, e.g. the assembler);
/// Compute() itself runs on several threads. No allocation after Reset() for the same geometry.
class AxialProjection {
 public:
  AxialProjection() = default;
  /// Sizes the image for `geometry` (reusing memory); every row marked not yet present.
  void Reset(const VolumeGeometry& geometry);

  /// Projects B-scan j from its samples (`bscan` holds ascan_count * samples_per_ascan samples of the
  /// volume's layout) and marks row j present. Precondition: Reset() with this geometry, j in range and
  /// `bscan` of the right size (checked).
  void AddBScan(int j, std::span<const std::uint8_t> bscan);
  void AddBScan(int j, std::span<const std::uint16_t> bscan);

  /// Projects every present B-scan of `volume` (Reset() to its geometry first when it differs), on
  /// `threads` threads (1..64; checked). Rows of lost B-scans are 0 and marked not present. With
  /// threads > 1 it starts threads - 1 std::threads per call (a small allocation each); volumes under
  /// 16 MiB per thread use fewer threads.
  void Compute(const Volume& volume, int threads = 2);

  /// Mean over depth per A-scan: CV_32F, rows = bscan_count, cols = ascan_count. Rows not present are 0.
  const cv::Mat& image() const { return image_; }
  /// Whether row j holds a projected B-scan.
  bool row_present(int j) const { return row_present_[static_cast<std::size_t>(j)] != 0; }
  int present_count() const;
  const VolumeGeometry& geometry() const { return geometry_; }

  /// The image for the projection network: image() / full_scale (e.g. 255 for uint8 volumes), clipped
  /// to [0, 1], each row not present replaced by linear interpolation between the nearest present rows
  /// (or a copy of the one present neighbour at an edge). All zero when no row is present. `out` is
  /// reused (CV_32F, same size as image()).
  void FilledForNetwork(double full_scale, cv::Mat* out) const;

 private:
  // Aborts (internal check) when j is out of range or the B-scan has the wrong number of samples.
  void CheckBScan(int j, std::size_t samples) const;
  VolumeGeometry geometry_{};
  cv::Mat image_;
  std::vector<std::uint8_t> row_present_;
};

}  // namespace ioct::host
