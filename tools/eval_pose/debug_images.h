#pragma once
/// @file Diagnostic images of the needle pose pipeline's last estimate (issue 5): the axial projection
/// with the projection network's needle map, the virtual B-scan line and the tip; the virtual B-scan with
/// the B-scan network's needle pixels, the fitted axis and the tip. For looking at failures, not for
/// measurement.
///
/// Frames and units: images are drawn at the volume's physical aspect (um, optical depth), one display
/// pixel per `display_pixel_um`; the tips are points in V (um, optical depth).

#include <Eigen/Core>
#include <optional>
#include <string>

#include "ioct/host/needle_pose.h"

namespace ioct::eval {

/// What to draw besides the estimator's buffers.
struct DebugImageOptions {
  /// Display pixel size of the projection image, um; 0 = the smaller lateral spacing, made smaller when
  /// needed for an image at least 512 pixels across. >= 0.
  double projection_pixel_um = 0.0;
  /// Display pixel size of the virtual B-scan image, um; 0 = the volume's depth spacing. >= 0.
  double bscan_pixel_um = 0.0;
  /// The simulator's tip (optical depth), drawn in yellow when present.
  std::optional<Eigen::Vector3d> truth_p_VN_um;
};

/// Writes `prefix` + "_projection.png" and `prefix` + "_bscan.png" from the buffers of `estimator`'s last
/// Estimate() and its result `pose` on a volume of geometry `g`. Colours: grey = image, red = needle
/// probability, green = the virtual B-scan line (projection) / the fitted axis (B-scan), blue = the
/// estimated tip, yellow = the truth; and `prefix` + "_tip.png", a 400 x 400 um close-up of the virtual
/// B-scan around the estimated tip at 1 um per pixel with the tips as crosses; and `prefix` +
/// "_footprint.png", the 3-D tip fit's A-scans (needle_tip_fit.h; grey = examined, colour = the footprint
/// by its top surface's depth, blue shallow .. red deep) with the tips as circles. Stages that did not run
/// are left out. Returns false (with a message in `error`) when a file cannot be written. Never throws for
/// data.
[[nodiscard]] bool WritePoseDebugImages(const host::NeedlePoseEstimator& estimator,
                                        const host::VolumeGeometry& g, const host::NeedlePose& pose,
                                        const std::string& prefix, const DebugImageOptions& options,
                                        std::string* error);

}  // namespace ioct::eval
