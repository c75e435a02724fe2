#pragma once
/// @file Finding the needle and its tip in the needle-aligned virtual B-scan (DESIGN.md step 5, issue 5):
///  - ConnectedComponents: 8-connected components of a probability map above a threshold, so that the
///    pipeline fits the needle and not another bright structure that the network also calls needle (a
///    reflection artefact spanning the slice, the RPE);
///  - RefineTipAlongRidge: the tip end at the B-scan's full resolution from the needle's top-surface
///    reflection (the network runs at a quarter to a sixteenth of it), followed from the network's tip
///    until it fades into the background.
///
/// Frames and units: (s, z) = (along the virtual B-scan's line from its column 0, optical depth), um, as
/// in virtual_bscan.h; pixels only where named so.

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <vector>

#include "ioct/host/virtual_bscan.h"

namespace ioct::host {

/// Labels the 8-connected components of the pixels of `probability` (CV_32F) at or above `threshold`:
/// `labels` (reused, row-major, rows * cols) gets the component index 0.. or -1 for pixels below the
/// threshold; `stack` is scratch. Returns the component count. No allocation once the buffers are large
/// enough. Throws std::invalid_argument for a map that is not CV_32F.
int ConnectedComponents(const cv::Mat& probability, float threshold, std::vector<int>* labels,
                        std::vector<int>* stack);

/// Options of RefineTipAlongRidge. Aggregate with defaults; Validate() throws std::invalid_argument naming
/// the field and the accepted range.
struct RidgeTipOptions {
  /// How far beyond the network's tip the ridge is followed, um. Finite, >= 0.
  double search_ahead_um = 150.0;
  /// Shaft section behind the network's tip that sets the needle's reflection level, um. Finite, > 0.
  double reference_length_um = 150.0;
  /// Half height of the depth window around the axis in which the top surface is looked for, um.
  /// Finite, > 0.
  double window_half_height_um = 90.0;
  /// Largest depth step of the ridge from one column to the next beyond the shaft's slope, um (at least
  /// two rows are always allowed). Finite, > 0.
  double max_step_um = 8.0;
  /// Length along s averaged (a box of the nearest odd column count, at least 1) before the peak is
  /// taken, to tame speckle, um. Finite, >= 0.
  double smoothing_um = 12.0;
  /// The ridge ends where its peak falls below background + level * (needle - background). (0, 1).
  double level = 0.5;
  /// A gap below the level at least this long ends the ridge (shorter gaps are speckle fades), um; at
  /// least two columns. Finite, >= 0.
  double end_gap_um = 7.5;
  void Validate() const;
};

/// Result of RefineTipAlongRidge.
struct RidgeTip {
  bool refined = false;                                 ///< false: no ridge found; tip_sz_um is the input tip
  Eigen::Vector2d tip_sz_um = Eigen::Vector2d::Zero();  ///< ridge end (s, z), um
  double needle_level = 0.0;      ///< median peak along the reference shaft, sample units
  double background_level = 0.0;  ///< median peak in the window beyond the search, sample units
  int columns_followed = 0;       ///< columns beyond the network's tip that were still needle
};

/// Follows the needle's top-surface reflection in `bscan` (full resolution) from `tip_sz_um` (the
/// network's tip, (s, z) um) along `direction_sz` (unit, oriented towards the tip; its s component must
/// not be 0) and returns where it ends: s at the last column whose smoothed peak reaches the level, z at
/// that column's peak. The needle level is the median peak over the shaft behind the tip, the background
/// the median peak of columns beyond the search range (or, when they are outside the B-scan, above the
/// needle). Returns refined = false when the contrast is too low (needle level not above background),
/// the tip is outside the B-scan, or no column is valid. Never throws for data; no allocation (uses
/// `scratch`, reused).
/// `search_ahead_um` overrides options.search_ahead_um when larger (e.g. up to where the projection
/// saw the needle end).
RidgeTip RefineTipAlongRidge(const VirtualBScan& bscan, const Eigen::Vector2d& tip_sz_um,
                             const Eigen::Vector2d& direction_sz, const RidgeTipOptions& options,
                             std::vector<float>* scratch, double search_ahead_um = 0.0);

}  // namespace ioct::host
