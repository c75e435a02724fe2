#include "ioct/host/needle_pose.h"

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

#include "needle_pose_internal.h"

namespace ioct::host {
using pose_internal::Clock;
using pose_internal::EdgeDistanceUm;
using pose_internal::Fail;
using pose_internal::FullScale;
using pose_internal::MillisecondsSince;

const char* PoseCodeName(PoseCode code) {
  switch (code) {
    case PoseCode::kOk:
      return "ok";
    case PoseCode::kNeedleNotFound:
      return "needle_not_found";
    case PoseCode::kTipHidden:
      return "tip_hidden";
    case PoseCode::kTooManyLostBScans:
      return "too_many_lost_bscans";
    case PoseCode::kSegmentationFailed:
      return "segmentation_failed";
    case PoseCode::kFitFailed:
      return "fit_failed";
  }
  return "unknown";
}

void NeedlePoseOptions::Validate() const {
  auto fail = [](const std::string& what) {
    throw std::invalid_argument("NeedlePoseOptions::Validate: " + what);
  };
  if (!(top_fraction > 0.0 && top_fraction <= 1.0))
    fail("top_fraction = " + std::to_string(top_fraction) + "; expected (0, 1]");
  if (!(min_probability > 0.0f && min_probability <= 1.0f))
    fail("min_probability = " + std::to_string(min_probability) + "; expected (0, 1]");
  if (min_projection_pixels < 2)
    fail("min_projection_pixels = " + std::to_string(min_projection_pixels) + "; expected >= 2");
  if (min_bscan_pixels < 2)
    fail("min_bscan_pixels = " + std::to_string(min_bscan_pixels) + "; expected >= 2");
  projection_fit.Validate();
  bscan_fit.Validate();
  if (!std::isfinite(column_pitch_um) || column_pitch_um < 0.0)
    fail("column_pitch_um = " + std::to_string(column_pitch_um) +
         "; expected 0 (auto) or a finite value > 0 um");
  if (!std::isfinite(edge_margin_um) || edge_margin_um < 0.0)
    fail("edge_margin_um = " + std::to_string(edge_margin_um) + "; expected a finite value >= 0 um");
  if (!std::isfinite(bottom_margin_um) || bottom_margin_um < 0.0)
    fail("bottom_margin_um = " + std::to_string(bottom_margin_um) + "; expected a finite value >= 0 um");
  if (!(max_lost_fraction >= 0.0 && max_lost_fraction <= 1.0))
    fail("max_lost_fraction = " + std::to_string(max_lost_fraction) + "; expected [0, 1]");
  if (!(max_tip_bscan_span >= 1.0) || !std::isfinite(max_tip_bscan_span))
    fail("max_tip_bscan_span = " + std::to_string(max_tip_bscan_span) + "; expected a finite value >= 1");
  if (!std::isfinite(extent_margin_um) || extent_margin_um < 0.0)
    fail("extent_margin_um = " + std::to_string(extent_margin_um) + "; expected a finite value >= 0 um");
  if (!std::isfinite(needle_layer_exclusion_um) || needle_layer_exclusion_um < 0.0)
    fail("needle_layer_exclusion_um = " + std::to_string(needle_layer_exclusion_um) +
         "; expected a finite value >= 0 um");
  if (!std::isfinite(tip_band_um) || tip_band_um <= 0.0)
    fail("tip_band_um = " + std::to_string(tip_band_um) + "; expected a finite value > 0 um");
  ridge.Validate();
  tip_fit.Validate();
  if (!(gate_probability >= 0.0 && gate_probability < 1.0))
    fail("gate_probability = " + std::to_string(gate_probability) + "; expected [0, 1)");
  if (!(gate_tissue_fraction >= 0.0 && gate_tissue_fraction <= 1.0))
    fail("gate_tissue_fraction = " + std::to_string(gate_tissue_fraction) + "; expected [0, 1]");
  if (!(max_elevation_sigma_rad > 0.0 && max_elevation_sigma_rad <= std::numbers::pi / 2.0))
    fail("max_elevation_sigma_rad = " + std::to_string(max_elevation_sigma_rad) + "; expected (0, pi/2]");
  if (!std::isfinite(elevation_model_sigma_rad) || elevation_model_sigma_rad < 0.0)
    fail("elevation_model_sigma_rad = " + std::to_string(elevation_model_sigma_rad) +
         "; expected a finite value >= 0");
  if (!(refit_angle_rad > 0.0 && refit_angle_rad <= std::numbers::pi / 2.0))
    fail("refit_angle_rad = " + std::to_string(refit_angle_rad) + "; expected (0, pi/2]");
  if (!std::isfinite(gate_margin_um) || gate_margin_um < 0.0)
    fail("gate_margin_um = " + std::to_string(gate_margin_um) + "; expected a finite value >= 0 um");
  if (!std::isfinite(network_tip_sigma_um) || network_tip_sigma_um <= 0.0)
    fail("network_tip_sigma_um = " + std::to_string(network_tip_sigma_um) +
         "; expected a finite value > 0 um");
  if (!std::isfinite(inserted_tip_sigma_um) || inserted_tip_sigma_um < 0.0)
    fail("inserted_tip_sigma_um = " + std::to_string(inserted_tip_sigma_um) + "; expected a finite value >= 0 um");
  if (!std::isfinite(inserted_depth_um) || inserted_depth_um < 0.0)
    fail("inserted_depth_um = " + std::to_string(inserted_depth_um) + "; expected a finite value >= 0 um");
  refraction.Validate();
  layers.Validate();
  if (threads < 1 || threads > 64) fail("threads = " + std::to_string(threads) + "; expected 1..64");
}

Eigen::Matrix3d RotationVNFromAngles(double theta_z_rad, double theta_y_rad) {
  return (Eigen::AngleAxisd(std::numbers::pi / 2.0 - theta_z_rad, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(-theta_y_rad, Eigen::Vector3d::UnitY()))
      .toRotationMatrix();
}

Eigen::Vector3d NeedleAxisFromAngles(double theta_z_rad, double theta_y_rad) {
  return {std::cos(theta_y_rad) * std::sin(theta_z_rad), std::cos(theta_y_rad) * std::cos(theta_z_rad),
          std::sin(theta_y_rad)};
}

NeedlePoseEstimator::NeedlePoseEstimator(std::unique_ptr<Segmenter> projection_network,
                                         std::unique_ptr<Segmenter> bscan_network,
                                         const NeedlePoseOptions& options)
    : projection_network_(std::move(projection_network)),
      bscan_network_(std::move(bscan_network)),
      options_(options) {
  options_.Validate();
  if (!projection_network_ || !bscan_network_) {
    throw std::invalid_argument("NeedlePoseEstimator: both networks are required (got null)");
  }
  if (projection_network_->class_count() < 2) {
    throw std::invalid_argument("NeedlePoseEstimator: projection network has " +
                                std::to_string(projection_network_->class_count()) +
                                " classes; expected >= 2 (background, needle)");
  }
  if (bscan_network_->class_count() < 4) {
    throw std::invalid_argument("NeedlePoseEstimator: B-scan network has " +
                                std::to_string(bscan_network_->class_count()) +
                                " classes; expected >= 4 (background, needle, ILM, RPE)");
  }
}

void NeedlePoseEstimator::Estimate(const Volume& volume, const AxialProjection* projection,
                                   NeedlePose* pose) {
  const Clock::time_point start = Clock::now();
  pose->code = PoseCode::kOk;
  pose->message.clear();
  pose->summary = PoseSummary{};
  pose->timing = PoseTiming{};
  pose->ilm_found_at_tip = false;
  const VolumeGeometry& g = volume.geometry();

  // Stage 2: the axial projection (or the assembler's, already complete).
  Clock::time_point stage = Clock::now();
  const AxialProjection* used = projection;
  if (used == nullptr || !(used->geometry() == g) || used->image().empty()) {
    projection_.Compute(volume, options_.threads);
    used = &projection_;
  }
  pose->timing.projection_ms = MillisecondsSince(stage);
  int lost = 0;
  for (int j = 0; j < g.bscan_count; ++j) lost += volume.bscan_present(j) ? 0 : 1;
  pose->summary.lost_bscans = lost;
  if (g.bscan_count < 3 || g.ascan_count < 3) {
    Fail(pose, PoseCode::kNeedleNotFound,
         "a volume of " + std::to_string(g.ascan_count) + " x " + std::to_string(g.bscan_count) +
             " A-scans has no axial projection to find a needle in; at least 3 x 3 needed");
  } else if (lost > options_.max_lost_fraction * g.bscan_count) {
    Fail(pose, PoseCode::kTooManyLostBScans,
         std::to_string(lost) + " of " + std::to_string(g.bscan_count) + " B-scans lost; at most " +
             std::to_string(static_cast<int>(options_.max_lost_fraction * g.bscan_count)) + " accepted");
  } else if (FitProjection(volume, *used, pose)) {
    FitVirtualBScan(volume, pose);
  }
  pose->timing.total_ms = MillisecondsSince(start);
}

bool NeedlePoseEstimator::FitProjection(const Volume& volume, const AxialProjection& projection,
                                        NeedlePose* pose) {
  const VolumeGeometry& g = volume.geometry();
  Clock::time_point stage = Clock::now();
  projection.FilledForNetwork(FullScale(volume), &projection_input_);
  const SegmentStatus status = projection_network_->Segment(projection_input_, &projection_output_);
  pose->timing.projection_network_ms = MillisecondsSince(stage);
  if (!status.ok) {
    Fail(pose, PoseCode::kSegmentationFailed, "projection network: " + status.message);
    return false;
  }
  if (projection_output_.probability.size() < 2 || projection_output_.probability[1].type() != CV_32F) {
    Fail(pose, PoseCode::kSegmentationFailed, "projection network returned no CV_32F needle map");
    return false;
  }

  stage = Clock::now();
  const cv::Mat& needle = projection_output_.probability[1];
  SelectTopProbabilityPixels(needle, options_.top_fraction, options_.min_probability, &scratch_, &pixels_);
  points_.clear();
  weights_.clear();
  for (const ProbablePixel& px : pixels_) {
    const cv::Point2d q = projection_output_.InputFromNetwork(px.u, px.v);
    const int row = std::clamp(static_cast<int>(std::lround(q.y)), 0, g.bscan_count - 1);
    if (!projection.row_present(row)) continue;  // filled from neighbours: not evidence
    points_.emplace_back(q.x * g.spacing_x_um, q.y * g.spacing_y_um);
    weights_.push_back(px.probability);
  }
  pose->summary.projection_points = static_cast<int>(points_.size());
  if (static_cast<int>(points_.size()) < options_.min_projection_pixels) {
    pose->timing.projection_fit_ms = MillisecondsSince(stage);
    Fail(pose, PoseCode::kNeedleNotFound,
         "projection: " + std::to_string(points_.size()) +
             " needle pixels at probability >= " + std::to_string(options_.min_probability) + "; at least " +
             std::to_string(options_.min_projection_pixels) + " needed");
    return false;
  }
  const LineFitResult fit = FitLineHuber(points_, weights_, options_.projection_fit);
  pose->summary.projection_fit = fit.summary;
  if (!fit.usable()) {
    pose->timing.projection_fit_ms = MillisecondsSince(stage);
    Fail(pose, PoseCode::kFitFailed,
         std::string("projection line fit: ") + LineFitStopName(fit.summary.stop));
    return false;
  }
  // Extent of the needle along the line: every needle pixel near it (not only the top fraction).
  double t_min = std::numeric_limits<double>::infinity();
  double t_max = -std::numeric_limits<double>::infinity();
  for (int v = 0; v < needle.rows; ++v) {
    const float* row = needle.ptr<float>(v);
    for (int u = 0; u < needle.cols; ++u) {
      if (!(row[u] >= options_.min_probability)) continue;
      const cv::Point2d q = projection_output_.InputFromNetwork(u, v);
      const Eigen::Vector2d p(q.x * g.spacing_x_um, q.y * g.spacing_y_um);
      if (std::abs(fit.line.SignedDistanceUm(p)) > options_.projection_fit.inlier_threshold_um) continue;
      const double t = fit.line.AlongUm(p);
      t_min = std::min(t_min, t);
      t_max = std::max(t_max, t);
    }
  }
  line_xy_ = fit.line;
  // Slope standard deviation of a line fitted to n points spread evenly over length L: rms / (L sqrt(n /
  // 12)).
  pose->theta_z_sigma_rad =
      fit.summary.residual_rms_um /
      std::max((t_max - t_min) * std::sqrt(std::max(fit.summary.inlier_count, 1) / 12.0), 1.0);
  extent_low_xy_ = line_xy_.point_um + t_min * line_xy_.direction;
  extent_high_xy_ = line_xy_.point_um + t_max * line_xy_.direction;
  // An end within the margin plus one A-scan / B-scan pitch (the grid's own quantisation) is at the edge.
  const double shaft_margin_um = options_.edge_margin_um + std::max(g.spacing_x_um, g.spacing_y_um);
  bool near_low = EdgeDistanceUm(g, extent_low_xy_) < shaft_margin_um;
  bool near_high = EdgeDistanceUm(g, extent_high_xy_) < shaft_margin_um;
  // A shaft that bends away from the fitted line still touches the edge: any pixel at the border of a
  // needle component that reaches the line counts for the end of the line it is nearer to.
  const int components = ConnectedComponents(needle, options_.min_probability, &labels_, &stack_);
  component_mass_.assign(static_cast<std::size_t>(components), 0.0);  // 1: the component reaches the line
  for (int pass = 0; pass < 2; ++pass) {
    for (int v = 0; v < needle.rows; ++v) {
      for (int u = 0; u < needle.cols; ++u) {
        const int label = labels_[static_cast<std::size_t>(v) * needle.cols + u];
        if (label < 0) continue;
        const cv::Point2d q = projection_output_.InputFromNetwork(u, v);
        const Eigen::Vector2d p(q.x * g.spacing_x_um, q.y * g.spacing_y_um);
        if (pass == 0) {
          if (std::abs(fit.line.SignedDistanceUm(p)) <= options_.projection_fit.inlier_threshold_um)
            component_mass_[static_cast<std::size_t>(label)] = 1.0;
        } else if (component_mass_[static_cast<std::size_t>(label)] > 0.0 &&
                   EdgeDistanceUm(g, p) < shaft_margin_um) {
          (fit.line.AlongUm(p) < 0.5 * (t_min + t_max) ? near_low : near_high) = true;
        }
      }
    }
  }
  pose->summary.projection_ok = true;
  pose->timing.projection_fit_ms = MillisecondsSince(stage);
  if (near_low && near_high) {
    Fail(pose, PoseCode::kTipHidden,
         "the needle runs from edge to edge of the volume in the projection (" +
             std::to_string(static_cast<int>(t_max - t_min)) + " um long): its tip is outside");
    return false;
  }
  orientation_known_ = near_low || near_high;
  if (near_high) line_xy_.direction = -line_xy_.direction;  // the tip is at the end away from the edge
  pose->summary.orientation = orientation_known_ ? "edge" : "depth";
  pose->theta_z_rad = std::atan2(line_xy_.direction.x(), line_xy_.direction.y());
  return true;
}

}  // namespace ioct::host
