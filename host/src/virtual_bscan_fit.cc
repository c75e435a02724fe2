// Stage 5 of the pose pipeline (docs/vision.md): the B-scan network on the needle-aligned virtual B-scan,
// the needle component, its line fit (theta_y), the tip, and the ILM / RPE along the slice.
#include <Eigen/Geometry>
#include <cmath>
#include <limits>

#include "ioct/host/needle_pose.h"
#include "ioct/host/needle_tip_fit.h"
#include "needle_pose_internal.h"

namespace ioct::host {
namespace {

// Mean A-scan of the volume (per depth sample, over a grid of at most ~64 x 16 present A-scans), in sample
// units: what every A-scan shows at a depth (layers, fixed-pattern reflections), which a needle does not.
void MeanAScan(const Volume& volume, std::vector<double>* profile) {
  const VolumeGeometry& g = volume.geometry();
  profile->assign(static_cast<std::size_t>(g.samples_per_ascan), 0.0);
  const int step_i = std::max(1, g.ascan_count / 64), step_j = std::max(1, g.bscan_count / 16);
  int count = 0;
  for (int j = 0; j < g.bscan_count; j += step_j) {
    if (!volume.bscan_present(j)) continue;
    for (int i = 0; i < g.ascan_count; i += step_i, ++count) {
      const std::size_t offset = g.ascan_offset(i, j);
      if (volume.sample_type() == SampleType::kUint8) {
        const std::uint8_t* a = volume.u8().data() + offset;
        for (int k = 0; k < g.samples_per_ascan; ++k) (*profile)[static_cast<std::size_t>(k)] += a[k];
      } else {
        const std::uint16_t* a = volume.u16().data() + offset;
        for (int k = 0; k < g.samples_per_ascan; ++k) (*profile)[static_cast<std::size_t>(k)] += a[k];
      }
    }
  }
  if (count > 0) {
    for (double& v : *profile) v /= count;
  }
}

}  // namespace

using pose_internal::Clock;
using pose_internal::EdgeDistanceUm;
using pose_internal::Fail;
using pose_internal::FullScale;
using pose_internal::MillisecondsSince;

bool NeedlePoseEstimator::FitVirtualBScan(const Volume& volume, NeedlePose* pose) {
  const VolumeGeometry& g = volume.geometry();
  Clock::time_point stage = Clock::now();
  Eigen::Vector2d start_xy, end_xy;
  if (!ClipLineToVolume(g, line_xy_.point_um, line_xy_.direction, &start_xy, &end_xy)) {
    Fail(pose, PoseCode::kNeedleNotFound, "the projection's needle line misses the volume");
    return false;
  }
  const double pitch = options_.column_pitch_um > 0.0 ? options_.column_pitch_um : g.spacing_x_um;
  SampleVirtualBScan(volume, start_xy, end_xy, VirtualBScanOptions{.column_pitch_um = pitch},
                     &virtual_bscan_);
  pose->summary.virtual_bscan_columns = virtual_bscan_.columns();
  bscan_input_.create(virtual_bscan_.image.size(), CV_32F);
  const float scale = static_cast<float>(1.0 / FullScale(volume));
  for (int r = 0; r < bscan_input_.rows; ++r) {
    const float* in = virtual_bscan_.image.ptr<float>(r);
    float* out = bscan_input_.ptr<float>(r);
    for (int c = 0; c < bscan_input_.cols; ++c) out[c] = std::min(in[c] * scale, 1.0f);
  }
  pose->timing.virtual_bscan_ms = MillisecondsSince(stage);

  stage = Clock::now();
  const SegmentStatus status = bscan_network_->Segment(bscan_input_, &bscan_output_);
  pose->timing.bscan_network_ms = MillisecondsSince(stage);
  if (!status.ok) {
    Fail(pose, PoseCode::kSegmentationFailed, "B-scan network: " + status.message);
    return false;
  }
  if (bscan_output_.probability.size() < 4 || bscan_output_.probability[kBScanClassNeedle].type() != CV_32F) {
    Fail(pose, PoseCode::kSegmentationFailed, "B-scan network returned fewer than 4 CV_32F maps");
    return false;
  }

  stage = Clock::now();
  const cv::Mat& needle = bscan_output_.probability[kBScanClassNeedle];
  const double row_pitch = virtual_bscan_.row_pitch_um;
  auto finish = [&] { pose->timing.bscan_fit_ms = MillisecondsSince(stage); };
  // The needle's extent along the line in the projection, as s in the virtual B-scan, with the margin.
  const double s_a = virtual_bscan_.AlongLineUm({extent_low_xy_.x(), extent_low_xy_.y(), 0.0});
  const double s_b = virtual_bscan_.AlongLineUm({extent_high_xy_.x(), extent_high_xy_.y(), 0.0});
  const double s_low = std::min(s_a, s_b) - options_.extent_margin_um;
  const double s_high = std::max(s_a, s_b) + options_.extent_margin_um;
  // The needle is the connected component of needle pixels that agrees best with the projection: the
  // most probability inside the extent less what lies outside it (a reflection spanning the slice or a
  // layer the network mistook for needle runs far beyond the needle's footprint).
  // Each component's contrast against the mean A-scan at its depths: about 1 for a needle, which only a
  // few A-scans show, about 0 for a reflection or layer that every A-scan shows at that depth.
  const int components = ConnectedComponents(needle, options_.min_probability, &labels_, &stack_);
  component_mass_.assign(static_cast<std::size_t>(components), 0.0);
  component_contrast_.assign(2 * static_cast<std::size_t>(components), 0.0);
  MeanAScan(volume, &mean_ascan_);
  points_.clear();
  weights_.clear();
  pixel_labels_.clear();
  for (int v = 0; v < needle.rows; ++v) {
    const float* row = needle.ptr<float>(v);
    for (int u = 0; u < needle.cols; ++u) {
      const int label = labels_[static_cast<std::size_t>(v) * needle.cols + u];
      if (label < 0) continue;
      const cv::Point2d q = bscan_output_.InputFromNetwork(u, v);
      const int column = std::clamp(static_cast<int>(std::lround(q.x)), 0, virtual_bscan_.columns() - 1);
      if (!virtual_bscan_.column_valid[static_cast<std::size_t>(column)]) continue;
      const double s_um = q.x * pitch;
      const bool inside = s_um >= s_low && s_um <= s_high;
      component_mass_[static_cast<std::size_t>(label)] += inside ? row[u] : -row[u];
      const int k = std::clamp(static_cast<int>(std::lround(q.y)), 0, virtual_bscan_.rows() - 1);
      const double sample = virtual_bscan_.image.at<float>(k, column);
      component_contrast_[2 * static_cast<std::size_t>(label)] +=
          row[u] * (sample - mean_ascan_[static_cast<std::size_t>(k)]);
      component_contrast_[2 * static_cast<std::size_t>(label) + 1] += row[u] * sample;
      if (!inside) continue;
      points_.emplace_back(s_um, q.y * row_pitch);
      weights_.push_back(row[u]);
      pixel_labels_.push_back(label);
    }
  }
  pose->summary.bscan_components = components;
  int best = -1;
  for (std::size_t c = 0; c < static_cast<std::size_t>(components); ++c) {
    const double contrast = component_contrast_[2 * c + 1] > 0.0
                                ? component_contrast_[2 * c] / component_contrast_[2 * c + 1]
                                : 0.0;
    // The score; the floor keeps a needle whose pixels are mostly its own dark shadow (metal) in play.
    component_mass_[c] *= 0.1 + std::max(contrast, 0.0);
    if (best < 0 || component_mass_[c] > component_mass_[static_cast<std::size_t>(best)])
      best = static_cast<int>(c);
  }
  // The chosen component's points first: the fit starts from them alone.
  std::size_t chosen = 0;
  for (std::size_t n = 0; n < points_.size(); ++n) {
    if (pixel_labels_[n] != best) continue;
    std::swap(points_[n], points_[chosen]);
    std::swap(weights_[n], weights_[chosen]);
    std::swap(pixel_labels_[n], pixel_labels_[chosen]);
    ++chosen;
  }
  pose->summary.bscan_component_mass = best >= 0 ? component_mass_[static_cast<std::size_t>(best)] : 0.0;
  pose->summary.bscan_points = static_cast<int>(chosen);
  if (static_cast<int>(chosen) < options_.min_bscan_pixels || !(pose->summary.bscan_component_mass > 0.0)) {
    finish();
    Fail(pose, PoseCode::kNeedleNotFound,
         "virtual B-scan: " + std::to_string(chosen) + " needle pixels at probability >= " +
             std::to_string(options_.min_probability) + " in the best of " + std::to_string(components) +
             " components within the projection's needle extent; at least " +
             std::to_string(options_.min_bscan_pixels) + " needed");
    return false;
  }
  const std::span<const Eigen::Vector2d> all_points(points_);
  const std::span<const double> all_weights(weights_);
  LineFitResult fit = FitLineHuber(all_points.first(chosen), all_weights.first(chosen), options_.bscan_fit);
  if (fit.usable()) {
    // Refit with every needle pixel near that line inside the extent (the network may split the needle
    // into pieces, e.g. shaft and bevel).
    std::size_t near = 0;
    for (std::size_t n = 0; n < points_.size(); ++n) {
      if (std::abs(fit.line.SignedDistanceUm(points_[n])) > options_.bscan_fit.inlier_threshold_um) continue;
      std::swap(points_[n], points_[near]);
      std::swap(weights_[n], weights_[near]);
      ++near;
    }
    if (static_cast<int>(near) >= options_.min_bscan_pixels && near > chosen) {
      const LineFitResult refit =
          FitLineHuber(all_points.first(near), all_weights.first(near), options_.bscan_fit);
      if (refit.usable()) fit = refit;
    }
    pose->summary.bscan_points = static_cast<int>(std::max(near, chosen));
  }
  pose->summary.bscan_fit = fit.summary;
  if (!fit.usable()) {
    finish();
    Fail(pose, PoseCode::kFitFailed,
         std::string("virtual B-scan line fit: ") + LineFitStopName(fit.summary.stop));
    return false;
  }
  // Orient (along-line s, depth z) towards the tip: larger s when the projection told the shaft end
  // by the volume edge, otherwise the deeper end.
  Eigen::Vector2d direction = fit.line.direction;
  if (orientation_known_ ? direction.x() < 0.0 : direction.y() < 0.0) direction = -direction;
  // The tip end: the needle pixel farthest along the axis within tip_band_um of it (the bevel's point
  // lies below the axis).
  double t_tip = -std::numeric_limits<double>::infinity();
  double t_tail = std::numeric_limits<double>::infinity();
  Eigen::Vector2d tip_point = fit.line.point_um;
  for (const Eigen::Vector2d& p : points_) {
    if (std::abs(fit.line.SignedDistanceUm(p)) > options_.tip_band_um) continue;
    const double t = (p - fit.line.point_um).dot(direction);
    t_tail = std::min(t_tail, t);
    if (t > t_tip) {
      t_tip = t;
      tip_point = p;
    }
  }
  const Eigen::Vector2d tip_axis = fit.line.point_um + t_tip * direction;
  Eigen::Vector2d tip_sz = tip_point;
  if (options_.refine_tip_along_ridge) {
    // The top surface's reflection tells how far the needle reaches (at full resolution); the tip's
    // offset below the axis stays the network's (the bevel's point is on the needle's underside, which
    // a metal needle hides in its own shadow).
    // Follow the ridge at most to where the projection saw the needle end (plus the margin).
    const double s_end = direction.x() > 0.0 ? s_high : s_low;
    const double ahead_um = (s_end - tip_axis.x()) / std::max(std::abs(direction.x()), 1e-6);
    const RidgeTip ridge = RefineTipAlongRidge(virtual_bscan_, tip_axis, direction, options_.ridge,
                                               &ridge_scratch_, std::max(ahead_um, 0.0));
    // It only lengthens the needle: the reflection's end is the most forward point in s, which for a
    // rounded or steep tip lies behind the innermost point along the axis.
    const double t_ridge = (ridge.tip_sz_um - tip_axis).dot(direction);
    pose->summary.tip_refined = ridge.refined && t_ridge > 0.0;
    pose->summary.tip_ridge_columns = ridge.columns_followed;
    if (pose->summary.tip_refined) {
      const Eigen::Vector2d refined = tip_point + t_ridge * direction;
      pose->summary.tip_refinement_um = (refined - tip_sz).dot(direction);
      tip_sz = refined;
    }
  }
  const Eigen::Vector2d xy_direction =
      direction.x() >= 0.0 ? virtual_bscan_.direction_xy : Eigen::Vector2d(-virtual_bscan_.direction_xy);
  pose->theta_z_rad = std::atan2(xy_direction.x(), xy_direction.y());
  pose->theta_y_rad = std::atan2(direction.y(), std::abs(direction.x()));
  pose->direction_V = NeedleAxisFromAngles(pose->theta_z_rad, pose->theta_y_rad);
  pose->R_VN = RotationVNFromAngles(pose->theta_z_rad, pose->theta_y_rad);
  pose->theta_y_sigma_rad =
      fit.summary.residual_rms_um /
      std::max((t_tip - t_tail) * std::sqrt(std::max(fit.summary.inlier_count, 1) / 12.0), 1.0);
  Eigen::Vector2d tip_xy = virtual_bscan_.start_xy_um + tip_sz.x() * virtual_bscan_.direction_xy;
  pose->p_VN_um = {tip_xy.x(), tip_xy.y(), tip_sz.y()};
  // The networks' tip: quantised to the network's pixel, plus what the networks miss.
  const double network_column_um = pitch * virtual_bscan_.columns() / std::max(needle.cols, 1);
  const double network_row_um = row_pitch * virtual_bscan_.rows() / std::max(needle.rows, 1);
  const double sigma2 = options_.network_tip_sigma_um * options_.network_tip_sigma_um;
  pose->tip_covariance_um2 = Eigen::Vector3d(network_column_um * network_column_um / 12.0 + sigma2,
                                             network_column_um * network_column_um / 12.0 + sigma2,
                                             network_row_um * network_row_um / 12.0 + sigma2)
                                 .asDiagonal();
  // The layers along the slice (used below for the profile; here: is there tissue in the slice?).
  const int columns = virtual_bscan_.columns();
  const bool have_layers =
      ExtractLayerBoundaries(bscan_output_, columns, virtual_bscan_.rows(), options_.layers, &boundaries_);
  int ilm_columns = 0;
  if (have_layers) {
    for (const float ilm : boundaries_.ilm_px) ilm_columns += std::isfinite(ilm) ? 1 : 0;
  }
  pose->summary.tissue_in_slice = ilm_columns >= options_.gate_tissue_fraction * columns;
  // Stage 5b: the tip measured in 3-D from the raw intensities around the networks' tip.
  if (!MeasureTipInVolume(volume, pose, &tip_xy, &tip_sz)) {
    finish();
    return false;
  }
  pose->tip_voxel = g.VoxelFromPoint(pose->p_VN_um);
  pose->summary.bscan_ok = true;

  // Layers along the slice and the ILM above the tip (nearest column with an ILM within 100 um).
  LayerProfile& profile = pose->layers;
  profile.origin_V_um = virtual_bscan_.start_xy_um;
  profile.direction_V = virtual_bscan_.direction_xy;
  profile.column_spacing_um = pitch;
  profile.ilm_depth_um.resize(static_cast<std::size_t>(columns));
  profile.rpe_depth_um.resize(static_cast<std::size_t>(columns));
  for (std::size_t c = 0; c < static_cast<std::size_t>(columns); ++c) {
    profile.ilm_depth_um[c] =
        have_layers ? boundaries_.ilm_px[c] * row_pitch : std::numeric_limits<double>::quiet_NaN();
    profile.rpe_depth_um[c] =
        have_layers ? boundaries_.rpe_inner_px[c] * row_pitch : std::numeric_limits<double>::quiet_NaN();
  }
  // The needle's own reflection is no layer: drop ILM / RPE within the exclusion band of its axis, from the
  // shaft up to just beyond the tip.
  pose->summary.layer_samples_on_needle += DropLayerSamplesOnNeedle(
      pose->p_VN_um, pose->direction_V, options_.needle_layer_exclusion_um, &profile);
  const int tip_column = std::clamp(static_cast<int>(std::lround(tip_sz.x() / pitch)), 0, columns - 1);
  const int search = static_cast<int>(std::ceil(100.0 / pitch));
  for (int offset = 0; offset <= search && !pose->ilm_found_at_tip; ++offset) {
    for (int c : {tip_column + offset, tip_column - offset}) {
      if (c < 0 || c >= columns || !std::isfinite(profile.ilm_depth_um[static_cast<std::size_t>(c)]))
        continue;
      pose->ilm_found_at_tip = true;
      pose->ilm_depth_at_tip_um = profile.ilm_depth_um[static_cast<std::size_t>(c)];
      break;
    }
  }
  // Inside the retina the fit's covariance is too small (needle_pose.h): add the inserted tip's error.
  if (pose->ilm_found_at_tip && pose->p_VN_um.z() - pose->ilm_depth_at_tip_um > options_.inserted_depth_um) {
    pose->tip_covariance_um2 +=
        options_.inserted_tip_sigma_um * options_.inserted_tip_sigma_um * Eigen::Matrix3d::Identity();
    pose->summary.tip_inserted = true;
  }
  pose->p_VN_geometric_um = pose->p_VN_um;
  pose->p_VN_geometric_um.z() = GeometricDepthFromOptical(
      pose->p_VN_um.z(),
      pose->ilm_found_at_tip ? std::optional<double>(pose->ilm_depth_at_tip_um) : std::nullopt,
      options_.refraction);
  finish();

  // The tip must be inside the volume with B-scans on both sides of it.
  const double edge = EdgeDistanceUm(g, tip_xy);
  const double bottom_um = (g.samples_per_ascan - 1) * g.spacing_z_um;
  if (edge < options_.edge_margin_um || tip_sz.y() > bottom_um - options_.bottom_margin_um ||
      tip_sz.y() < 0.0) {
    Fail(pose, PoseCode::kTipHidden,
         "the tip found at (" + std::to_string(pose->p_VN_um.x()) + ", " + std::to_string(pose->p_VN_um.y()) +
             ", " + std::to_string(pose->p_VN_um.z()) +
             ") um is at the volume's border: the needle may go on outside");
    return false;
  }
  pose->summary.tip_bscan_span_um = virtual_bscan_.column_bscan_span_um[static_cast<std::size_t>(tip_column)];
  if (pose->summary.tip_bscan_span_um > options_.max_tip_bscan_span * g.spacing_y_um) {
    Fail(pose, PoseCode::kTooManyLostBScans,
         "B-scans lost next to the tip: the present B-scans around it are " +
             std::to_string(pose->summary.tip_bscan_span_um) + " um apart; at most " +
             std::to_string(options_.max_tip_bscan_span * g.spacing_y_um) + " um accepted");
    return false;
  }
  return true;
}

// Stage 5b (needle_tip_fit.h) on the networks' tip in `pose`. With tissue in the slice, the footprint stays
// inside the projection network's needle map and needs the needle's shadow: in a log-scaled display the
// retina is as bright as the needle, and intensity alone would follow it. Updates the tip, its covariance
// and (s, z) in the virtual B-scan; false (with the pose failed as tip_hidden) when the footprint reaches
// the volume's border.
bool NeedlePoseEstimator::MeasureTipInVolume(const Volume& volume, NeedlePose* pose, Eigen::Vector2d* tip_xy,
                                             Eigen::Vector2d* tip_sz) {
  pose->summary.tip_fit = "off";
  if (!options_.fit_tip_in_volume) return true;
  const NeedleFootprintGate* gate = nullptr;
  if (options_.gate_probability > 0.0 && pose->summary.tissue_in_slice) {
    gate_.Build(projection_output_.probability[1], projection_output_.scale_x, projection_output_.scale_y,
                volume.geometry(), options_.gate_probability, options_.gate_margin_um);
    gate = &gate_;
  }
  NeedleTipFitOptions tip_options = options_.tip_fit;
  tip_options.require_shadow =
      tip_options.require_shadow || (options_.shadow_in_tissue && pose->summary.tissue_in_slice);
  NeedleTipFit tip =
      FitNeedleTip(volume, pose->p_VN_um, pose->direction_V, tip_options, &tip_fit_scratch_, gate);
  // A footprint that runs at an angle to the projection's line means the corridor missed part of the
  // needle (a projection fit pulled by a bend near the border): fit once more along the footprint.
  // (Not when gated: the projection network's map, not the corridor, bounds the footprint then.)
  const Eigen::Vector2d prior_xy = pose->direction_V.head<2>().normalized();
  if (gate == nullptr && tip.footprint_ascans > 0 && tip.code != NeedleTipFitCode::kTipAtBorder &&
      std::acos(std::clamp(tip.footprint_axis_xy.dot(prior_xy), -1.0, 1.0)) > options_.refit_angle_rad) {
    const double horizontal = std::hypot(pose->direction_V.x(), pose->direction_V.y());
    const Eigen::Vector3d axis(tip.footprint_axis_xy.x() * horizontal, tip.footprint_axis_xy.y() * horizontal,
                               pose->direction_V.z());
    const NeedleTipFit again = FitNeedleTip(volume, tip.ok() ? tip.p_VN_um : pose->p_VN_um, axis.normalized(),
                                            tip_options, &tip_fit_scratch_, gate);
    if (again.ok() || again.code == NeedleTipFitCode::kTipAtBorder) {
      tip = again;
      tip.moved_along_um = (tip.p_VN_um - pose->p_VN_um).dot(pose->direction_V);
      pose->summary.tip_fit_refitted = true;
    }
  }
  pose->summary.tip_fit = NeedleTipFitCodeName(tip.code);
  pose->summary.tip_fit_footprint_ascans = tip.footprint_ascans;
  pose->summary.tip_fit_suppressed_rows = tip.suppressed_rows;
  pose->summary.tip_fit_surface_step_x_um = tip.surface_step_x_um;
  pose->summary.tip_fit_surface_step_y_um = tip.surface_step_y_um;
  pose->summary.tip_fit_surface_incoherence = tip.surface_incoherence;
  if (tip.code == NeedleTipFitCode::kTipAtBorder) {
    pose_internal::Fail(pose, PoseCode::kTipHidden, "3-D tip fit: " + tip.message);
    return false;
  }
  if (tip.ok()) {
    pose->summary.tip_fit_moved_um = tip.moved_along_um;
    pose->p_VN_um = tip.p_VN_um;
    pose->tip_covariance_um2 = tip.covariance_um2;
    *tip_xy = tip.p_VN_um.head<2>();
    *tip_sz = {virtual_bscan_.AlongLineUm({tip_xy->x(), tip_xy->y(), 0.0}), tip.p_VN_um.z()};
    // The elevation from the shaft's top surface: dz per horizontal um along the fit's axis, which is the
    // pose's horizontal direction (or the footprint's after a refit, within refit_angle_rad of it).
    const double sigma_rad = tip.elevation_slope_sigma / (1.0 + tip.elevation_slope * tip.elevation_slope);
    if (options_.elevation_from_shaft && tip.elevation_ok && sigma_rad <= options_.max_elevation_sigma_rad) {
      pose->theta_y_rad = std::atan(tip.elevation_slope);
      pose->theta_y_sigma_rad = std::hypot(sigma_rad, options_.elevation_model_sigma_rad);
      pose->direction_V = NeedleAxisFromAngles(pose->theta_z_rad, pose->theta_y_rad);
      pose->R_VN = RotationVNFromAngles(pose->theta_z_rad, pose->theta_y_rad);
      pose->summary.theta_y_from_shaft = true;
    }
  }
  return true;
}

}  // namespace ioct::host
