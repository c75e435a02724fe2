#pragma once
/// @file A slice of the volume along any plane (for the planner's second virtual B-scan through the
/// target and for the operator console), by trilinear interpolation.
///
/// Frames and units: V = volume frame in micrometres (volume.h), z = optical depth. The plane is given
/// by an origin p_VO (um) and two unit axes u_V, v_V; pixel (column c, row r) lies at
/// p_VO + c * pitch_u_um * u_V + r * pitch_v_um * v_V. Intensities keep the volume's scale.
/// Lost B-scans are never read: along Y the interpolation uses the nearest present B-scans on either
/// side (virtual_bscan.h, PresentBScanWeights).

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <vector>

#include "ioct/host/volume.h"

namespace ioct::host {

/// The plane and sampling grid of a slice. Aggregate; Validate() throws std::invalid_argument naming the
/// field and the accepted range.
struct PlaneSliceOptions {
  Eigen::Vector3d origin_um = Eigen::Vector3d::Zero();  ///< p_VO: position of pixel (0, 0) in V, um
  Eigen::Vector3d axis_u = Eigen::Vector3d::UnitX();    ///< column direction in V, unit length (1e-6)
  Eigen::Vector3d axis_v = Eigen::Vector3d::UnitZ();    ///< row direction in V, unit, orthogonal to u
  int columns = 256;                                    ///< accepted: 1..16384
  int rows = 256;                                       ///< accepted: 1..16384
  double pitch_u_um = 2.5;                              ///< column spacing, um; finite, > 0
  double pitch_v_um = 3.3;                              ///< row spacing, um; finite, > 0
  void Validate() const;
};

/// A sampled plane and its pixel-to-volume map T_VP (not rigid).
struct PlaneSlice {
  cv::Mat image;  ///< CV_32F rows x columns; 0 where not valid
  cv::Mat valid;  ///< CV_8U rows x columns; 255 where inside the volume with present B-scans, else 0
  PlaneSliceOptions plane;  ///< the plane it was sampled on
  /// T_VP: continuous pixel (column, row) -> point in V, um.
  Eigen::Vector3d PointFromPixel(double column, double row) const {
    return plane.origin_um + column * plane.pitch_u_um * plane.axis_u + row * plane.pitch_v_um * plane.axis_v;
  }
  /// Internal per-B-scan neighbour tables, kept to avoid allocation on repeated calls.
  std::vector<int> previous_present_scratch;
  std::vector<int> next_present_scratch;
};

/// Samples `options`' plane from `volume` into `out` (buffers reused). Throws std::invalid_argument on
/// invalid options only. Thread safety: reads `volume` only; distinct `out` per thread.
void SamplePlaneSlice(const Volume& volume, const PlaneSliceOptions& options, PlaneSlice* out);

/// The vertical plane (containing +Z) through the XY line from `start_xy_um` towards `end_xy_um`, from
/// depth 0 to the volume's full depth: the same grid as SampleVirtualBScan with pitch `pitch_um`.
PlaneSliceOptions VerticalPlaneThroughLine(const VolumeGeometry& geometry, const Eigen::Vector2d& start_xy_um,
                                           const Eigen::Vector2d& end_xy_um, double pitch_um);

}  // namespace ioct::host
