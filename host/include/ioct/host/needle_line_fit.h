#pragma once
/// @file Huber-robust 2-D line fit by iteratively reweighted least squares with orthogonal distances
/// (DESIGN.md steps 3 and 5; Dehghani et al. fit the top 1 % needle probabilities with a Huber
/// regressor; here the residual is the orthogonal distance, so a steep line is fitted as well as a flat
/// one). Each IRLS step is a weighted total-least-squares fit: the weighted centroid and the principal
/// axis of the weighted 2 x 2 scatter matrix (Huber 1981, "Robust Statistics", ch. 7).
///
/// Frames and units: points are physical coordinates in um of whichever plane the caller fits in (the
/// XY plane of V for the projection, (along-line s, optical depth z) for a virtual B-scan). Never
/// pixels: the voxel grid is anisotropic.

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <span>
#include <string>
#include <vector>

namespace ioct::host {

/// Options of FitLineHuber. Aggregate with defaults; Validate() throws std::invalid_argument naming the
/// field and the accepted range.
struct HuberLineFitOptions {
  /// Huber threshold delta, um: residuals up to delta weigh 1, beyond it delta / |r|. Finite, > 0.
  double huber_threshold_um = 15.0;
  /// Points within this orthogonal distance count as inliers in the summary, um. Finite, > 0.
  double inlier_threshold_um = 30.0;
  int max_iterations = 50;  ///< accepted: 1..1000
  /// Convergence: the line moved less than this (angle change * scatter radius + offset change), um.
  double tolerance_um = 1e-3;
  int min_points = 2;  ///< fewer points (or fewer with positive weight) fail; accepted: >= 2
  void Validate() const;
};

/// Why FitLineHuber stopped.
enum class LineFitStop { kConverged, kMaxIterations, kTooFewPoints, kDegenerate };

/// Stable text: "converged", "max_iterations", "too_few_points", "degenerate".
const char* LineFitStopName(LineFitStop stop);

/// What the fit did, for logs and callers (Ceres-style summary).
struct LineFitSummary {
  LineFitStop stop = LineFitStop::kTooFewPoints;
  bool converged = false;
  int iterations = 0;
  int point_count = 0;
  int inlier_count = 0;          ///< points within inlier_threshold_um of the final line
  double residual_rms_um = 0.0;  ///< RMS orthogonal distance of the inliers
  double huber_cost = 0.0;       ///< sum of weighted Huber losses at the end, um^2
};

/// A line through `point_um` with unit `direction` (its sign is arbitrary: the caller orients it).
struct Line2 {
  Eigen::Vector2d point_um = Eigen::Vector2d::Zero();
  Eigen::Vector2d direction = Eigen::Vector2d::UnitX();
  /// Signed orthogonal distance of p from the line, um (positive to the left of `direction`).
  double SignedDistanceUm(const Eigen::Vector2d& p) const {
    const Eigen::Vector2d d = p - point_um;
    return direction.x() * d.y() - direction.y() * d.x();
  }
  /// Position of p's foot point along the line from point_um, um.
  double AlongUm(const Eigen::Vector2d& p) const { return (p - point_um).dot(direction); }
};

/// The result of FitLineHuber: the line (valid only when summary.stop is kConverged or kMaxIterations)
/// and the summary.
struct LineFitResult {
  Line2 line;
  LineFitSummary summary;
  bool usable() const {
    return summary.stop == LineFitStop::kConverged || summary.stop == LineFitStop::kMaxIterations;
  }
};

/// Fits a line to `points_um` with optional prior weights (`weights` empty, or one finite weight >= 0 per
/// point, e.g. the segmentation probability). Never throws for data (non-finite points are skipped);
/// throws std::invalid_argument on invalid options or a weights span of the wrong size.
/// No allocation. Thread-safe (pure function).
LineFitResult FitLineHuber(std::span<const Eigen::Vector2d> points_um, std::span<const double> weights,
                           const HuberLineFitOptions& options);

/// A pixel chosen from a probability map: its position (network pixel centre) and probability.
struct ProbablePixel {
  float u = 0.0f;  ///< column
  float v = 0.0f;  ///< row
  float probability = 0.0f;
};

/// Picks the pixels of `probability` (CV_32F) in the top `fraction` (0 < fraction <= 1) by probability
/// that also reach `min_probability`, in no particular order. At least one pixel is taken when any
/// reaches min_probability. `scratch` and `out` are reused (no allocation once large enough).
/// Throws std::invalid_argument for a fraction outside (0, 1] or a map that is not CV_32F.
void SelectTopProbabilityPixels(const cv::Mat& probability, double fraction, float min_probability,
                                std::vector<float>* scratch, std::vector<ProbablePixel>* out);

}  // namespace ioct::host
