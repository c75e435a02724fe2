#include "ioct/host/service/operator_images.h"

#include <algorithm>
#include <cmath>
#include <exception>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <vector>

#include "ioct/host/service/operator_server.h"

namespace ioct::host::service {
namespace {

// The size an image of `full` size is shown at for a requested maximum width (0: full size).
cv::Size ShownSize(cv::Size full, std::uint32_t max_width_px) {
  if (max_width_px == 0 || static_cast<int>(max_width_px) >= full.width) return full;
  const int width = static_cast<int>(max_width_px);
  const int height =
      std::max(1, static_cast<int>(std::lround(static_cast<double>(full.height) * width / full.width)));
  return {width, height};
}

void SetPoint(double x, double y, double z, ioct::v1::Point3Um* point) {
  point->set_x_um(x);
  point->set_y_um(y);
  point->set_z_um(z);
}

}  // namespace

ImageSnapshot SnapshotFromEstimate(const ioct::host::NeedlePoseEstimator& estimator,
                                   const ioct::host::Volume& volume, const ioct::host::NeedlePose& pose,
                                   std::uint64_t volume_id) {
  ImageSnapshot snapshot;
  snapshot.volume_id = volume_id;
  snapshot.full_scale = volume.sample_type() == ioct::host::SampleType::kUint8 ? 255.0 : 65535.0;
  estimator.projection().image().copyTo(snapshot.projection);
  snapshot.projection_spacing_x_um = volume.geometry().spacing_x_um;
  snapshot.projection_spacing_y_um = volume.geometry().spacing_y_um;
  if (pose.summary.projection_ok) {
    const ioct::host::VirtualBScan& slice = estimator.virtual_bscan();
    slice.image.copyTo(snapshot.bscan);
    snapshot.bscan_start_xy_um = slice.start_xy_um;
    snapshot.bscan_direction_xy = slice.direction_xy;
    snapshot.bscan_column_pitch_um = slice.column_pitch_um;
    snapshot.bscan_row_pitch_um = slice.row_pitch_um;
  }
  return snapshot;
}

bool MakeOperatorImage(const ImageSnapshot& snapshot, const ioct::v1::ImageRequest& request,
                       ioct::v1::Image* image, std::string* why) {
  // The request first, so that a bad one is named as such whatever the snapshot holds.
  if (request.kind() != ioct::v1::IMAGE_KIND_AXIAL_PROJECTION &&
      request.kind() != ioct::v1::IMAGE_KIND_VIRTUAL_BSCAN) {
    *why = "unknown image kind " + std::to_string(static_cast<int>(request.kind())) +
           "; accepted: IMAGE_KIND_AXIAL_PROJECTION, IMAGE_KIND_VIRTUAL_BSCAN";
    return false;
  }
  if (request.max_width_px() > kMaxOperatorImageWidthPx) {
    *why = "max_width_px " + std::to_string(request.max_width_px()) + " is above the limit of " +
           std::to_string(kMaxOperatorImageWidthPx) + " (0 = full size)";
    return false;
  }
  if (snapshot.volume_id == 0 || snapshot.projection.empty()) {
    *why = "no volume has been processed yet";
    return false;
  }
  image->Clear();
  const cv::Mat* source = &snapshot.projection;
  double spacing_x_um = snapshot.projection_spacing_x_um;
  double spacing_y_um = snapshot.projection_spacing_y_um;
  if (request.kind() == ioct::v1::IMAGE_KIND_VIRTUAL_BSCAN) {
    if (snapshot.bscan.empty()) {
      *why = "volume " + std::to_string(snapshot.volume_id) +
             " has no virtual B-scan: no needle line was found in its projection";
      return false;
    }
    source = &snapshot.bscan;
    spacing_x_um = snapshot.bscan_column_pitch_um;
    spacing_y_um = snapshot.bscan_row_pitch_um;
    SetPoint(snapshot.bscan_start_xy_um.x(), snapshot.bscan_start_xy_um.y(), 0.0,
             image->mutable_line_start_v_um());
    SetPoint(snapshot.bscan_direction_xy.x(), snapshot.bscan_direction_xy.y(), 0.0,
             image->mutable_line_direction_v());
  }
  const cv::Size full = source->size();
  const cv::Size shown = ShownSize(full, request.max_width_px());
  cv::Mat scaled;
  if (shown == full) {
    scaled = *source;
  } else {
    cv::resize(*source, scaled, shown, 0.0, 0.0, cv::INTER_AREA);
  }
  cv::Mat bytes;
  scaled.convertTo(bytes, CV_8U, 255.0 / snapshot.full_scale);  // saturating: clipped to [0, 255]
  image->set_kind(request.kind());
  image->set_volume_id(snapshot.volume_id);
  image->set_width_px(static_cast<std::uint32_t>(shown.width));
  image->set_height_px(static_cast<std::uint32_t>(shown.height));
  image->set_spacing_x_um(spacing_x_um * full.width / shown.width);
  image->set_spacing_y_um(spacing_y_um * full.height / shown.height);
  image->set_full_scale(snapshot.full_scale);
  if (request.encoding() == ioct::v1::IMAGE_ENCODING_PNG) {
    std::vector<std::uint8_t> png;
    try {
      if (!cv::imencode(".png", bytes, png)) {
        *why = "PNG encoding failed";
        return false;
      }
    } catch (const std::exception& error) {
      *why = std::string("PNG encoding failed: ") + error.what();
      return false;
    }
    image->set_encoding(ioct::v1::IMAGE_ENCODING_PNG);
    image->set_data(png.data(), png.size());
  } else {
    image->set_encoding(ioct::v1::IMAGE_ENCODING_U8_RAW);
    std::string* data = image->mutable_data();
    data->resize(static_cast<std::size_t>(shown.width) * static_cast<std::size_t>(shown.height));
    for (int r = 0; r < shown.height; ++r)
      std::copy_n(bytes.ptr<std::uint8_t>(r), shown.width,
                  data->data() + static_cast<std::size_t>(r) * shown.width);
  }
  return true;
}

bool VolumePointFromBScanPixel(const ImageSnapshot& snapshot, const ioct::v1::BScanPixel& pixel,
                               Eigen::Vector3d* p_V_um, std::string* why) {
  if (snapshot.bscan.empty()) {
    *why = "no virtual B-scan is shown (no needle line in the latest volume)";
    return false;
  }
  if (pixel.volume_id() != snapshot.volume_id) {
    *why = "the B-scan pixel is of volume " + std::to_string(pixel.volume_id()) + ", the latest volume is " +
           std::to_string(snapshot.volume_id) + ": pick again in the latest image";
    return false;
  }
  const cv::Size full = snapshot.bscan.size();
  const cv::Size expected = ShownSize(full, pixel.image_width_px());
  if (pixel.image_width_px() == 0 || static_cast<int>(pixel.image_width_px()) != expected.width ||
      static_cast<int>(pixel.image_height_px()) != expected.height) {
    *why = "image size " + std::to_string(pixel.image_width_px()) + " x " +
           std::to_string(pixel.image_height_px()) + " px is not one this volume's B-scan (" +
           std::to_string(full.width) + " x " + std::to_string(full.height) + " px) is shown at";
    return false;
  }
  const double column = pixel.column_px();
  const double row = pixel.row_px();
  if (!std::isfinite(column) || !std::isfinite(row) || column < -0.5 || row < -0.5 ||
      column > expected.width - 0.5 || row > expected.height - 0.5) {
    *why = "pixel (" + std::to_string(column) + ", " + std::to_string(row) + ") is outside the " +
           std::to_string(expected.width) + " x " + std::to_string(expected.height) + " px image";
    return false;
  }
  // Undo the downsampling: the centre of shown pixel c lies at full-size column (c + 0.5) * scale - 0.5.
  const double scale_x = static_cast<double>(full.width) / expected.width;
  const double scale_y = static_cast<double>(full.height) / expected.height;
  const double full_column = (column + 0.5) * scale_x - 0.5;
  const double full_row = (row + 0.5) * scale_y - 0.5;
  const Eigen::Vector2d xy =
      snapshot.bscan_start_xy_um + full_column * snapshot.bscan_column_pitch_um * snapshot.bscan_direction_xy;
  *p_V_um = {xy.x(), xy.y(), full_row * snapshot.bscan_row_pitch_um};
  return true;
}

bool TargetFromSelection(const ioct::v1::SelectTarget& select, const ioct::host::VolumeGeometry& geometry,
                         const ImageSnapshot* snapshot, Eigen::Vector3d* p_V_um, std::string* why) {
  if (select.has_target_v_um()) {
    *p_V_um = {select.target_v_um().x_um(), select.target_v_um().y_um(), select.target_v_um().z_um()};
    const Eigen::Vector3d extent_um((geometry.ascan_count - 1) * geometry.spacing_x_um,
                                    (geometry.bscan_count - 1) * geometry.spacing_y_um,
                                    (geometry.samples_per_ascan - 1) * geometry.spacing_z_um);
    if (!p_V_um->allFinite() || (p_V_um->array() < 0.0).any() ||
        (p_V_um->array() > extent_um.array()).any()) {
      std::ostringstream out;
      out << "target (" << p_V_um->x() << ", " << p_V_um->y() << ", " << p_V_um->z()
          << ") um is outside the volume; accepted: [0, " << extent_um.x() << "] x [0, " << extent_um.y()
          << "] x [0, " << extent_um.z() << "] um in V";
      *why = out.str();
      return false;
    }
    return true;
  }
  if (select.has_bscan_pixel()) {
    if (snapshot == nullptr) {
      *why = "no virtual B-scan has been shown yet; accepted: target_V_um";
      return false;
    }
    return VolumePointFromBScanPixel(*snapshot, select.bscan_pixel(), p_V_um, why);
  }
  *why = "select_target without target_V_um or bscan_pixel";
  return false;
}

ioct::v1::CommandReply ImageReply(std::uint64_t id, const ImageSnapshot* snapshot,
                                  const ioct::v1::ImageRequest& request) {
  ioct::v1::CommandReply reply = MakeReply(id, ioct::v1::COMMAND_OUTCOME_DONE, "");
  std::string why;
  const ImageSnapshot none;
  if (!MakeOperatorImage(snapshot != nullptr ? *snapshot : none, request, reply.mutable_image(), &why)) {
    const bool invalid = request.max_width_px() > kMaxOperatorImageWidthPx ||
                         (request.kind() != ioct::v1::IMAGE_KIND_AXIAL_PROJECTION &&
                          request.kind() != ioct::v1::IMAGE_KIND_VIRTUAL_BSCAN);
    return MakeReply(id, invalid ? ioct::v1::COMMAND_OUTCOME_INVALID : ioct::v1::COMMAND_OUTCOME_UNAVAILABLE,
                     why);
  }
  reply.set_message("volume " + std::to_string(reply.image().volume_id()) + ", " +
                    std::to_string(reply.image().width_px()) + " x " +
                    std::to_string(reply.image().height_px()) + " px");
  return reply;
}

}  // namespace ioct::host::service
