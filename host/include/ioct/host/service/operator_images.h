#pragma once
/// @file The images the operator API serves (operator.proto ImageRequest / Image) and the way back from a
/// pixel of a shown virtual B-scan to a point in V (SelectTarget.bscan_pixel): the axial projection and
/// the virtual B-scan along the needle of the latest volume, kept as a snapshot that the service's loop
/// can answer from while the next volume is being processed.
///
/// Frames and units: projection pixel (column i, row j) = A-scan i of B-scan j; virtual B-scan pixel
/// (column c, row r) lies at T_VP(c, r) = start + c * column_pitch_um * direction + (0, 0, r *
/// row_pitch_um) in V (um, optical depth), virtual_bscan.h. Pixel centres at integer coordinates.

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>

#include "ioct/host/needle_pose.h"
#include "ioct/host/volume.h"
#include "ioct/v1/operator.pb.h"

namespace ioct::host::service {

/// The images of one volume, copied out of the pose estimator's buffers.
struct ImageSnapshot {
  std::uint64_t volume_id = 0;  ///< 0: no volume yet
  double full_scale = 255.0;    ///< sample value shown white (255 for uint8, 65535 for uint16 volumes)
  cv::Mat projection;           ///< CV_32F, rows = B-scans (Y), cols = A-scans (X), sample scale
  double projection_spacing_x_um = 0.0;  ///< between A-scans
  double projection_spacing_y_um = 0.0;  ///< between B-scans
  /// The virtual B-scan along the needle line of this volume; empty when the projection gave no line.
  cv::Mat bscan;  ///< CV_32F, rows = depth samples, cols = positions along the line
  Eigen::Vector2d bscan_start_xy_um = Eigen::Vector2d::Zero();
  Eigen::Vector2d bscan_direction_xy = Eigen::Vector2d::UnitY();
  double bscan_column_pitch_um = 0.0;
  double bscan_row_pitch_um = 0.0;
};

/// Copies the images of the estimator's last Estimate() on `volume` (its projection always; its virtual
/// B-scan when `pose`, that estimate, fitted a line in the projection, so that it belongs to this volume).
ImageSnapshot SnapshotFromEstimate(const ioct::host::NeedlePoseEstimator& estimator,
                                   const ioct::host::Volume& volume, const ioct::host::NeedlePose& pose,
                                   std::uint64_t volume_id);

/// Largest width an ImageRequest may ask for (and the widest image served), pixels.
inline constexpr std::uint32_t kMaxOperatorImageWidthPx = 4096;

/// Builds the Image `request` asks for from `snapshot`: downsampled by area averaging to at most
/// request.max_width_px columns (the height by the same factor, at least 1 row; 0 or a width above the
/// image's: full size), mapped to 8 bits (0 -> 0, full_scale -> 255, clipped) and encoded raw or as PNG.
/// Returns false with `why` (and leaves `image` unspecified) for an unknown kind, max_width_px above
/// kMaxOperatorImageWidthPx, no volume yet, or no virtual B-scan for this volume. Never throws.
[[nodiscard]] bool MakeOperatorImage(const ImageSnapshot& snapshot, const ioct::v1::ImageRequest& request,
                                     ioct::v1::Image* image, std::string* why);

/// The point in V (um, optical depth) of `pixel`, a pixel of a virtual B-scan image made from `snapshot`
/// by MakeOperatorImage at the size the pixel names (undoing its downsampling). Returns false with `why`
/// when the pixel names another volume than the snapshot's, a size that is not one MakeOperatorImage
/// makes for it, non-finite coordinates, or a position outside the image.
[[nodiscard]] bool VolumePointFromBScanPixel(const ImageSnapshot& snapshot, const ioct::v1::BScanPixel& pixel,
                                             Eigen::Vector3d* p_V_um, std::string* why);

/// The answer to an ImageRequest command `id` from `snapshot` (null: no volume yet): the image, or
/// COMMAND_OUTCOME_INVALID for a request no snapshot could answer (unknown kind, too wide), or
/// COMMAND_OUTCOME_UNAVAILABLE with the reason (no volume yet, no virtual B-scan for it).
ioct::v1::CommandReply ImageReply(std::uint64_t id, const ImageSnapshot* snapshot,
                                  const ioct::v1::ImageRequest& request);

/// The point in V (um, optical depth) that an operator's SelectTarget names: target_V_um, which must lie
/// inside a volume of `geometry`, or a pixel of a virtual B-scan made from `snapshot`
/// (VolumePointFromBScanPixel; `snapshot` may be null: then no pixel is accepted). Returns false with `why`
/// (what was wrong and what is accepted) otherwise; the command is then malformed (COMMAND_OUTCOME_INVALID).
[[nodiscard]] bool TargetFromSelection(const ioct::v1::SelectTarget& select,
                                       const ioct::host::VolumeGeometry& geometry,
                                       const ImageSnapshot* snapshot, Eigen::Vector3d* p_V_um,
                                       std::string* why);

}  // namespace ioct::host::service
