#include "ioct/host/layer_probe.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace ioct::host {

namespace {

// One layer's arrays in a LayerBoundaries (the RPE's inner edge rides along with its outer edge).
struct LayerView {
  std::vector<float>* px;
  std::vector<float>* second_px;
  std::vector<float>* confidence;
  std::vector<std::uint8_t>* interpolated;
};
LayerView IlmOf(LayerBoundaries* b) {
  return {&b->ilm_px, nullptr, &b->ilm_confidence, &b->ilm_interpolated};
}
LayerView RpeOf(LayerBoundaries* b) {
  return {&b->rpe_outer_px, &b->rpe_inner_px, &b->rpe_confidence, &b->rpe_interpolated};
}

}  // namespace

void LayerProbeOptions::Validate() const {
  surfaces.Validate();
  if (!std::isfinite(column_pitch_um) || column_pitch_um < 0.0) {
    std::ostringstream out;
    out << "LayerProbeOptions::Validate: column_pitch_um = " << column_pitch_um
        << "; expected 0 (the volume's x spacing) or a finite value > 0";
    throw std::invalid_argument(out.str());
  }
  if (!std::isfinite(neighbour_offset_um) || neighbour_offset_um < 0.0 || neighbour_offset_um > 2000.0) {
    std::ostringstream out;
    out << "LayerProbeOptions::Validate: neighbour_offset_um = " << neighbour_offset_um
        << "; expected 0 (centre slice only) or (0, 2000]";
    throw std::invalid_argument(out.str());
  }
  if (!std::isfinite(neighbour_half_length_um) || neighbour_half_length_um <= 0.0) {
    std::ostringstream out;
    out << "LayerProbeOptions::Validate: neighbour_half_length_um = " << neighbour_half_length_um
        << "; expected a finite value > 0";
    throw std::invalid_argument(out.str());
  }
}

LayerProbe::LayerProbe(std::unique_ptr<Segmenter> bscan_network, const LayerProbeOptions& options)
    : network_(std::move(bscan_network)), options_(options) {
  if (network_ && network_->class_count() < 4) {
    throw std::invalid_argument("LayerProbe: bscan_network has " + std::to_string(network_->class_count()) +
                                " classes; expected >= 4 (background, needle, ILM, RPE), or no network");
  }
  options_.Validate();
}

LayerProbeStatus LayerProbe::FindInSlice(const Volume& volume, const Eigen::Vector2d& start,
                                         const Eigen::Vector2d& end, bool centre,
                                         LayerBoundaries* boundaries) {
  VirtualBScan* bscan = centre ? &bscan_ : &neighbour_bscan_;
  cv::Mat& input = centre ? input_ : neighbour_input_;
  const VolumeGeometry& g = volume.geometry();
  VirtualBScanOptions sampling;
  sampling.column_pitch_um = options_.column_pitch_um > 0.0 ? options_.column_pitch_um : g.spacing_x_um;
  SampleVirtualBScan(volume, start, end, sampling, bscan);
  const double full_scale = volume.sample_type() == SampleType::kUint8 ? 255.0 : 65535.0;
  bscan->image.convertTo(input, CV_32F, 1.0 / full_scale);
  cv::min(input, 1.0, input);
  const SegmentationOutput* evidence = nullptr;
  if (centre && network_) {
    const SegmentStatus segmented = network_->Segment(input, &output_);
    if (!segmented.ok) return {false, "LayerProbe: B-scan network failed: " + segmented.message};
    evidence = &output_;
  }
  LayerSurfaceSummary summary;
  if (!FindLayerSurfaces(input, {bscan->row_pitch_um, bscan->column_pitch_um}, options_.surfaces, evidence,
                         &bscan->column_valid, boundaries, &summary,
                         centre ? &workspace_ : &neighbour_workspace_)) {
    return {false, "LayerProbe: " + summary.message};
  }
  if (centre) summary_ = summary;
  return {};
}

LayerProbeStatus LayerProbe::Probe(const Volume& volume, const Eigen::Vector2d& through_xy_V_um,
                                   const Eigen::Vector2d& direction_xy, LayerProfile* profile) {
  columns_from_neighbours_ = 0;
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
  if (const LayerProbeStatus found = FindInSlice(volume, start, end, true, &boundaries_);
      !found.ok) {
    return found;
  }
  const std::size_t columns = boundaries_.column_count();
  // The neighbouring slices, near the target, where the centre slice did not see a layer.
  const double pitch = bscan_.column_pitch_um;
  const double target_column = (through_xy_V_um - start).dot(direction) / pitch;
  const int first =
      std::max(0, static_cast<int>(std::floor(target_column - options_.neighbour_half_length_um / pitch)));
  const int last =
      std::min(static_cast<int>(columns) - 1,
               static_cast<int>(std::ceil(target_column + options_.neighbour_half_length_um / pitch)));
  const float min_confidence = options_.surfaces.min_confidence;
  auto seen = [&](const LayerView& layer, std::size_t c) {
    return (*layer.confidence)[c] >= min_confidence && (*layer.interpolated)[c] == 0;
  };
  bool any_unseen = false;
  for (int c = first; c <= last && !any_unseen; ++c) {
    const auto cc = static_cast<std::size_t>(c);
    any_unseen =
        bscan_.column_valid[cc] != 0 && (!seen(IlmOf(&boundaries_), cc) || !seen(RpeOf(&boundaries_), cc));
  }
  if (options_.neighbour_offset_um > 0.0 && any_unseen && first <= last) {
    const Eigen::Vector2d normal(-direction.y(), direction.x());
    const Eigen::Vector2d from = start + first * pitch * direction;
    const Eigen::Vector2d to = start + last * pitch * direction;
    bool have = true;
    for (int side = 0; side < 2 && have; ++side) {
      const Eigen::Vector2d shift = (side == 0 ? -1.0 : 1.0) * options_.neighbour_offset_um * normal;
      have = FindInSlice(volume, from + shift, to + shift, false, &neighbours_[side]).ok &&
             neighbours_[side].column_count() == static_cast<std::size_t>(last - first + 1);
    }
    if (have) {
      // A column the centre did not see takes the two neighbours' mean where both saw it.
      const float scale = options_.surfaces.interpolated_confidence;
      for (const auto view : {&IlmOf, &RpeOf}) {
        const LayerView centre = view(&boundaries_);
        const LayerView a = view(&neighbours_[0]);
        const LayerView b = view(&neighbours_[1]);
        for (int c = first; c <= last; ++c) {
          const auto cc = static_cast<std::size_t>(c);
          const auto k = static_cast<std::size_t>(c - first);
          if (bscan_.column_valid[cc] == 0 || seen(centre, cc) || !seen(a, k) || !seen(b, k)) continue;
          const float from_neighbours = scale * std::min((*a.confidence)[k], (*b.confidence)[k]);
          if ((*centre.interpolated)[cc] != 0 && (*centre.confidence)[cc] >= from_neighbours) continue;
          (*centre.px)[cc] = 0.5f * ((*a.px)[k] + (*b.px)[k]);
          if (centre.second_px != nullptr)
            (*centre.second_px)[cc] = 0.5f * ((*a.second_px)[k] + (*b.second_px)[k]);
          (*centre.confidence)[cc] = from_neighbours;
          (*centre.interpolated)[cc] = 1;
          ++columns_from_neighbours_;
        }
      }
    }
  }
  profile->origin_V_um = start;
  profile->direction_V = direction;
  profile->column_spacing_um = bscan_.column_pitch_um;
  profile->ilm_depth_um.assign(columns, std::numeric_limits<double>::quiet_NaN());
  profile->rpe_depth_um.assign(columns, std::numeric_limits<double>::quiet_NaN());
  profile->ilm_confidence.assign(columns, 0.0f);
  profile->rpe_confidence.assign(columns, 0.0f);
  profile->ilm_interpolated.assign(columns, 0);
  profile->rpe_interpolated.assign(columns, 0);
  for (std::size_t c = 0; c < columns; ++c) {
    if (bscan_.column_valid[c] == 0) continue;
    // Boundary rows -> optical depth (row r's centre lies at z = r * row pitch).
    profile->ilm_depth_um[c] = static_cast<double>(boundaries_.ilm_px[c]) * bscan_.row_pitch_um;
    profile->rpe_depth_um[c] = static_cast<double>(boundaries_.rpe_inner_px[c]) * bscan_.row_pitch_um;
    profile->ilm_confidence[c] = std::isfinite(boundaries_.ilm_px[c]) ? boundaries_.ilm_confidence[c] : 0.0f;
    profile->rpe_confidence[c] =
        std::isfinite(boundaries_.rpe_inner_px[c]) ? boundaries_.rpe_confidence[c] : 0.0f;
    profile->ilm_interpolated[c] = boundaries_.ilm_interpolated[c];
    profile->rpe_interpolated[c] = boundaries_.rpe_interpolated[c];
  }
  return {};
}

}  // namespace ioct::host
