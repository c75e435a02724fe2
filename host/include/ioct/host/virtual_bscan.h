#pragma once
/// @file The intelligent virtual B-scan (paper step 4, Dehghani et al.): a vertical slice through a line
/// in the XY plane of the volume, all depths, sampled along the line at a chosen pitch by linear
/// interpolation between the adjacent A-scans (within a B-scan) and B-scans.
///
/// Frames and units: V = volume frame in micrometres (volume.h): x along the A-scans of a B-scan
/// (i * spacing_x_um), y across B-scans (j * spacing_y_um), z = optical depth (k * spacing_z_um),
/// origin at the centre of voxel (0, 0, 0). The slice image has rows = depth samples k (row r is at
/// z = r * spacing_z_um) and columns = positions along the line (column c at s = c * column_pitch_um
/// from the line's start). Intensities keep the volume's own scale (0..255 for uint8, 0..65535 for
/// uint16).
///
/// Lost B-scans (Volume::bscan_present false) are never read: a column between B-scans interpolates
/// between the nearest present B-scans on either side (or takes the one present B-scan when the other
/// side has none), and records the span between the B-scans it used.

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <vector>

#include "ioct/host/volume.h"

namespace ioct::host {

/// Options of SampleVirtualBScan. Aggregate with defaults; Validate() throws std::invalid_argument.
struct VirtualBScanOptions {
  /// Distance between output columns along the line, um. Accepted: finite, > 0.
  double column_pitch_um = 2.5;
  /// Upper bound on the column count, protecting against absurd lines. Accepted: >= 1.
  int max_columns = 8192;
  void Validate() const;
};

/// A virtual B-scan and its pixel-to-volume map T_VP (not rigid: pixel (column, row) -> point in V).
struct VirtualBScan {
  /// CV_32F, rows = samples_per_ascan (depth k), cols = column count. 0 in columns outside the volume.
  cv::Mat image;
  /// Per column, its (x, y) position in V, um (the line start plus c * column_pitch_um * direction).
  std::vector<Eigen::Vector2d> column_xy_um;
  /// Per column: 1 if inside the volume's XY extent and at least one present B-scan was used, else 0.
  std::vector<std::uint8_t> column_valid;
  /// Per column: distance in um along Y between the two present B-scans it was interpolated from
  /// (spacing_y_um with none lost nearby, 0 exactly on a B-scan, 2 spacings with one lost neighbour,
  /// ...; with a present B-scan on one side only, twice the distance to it). Infinite when invalid.
  std::vector<float> column_bscan_span_um;
  Eigen::Vector2d start_xy_um = Eigen::Vector2d::Zero();    ///< line start in V, um (column 0)
  Eigen::Vector2d direction_xy = Eigen::Vector2d::UnitY();  ///< unit direction along the line in XY
  double column_pitch_um = 2.5;                             ///< distance between columns, um
  double row_pitch_um = 3.3;                                ///< distance between rows (optical depth), um
  /// Internal tile buffer (16 columns x depth), kept so repeated calls do not allocate. Not a result.
  cv::Mat column_major_scratch;

  int columns() const { return image.cols; }
  int rows() const { return image.rows; }
  /// T_VP: continuous pixel (column, row) -> point in V (um, optical depth).
  Eigen::Vector3d PointFromPixel(double column, double row) const {
    const Eigen::Vector2d xy = start_xy_um + column * column_pitch_um * direction_xy;
    return {xy.x(), xy.y(), row * row_pitch_um};
  }
  /// Position along the line (um from the start) of a point in V, ignoring its depth.
  double AlongLineUm(const Eigen::Vector3d& p_V) const {
    return (p_V.head<2>() - start_xy_um).dot(direction_xy);
  }
};

/// The XY rectangle covered by the volume's A-scan centres, um: [0, (ascan_count-1) * spacing_x_um] x
/// [0, (bscan_count-1) * spacing_y_um].
Eigen::Vector4d VolumeExtentXyUm(const VolumeGeometry& geometry);

/// Clips the infinite line through `point_xy_um` with direction `direction_xy` (need not be unit, must
/// be non-zero) to the volume's XY extent. Returns false when the line misses it; otherwise sets
/// `start_xy_um`/`end_xy_um` so that end - start points along `direction_xy`.
[[nodiscard]] bool ClipLineToVolume(const VolumeGeometry& geometry, const Eigen::Vector2d& point_xy_um,
                                    const Eigen::Vector2d& direction_xy, Eigen::Vector2d* start_xy_um,
                                    Eigen::Vector2d* end_xy_um);

/// Samples the virtual B-scan from `start_xy_um` to `end_xy_um` (in V, um; the end is included when the
/// length is a multiple of the pitch). Column count = floor(length / pitch) + 1, clamped to
/// options.max_columns. A degenerate line (start == end) gives one column.
/// Reuses `out`'s buffers: no allocation once they are large enough. Throws std::invalid_argument only
/// on invalid options or non-finite end points (a programming error at the caller); never for lost
/// B-scans or lines partly outside the volume (those columns are marked in column_valid).
/// Thread safety: reads `volume` only; concurrent calls with distinct `out` are safe.
void SampleVirtualBScan(const Volume& volume, const Eigen::Vector2d& start_xy_um,
                        const Eigen::Vector2d& end_xy_um, const VirtualBScanOptions& options,
                        VirtualBScan* out);

/// Linear interpolation weights along Y at continuous B-scan coordinate `j`, skipping lost B-scans.
/// Sets the two B-scans (j0 <= j1) and the weight of j1; j0 == j1 with weight 0 when only one side
/// has a present B-scan. Returns false when no B-scan is present at all or `j` is outside
/// [0, bscan_count - 1]. `span_um` receives the span as in VirtualBScan::column_bscan_span_um.
/// Exposed for the tests.
[[nodiscard]] bool PresentBScanWeights(const Volume& volume, double j, int* j0, int* j1, double* w1,
                                       double* span_um);

}  // namespace ioct::host
