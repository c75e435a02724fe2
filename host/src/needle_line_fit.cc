#include "ioct/host/needle_line_fit.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace ioct::host {
namespace {

struct WeightedFit {
  bool ok = false;
  Line2 line;
};

// Weighted total least squares: centroid and principal axis of the weighted scatter.
WeightedFit WeightedTotalLeastSquares(std::span<const Eigen::Vector2d> points, std::span<const double> prior,
                                      const Line2* previous, double threshold_um) {
  double sw = 0.0, sx = 0.0, sy = 0.0;
  auto weight = [&](std::size_t n) {
    const Eigen::Vector2d& p = points[n];
    if (!p.allFinite()) return 0.0;
    double w = prior.empty() ? 1.0 : prior[n];
    if (!(w > 0.0) || !std::isfinite(w)) return 0.0;
    if (previous != nullptr) {
      const double r = std::abs(previous->SignedDistanceUm(p));
      if (r > threshold_um) w *= threshold_um / r;
    }
    return w;
  };
  for (std::size_t n = 0; n < points.size(); ++n) {
    const double w = weight(n);
    sw += w;
    sx += w * points[n].x();
    sy += w * points[n].y();
  }
  WeightedFit fit;
  if (!(sw > 0.0)) return fit;
  const Eigen::Vector2d centroid(sx / sw, sy / sw);
  double cxx = 0.0, cxy = 0.0, cyy = 0.0;
  for (std::size_t n = 0; n < points.size(); ++n) {
    const double w = weight(n);
    if (w == 0.0) continue;
    const Eigen::Vector2d d = points[n] - centroid;
    cxx += w * d.x() * d.x();
    cxy += w * d.x() * d.y();
    cyy += w * d.y() * d.y();
  }
  // Principal axis angle of the symmetric 2 x 2 scatter matrix.
  if (cxx + cyy <= 0.0) return fit;
  const double angle = 0.5 * std::atan2(2.0 * cxy, cxx - cyy);
  fit.ok = true;
  fit.line.point_um = centroid;
  fit.line.direction = {std::cos(angle), std::sin(angle)};
  if (previous != nullptr && fit.line.direction.dot(previous->direction) < 0.0) {
    fit.line.direction = -fit.line.direction;
  }
  return fit;
}

}  // namespace

void HuberLineFitOptions::Validate() const {
  auto fail = [](const std::string& what) {
    throw std::invalid_argument("HuberLineFitOptions::Validate: " + what);
  };
  if (!std::isfinite(huber_threshold_um) || huber_threshold_um <= 0.0)
    fail("huber_threshold_um = " + std::to_string(huber_threshold_um) + "; expected a finite value > 0 um");
  if (!std::isfinite(inlier_threshold_um) || inlier_threshold_um <= 0.0)
    fail("inlier_threshold_um = " + std::to_string(inlier_threshold_um) + "; expected a finite value > 0 um");
  if (max_iterations < 1 || max_iterations > 1000)
    fail("max_iterations = " + std::to_string(max_iterations) + "; expected 1..1000");
  if (!std::isfinite(tolerance_um) || tolerance_um <= 0.0)
    fail("tolerance_um = " + std::to_string(tolerance_um) + "; expected a finite value > 0 um");
  if (min_points < 2) fail("min_points = " + std::to_string(min_points) + "; expected >= 2");
}

const char* LineFitStopName(LineFitStop stop) {
  switch (stop) {
    case LineFitStop::kConverged:
      return "converged";
    case LineFitStop::kMaxIterations:
      return "max_iterations";
    case LineFitStop::kTooFewPoints:
      return "too_few_points";
    case LineFitStop::kDegenerate:
      return "degenerate";
  }
  return "unknown";
}

LineFitResult FitLineHuber(std::span<const Eigen::Vector2d> points_um, std::span<const double> weights,
                           const HuberLineFitOptions& options) {
  options.Validate();
  if (!weights.empty() && weights.size() != points_um.size()) {
    throw std::invalid_argument("FitLineHuber: " + std::to_string(weights.size()) + " weights for " +
                                std::to_string(points_um.size()) + " points; expected none or one per point");
  }
  LineFitResult result;
  LineFitSummary& s = result.summary;
  int usable = 0;
  for (std::size_t n = 0; n < points_um.size(); ++n) {
    const bool weighted = weights.empty() || (weights[n] > 0.0 && std::isfinite(weights[n]));
    if (points_um[n].allFinite() && weighted) ++usable;
  }
  s.point_count = usable;
  if (usable < options.min_points) {
    s.stop = LineFitStop::kTooFewPoints;
    return result;
  }
  WeightedFit fit = WeightedTotalLeastSquares(points_um, weights, nullptr, options.huber_threshold_um);
  if (!fit.ok) {
    s.stop = LineFitStop::kDegenerate;
    return result;
  }
  // Scale for the angle change: the weighted spread of the points along the line.
  double spread_um = 0.0;
  for (const Eigen::Vector2d& p : points_um) {
    if (p.allFinite()) spread_um = std::max(spread_um, std::abs(fit.line.AlongUm(p)));
  }
  s.stop = LineFitStop::kMaxIterations;
  for (s.iterations = 1; s.iterations <= options.max_iterations; ++s.iterations) {
    const Line2 previous = fit.line;
    fit = WeightedTotalLeastSquares(points_um, weights, &previous, options.huber_threshold_um);
    if (!fit.ok) {
      s.stop = LineFitStop::kDegenerate;
      return result;
    }
    const double angle_change = std::acos(std::clamp(fit.line.direction.dot(previous.direction), -1.0, 1.0));
    const double offset_change = std::abs(previous.SignedDistanceUm(fit.line.point_um));
    if (angle_change * spread_um + offset_change < options.tolerance_um) {
      s.stop = LineFitStop::kConverged;
      break;
    }
  }
  s.iterations = std::min(s.iterations, options.max_iterations);
  s.converged = s.stop == LineFitStop::kConverged;
  result.line = fit.line;
  double sum_sq = 0.0;
  const double delta = options.huber_threshold_um;
  for (std::size_t n = 0; n < points_um.size(); ++n) {
    if (!points_um[n].allFinite()) continue;
    const double w = weights.empty() ? 1.0 : weights[n];
    if (!(w > 0.0) || !std::isfinite(w)) continue;
    const double r = std::abs(result.line.SignedDistanceUm(points_um[n]));
    s.huber_cost += w * (r <= delta ? 0.5 * r * r : delta * (r - 0.5 * delta));
    if (r <= options.inlier_threshold_um) {
      ++s.inlier_count;
      sum_sq += r * r;
    }
  }
  s.residual_rms_um = s.inlier_count > 0 ? std::sqrt(sum_sq / s.inlier_count) : 0.0;
  return result;
}

void SelectTopProbabilityPixels(const cv::Mat& probability, double fraction, float min_probability,
                                std::vector<float>* scratch, std::vector<ProbablePixel>* out) {
  if (!(fraction > 0.0 && fraction <= 1.0)) {
    throw std::invalid_argument("SelectTopProbabilityPixels: fraction = " + std::to_string(fraction) +
                                "; expected (0, 1]");
  }
  if (probability.type() != CV_32F) {
    throw std::invalid_argument("SelectTopProbabilityPixels: probability map type " +
                                std::to_string(probability.type()) + "; expected CV_32F");
  }
  out->clear();
  const std::size_t total = probability.total();
  if (total == 0) return;
  // Only candidates at or above min_probability can be kept: most of a needle map is near 0.
  scratch->clear();
  for (int v = 0; v < probability.rows; ++v) {
    const float* row = probability.ptr<float>(v);
    for (int u = 0; u < probability.cols; ++u) {
      if (row[u] >= min_probability && std::isfinite(row[u])) scratch->push_back(row[u]);
    }
  }
  if (scratch->empty()) return;
  const std::size_t keep = std::max<std::size_t>(1, static_cast<std::size_t>(std::floor(fraction * total)));
  float cut = min_probability;
  if (scratch->size() > keep) {
    // The keep-th largest probability is the cut; ties at the cut are all taken.
    std::nth_element(scratch->begin(), scratch->begin() + static_cast<std::ptrdiff_t>(keep - 1),
                     scratch->end(), std::greater<float>());
    cut = std::max((*scratch)[keep - 1], min_probability);
  }
  for (int v = 0; v < probability.rows; ++v) {
    const float* row = probability.ptr<float>(v);
    for (int u = 0; u < probability.cols; ++u) {
      if (row[u] >= cut && std::isfinite(row[u]))
        out->push_back({static_cast<float>(u), static_cast<float>(v), row[u]});
    }
  }
}

}  // namespace ioct::host
