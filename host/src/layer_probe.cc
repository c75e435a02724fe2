#include "ioct/host/layer_probe.h"

#include <cmath>
#include <limits>
#include <stdexcept>

namespace ioct::host {

LayerProbe::LayerProbe(std::unique_ptr<Segmenter> bscan_network, const LayerBoundaryOptions& options,
                       double column_pitch_um)
    : network_(std::move(bscan_network)), options_(options), column_pitch_um_(column_pitch_um) {
  if (!network_) throw std::invalid_argument("LayerProbe: bscan_network is null");
  if (network_->class_count() < 4) {
    throw std::invalid_argument("LayerProbe: bscan_network has " + std::to_string(network_->class_count()) +
                                " classes; expected >= 4 (background, needle, ILM, RPE)");
  }
  if (!std::isfinite(column_pitch_um) || column_pitch_um < 0.0) {
    throw std::invalid_argument("LayerProbe: column_pitch_um = " + std::to_string(column_pitch_um) +
                                "; expected 0 (the volume's x spacing) or a finite value > 0");
  }
  options_.Validate();
}

LayerProbeStatus LayerProbe::Probe(const Volume& volume, const Eigen::Vector2d& through_xy_V_um,
                                   const Eigen::Vector2d& direction_xy, LayerProfile* profile) {
  if (!through_xy_V_um.allFinite() || !direction_xy.allFinite() || direction_xy.norm() == 0.0) {
    return {false, "LayerProbe: non-finite point or zero direction"};
  }
  const Eigen::Vector2d direction = direction_xy.normalized();
  const VolumeGeometry& g = volume.geometry();
  Eigen::Vector2d start;
  Eigen::Vector2d end;
  if (!ClipLineToVolume(g, through_xy_V_um, direction, &start, &end)) {
    return {false, "LayerProbe: the line through the target misses the volume"};
  }
  VirtualBScanOptions options;
  options.column_pitch_um = column_pitch_um_ > 0.0 ? column_pitch_um_ : g.spacing_x_um;
  SampleVirtualBScan(volume, start, end, options, &bscan_);
  const double full_scale = volume.sample_type() == SampleType::kUint8 ? 255.0 : 65535.0;
  bscan_.image.convertTo(input_, CV_32F, 1.0 / full_scale);
  cv::min(input_, 1.0, input_);
  const SegmentStatus segmented = network_->Segment(input_, &output_);
  if (!segmented.ok) return {false, "LayerProbe: B-scan network failed: " + segmented.message};
  if (!ExtractLayerBoundaries(output_, input_.cols, input_.rows, options_, &boundaries_)) {
    return {false, "LayerProbe: the B-scan network returned no usable maps"};
  }
  profile->origin_V_um = start;
  profile->direction_V = direction;
  profile->column_spacing_um = options.column_pitch_um;
  const auto columns = static_cast<std::size_t>(input_.cols);
  profile->ilm_depth_um.assign(columns, std::numeric_limits<double>::quiet_NaN());
  profile->rpe_depth_um.assign(columns, std::numeric_limits<double>::quiet_NaN());
  for (std::size_t c = 0; c < columns; ++c) {
    if (bscan_.column_valid[c] == 0) continue;
    // Upper band edges in rows -> optical depth (row r is at z = r * row pitch).
    profile->ilm_depth_um[c] = static_cast<double>(boundaries_.ilm_px[c]) * bscan_.row_pitch_um;
    profile->rpe_depth_um[c] = static_cast<double>(boundaries_.rpe_inner_px[c]) * bscan_.row_pitch_um;
  }
  return {};
}

}  // namespace ioct::host
