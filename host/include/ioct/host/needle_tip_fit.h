#pragma once
/// @file The needle tip in 3-D, sub-voxel, from the volume's raw intensities (issue 11; stage 5b of
/// docs/vision.md). The networks give the prior (the projection's line, the virtual B-scan's axis and
/// tip); this stage measures the tip in the full-resolution volume around that prior:
///  1. Fixed-pattern suppression: a per-depth background level, the `background_quantile` of the samples at
///     that depth over a grid of A-scans (computed for the depths the fit examines), is subtracted from
///     every sample. Reflections that most A-scans show at one depth (the Laves volumes' artefact rows, a
///     flat fluid surface) vanish; a needle, which covers a small share of the A-scans at any depth, keeps
///     its level.
///  2. Needle surface per A-scan: the peak of the suppressed samples in a depth window (of reflections at
///     least two samples deep: single-sample salt is no surface), and the top surface = the first local
///     maximum after the samples reach half that peak, refined by a parabola (a plateau: its upper edge).
///  3. Footprint: the A-scans whose peak reaches `footprint_level` x the shaft's level (median peak along
///     the shaft behind the prior tip, in the prior's depth window), grown as one region from the shaft
///     (gaps up to `bridge_gap_um` bridged); each new A-scan is examined in a depth window around the top
///     surface of the A-scan it was reached from, so that a needle that bends or tapers away from the
///     prior's straight axis is followed and bright structures that do not touch the needle are not.
///     Optionally limited to an XY gate (NeedleFootprintGate) and to A-scans dark below their reflection
///     (`require_shadow`): the estimator turns both on where the slice shows tissue. Where the first surface
///     from above is tissue (not dark below: the ILM over a needle inside the retina), the growth takes the
///     next reflection below that reaches `below_tissue_level` of the shaft's level and is dark below.
///  4. The tip along the axis: the amplitude map (peaks inside the region, 0 outside) is sampled along lines
///     parallel to the axis; the tip is the last position where the profile reaches `end_level` of the
///     needle's own front part (the last `front_length` of the footprint, i.e. the bevel's level, not the
///     shaft's), interpolated between the samples: sub-pitch. Its lateral position is the amplitude-weighted
///     centre of the lines just behind it; its depth the top surface of the front A-scans, an IRLS line
///     extrapolated to the end along the surface's own slope.
///  4b. The elevation: the top surface of the region's A-scans along the shaft behind the bevel (a
///     cylinder's top line is parallel to its axis), z = a + slope t + c l + e l^2 (t along, l lateral:
///     the cylinder's cross-section and a corridor slightly off the needle's line) fitted by iteratively
///     reweighted least squares; the needle's own theta_y, not the slope of a segmented band that
///     includes the bevel.
///  5. Covariance in (along the axis in XY, lateral, depth) from the fit: the grid's quantisation along
///     each direction, the noise over the edge's slope along the axis, the depth line's robust residual and
///     the slope's coupling of depth to the end, plus a floor (`model_sigma_um`), times
///     `covariance_scale`, rotated into V.
/// Every length that matters for sampling is derived from the volume's spacing (the step along the axis,
/// the lateral sampling, the front length's minimum of three pitches), so that the same code works at 2.5 um
/// and at 47 um lateral pitch.
///
/// Frames and units: V = volume frame (volume.h), um, z = optical depth. The fit's own frame: along = the
/// prior axis' horizontal direction u (towards the tip), lateral = w (horizontal, perpendicular to u),
/// depth = z.

#include <Eigen/Core>
#include <cstddef>
#include <limits>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "ioct/host/volume.h"

namespace ioct::host {

/// The 95 % quantile of the chi-square distribution with 3 degrees of freedom: a 3-D Gaussian error e with
/// covariance S lies inside its 95 % ellipsoid when e^T S^-1 e <= this; the ellipsoid's semi-axes are
/// sqrt(this x eigenvalue).
inline constexpr double kChiSquare95ThreeDof = 7.815;

/// Options of FitNeedleTip. Aggregate with defaults; Validate() throws std::invalid_argument naming the
/// field and the accepted range.
struct NeedleTipFitOptions {
  /// Per-depth background: this quantile of the samples at each depth over the A-scan grid. (0, 1).
  double background_quantile = 0.75;
  /// Half width of the corridor around the prior axis in which A-scans are examined, um. Finite, > 0.
  double corridor_half_width_um = 400.0;
  /// How far behind the prior tip the corridor starts (the shaft's reference section lies there), um.
  double behind_um = 600.0;
  /// Length of the shaft section behind the prior tip that sets the needle's level, um; at least three
  /// A-scan pitches are used. Finite, > 0.
  double reference_length_um = 200.0;
  /// Depth window around the prior axis in which the needle's surface is looked for: this far above it
  /// and `depth_below_um` below it, um (optical). Finite, > 0.
  double depth_above_um = 400.0;
  double depth_below_um = 400.0;
  /// The footprint: A-scans whose peak reaches this share of the shaft's level. (0, 1).
  double footprint_level = 0.3;
  /// Gaps in the footprint up to this length are bridged (at least two A-scans and two B-scans), um.
  /// Finite, > 0.
  double bridge_gap_um = 20.0;
  /// Depth margin around the neighbour's top surface in which the footprint's growth looks for the
  /// surface of the next A-scan, added to max_surface_slope x their lateral distance, um. Small enough
  /// that the growth does not jump from the tip down to tissue below it. Finite, > 0.
  double track_depth_um = 60.0;
  /// Steepest slope of the needle's top surface (depth per lateral distance; the shaft's pitch plus the
  /// bevel), dimensionless. Finite, > 0.
  double max_surface_slope = 1.0;
  /// Only A-scans dark below their reflection belong to the footprint: the surface's bright run (raw
  /// samples >= half the raw level at the surface) is at most max_reflection_um deep, and below it the mean
  /// raw level over shadow_depth_um stays under shadow_fraction x the surface's (a metal needle's shadow;
  /// tissue as bright as the needle goes on reflecting). Off by default; the estimator turns it on when
  /// there is tissue in the slice. Lengths finite > 0, shadow_fraction (0, 1).
  bool require_shadow = false;
  double shadow_depth_um = 80.0;
  double max_reflection_um = 100.0;
  double shadow_fraction = 0.2;  // 0.3 let the retina's nuclear layers under a bright ILM pass as shadow
  /// A needle inside the retina: where the first surface from above is tissue (not dark below it), the
  /// growth takes the top of the A-scan's brightest reflection instead when that peak reaches this share of
  /// the shaft's level and is dark below (with require_shadow only). [0, 1]; 1 = never.
  double below_tissue_level = 0.5;
  /// The end: where the profile along the axis falls below this share of the front part's level. (0, 1).
  double end_level = 0.5;
  /// Length of the needle's front part whose level the end is judged against, um; at least three
  /// A-scan pitches along the axis. Finite, > 0.
  double front_length_um = 60.0;
  /// The footprint's top surface must be one surface: the median change between neighbouring footprint
  /// A-scans along the better grid axis, over what a surface can change by there (max_surface_slope x
  /// pitch + 2 depth samples), at most this (NeedleTipFit::surface_incoherence; needles measured 0.2-0.4
  /// on the simulator's grid and up to 0.86 on the Laves volumes, a footprint grown through a glass
  /// pipette's speckle 5). Larger, or fewer than 8 neighbouring pairs along both axes: kNoShaft. Finite, > 0.
  double max_surface_incoherence = 1.5;
  /// Smallest shaft level, in robust standard deviations of the background noise; a needle dimmer than
  /// this is not measured (kLowContrast). Finite, > 0.
  double min_contrast_sigma = 6.0;
  /// A tip whose footprint touches the volume's XY border within this many A-scan pitches may go on
  /// outside: kTipAtBorder. Finite, >= 0.
  double border_pitches = 1.0;
  /// The needle's elevation (theta_y) from its top surface along the shaft: a cylinder's top line is
  /// parallel to its axis, the bevel's face is not. The section used ends `bevel_length_um` behind the
  /// tip (the bevel: outer diameter / tan(bevel angle), 302 um for a 36 G needle at 20 deg, plus a margin)
  /// and is `elevation_length_um` long. Finite, > 0.
  double bevel_length_um = 330.0;
  double elevation_length_um = 400.0;
  /// Floor of each standard deviation of the covariance: what the fit does not see (bevel roll, the
  /// needle model), um. Finite, >= 0.
  double model_sigma_um = 8.0;
  /// Scale applied to the covariance after the floor, calibrated on simulated volumes so that ~95 % of the
  /// true tips lie inside the 95 % ellipsoid (docs/vision.md). Finite, > 0.
  double covariance_scale = 1.5;
  void Validate() const;
};

/// Why FitNeedleTip stopped.
enum class NeedleTipFitCode {
  kOk,
  kNoShaft,  ///< no needle surface along the shaft behind the prior tip (the prior is not on a needle), or
             ///< a footprint too small or too incoherent to be a needle's surface
  kLowContrast,  ///< the shaft's level is not above the background noise
  kTipAtBorder,  ///< the footprint's front touches the volume's XY border: the tip may be outside
  kBadPrior,     ///< the prior tip or axis is not finite or outside the volume
};

/// Stable text: "ok", "no_shaft", "low_contrast", "tip_at_border", "bad_prior".
const char* NeedleTipFitCodeName(NeedleTipFitCode code);

/// Result of FitNeedleTip with its summary.
struct [[nodiscard]] NeedleTipFit {
  NeedleTipFitCode code = NeedleTipFitCode::kBadPrior;
  std::string message;
  Eigen::Vector3d p_VN_um = Eigen::Vector3d::Zero();  ///< the tip, optical depth
  /// Covariance of p_VN_um in V, um^2 (symmetric positive definite when ok).
  Eigen::Matrix3d covariance_um2 = Eigen::Matrix3d::Identity();
  /// Standard deviations in the fit's frame (along in XY, lateral, depth), um, before the rotation into V.
  Eigen::Vector3d sigma_needle_um = Eigen::Vector3d::Zero();
  double shaft_level = 0.0;     ///< median peak along the reference shaft, sample units above background
  double front_level = 0.0;     ///< level of the front part the end is judged against
  double noise_sigma = 0.0;     ///< robust standard deviation of the suppressed background, sample units
  double moved_along_um = 0.0;  ///< tip - prior tip along d_V, um (positive = further forward)
  int footprint_ascans = 0;     ///< A-scans in the needle's region
  int corridor_ascans = 0;      ///< A-scans examined
  int suppressed_rows = 0;      ///< depths whose background level is above the noise (fixed pattern)
  /// Median |change| of the top surface between footprint A-scans adjacent along x / y, um (NaN with fewer
  /// than 8 such pairs), and the smaller over the two axes of that step over what a surface can change by
  /// (max_surface_slope x pitch + 2 depth samples): below ~0.5 for a needle, ~1 and more for noise.
  double surface_step_x_um = std::numeric_limits<double>::quiet_NaN();
  double surface_step_y_um = std::numeric_limits<double>::quiet_NaN();
  double surface_incoherence = std::numeric_limits<double>::infinity();
  /// The needle's elevation from its shaft's top surface (see bevel_length_um): dz / dt along the prior
  /// axis' horizontal direction (optical depth per horizontal um; theta_y = atan of it) and its standard
  /// deviation from the fit's residuals. elevation_ok is false when the section behind the bevel has too
  /// few A-scans or spans too little length (then the caller keeps its own angle).
  bool elevation_ok = false;
  double elevation_slope = 0.0;
  double elevation_slope_sigma = 0.0;
  int elevation_ascans = 0;
  /// Principal direction of the footprint in XY (amplitude-weighted), oriented like the prior's: when it
  /// differs from the prior's direction, the corridor was off the needle (the caller may fit again along it).
  Eigen::Vector2d footprint_axis_xy = Eigen::Vector2d::UnitY();
  bool ok() const { return code == NeedleTipFitCode::kOk; }
};

/// Where in XY the needle may be, from the projection network (a dilated mask at the network's
/// resolution): the footprint never grows outside it, so that tissue that touches the needle and is as
/// bright as it (a log-scaled display saturates both) is not taken for its continuation. Empty = no gate.
struct NeedleFootprintGate {
  cv::Mat allowed;       ///< CV_8U, nonzero where the needle may be; (row, column) = network pixel (v, u)
  double scale_x = 1.0;  ///< A-scans per network pixel along u
  double scale_y = 1.0;  ///< B-scans per network pixel along v
  /// Builds `allowed` from a needle probability map (CV_32F, network resolution; scale_x / scale_y A-scans
  /// / B-scans per pixel) of a volume of geometry `g`: pixels at or above `probability`, dilated by a
  /// rectangle of `margin_um` but at least one A-scan / B-scan pitch along each axis (a coarse grid's edge
  /// A-scans are partly needle). No allocation once the map's size repeats (cv::dilate would allocate its
  /// filter engine on every call).
  void Build(const cv::Mat& probability_map, double map_scale_x, double map_scale_y, const VolumeGeometry& g,
             double probability, double margin_um);
  /// Whether A-scan (i, j) lies in an allowed pixel (true for every A-scan when `allowed` is empty).
  bool Allows(int i, int j) const {
    if (allowed.empty()) return true;
    const int u = static_cast<int>((i + 0.5) / scale_x), v = static_cast<int>((j + 0.5) / scale_y);
    if (u < 0 || v < 0 || u >= allowed.cols || v >= allowed.rows) return false;
    return allowed.at<std::uint8_t>(v, u) != 0;
  }

 private:
  cv::Mat mask_, temp_;  // Build's scratch
};

/// Scratch buffers of FitNeedleTip, reused between volumes (no allocation once large enough). After a fit,
/// the per-A-scan maps cover the box of A-scans [box_i0, box_i0 + box_ni) x [box_j0, box_j0 + box_nj),
/// row-major (j outer): for debugging images.
struct NeedleTipFitScratch {
  int box_i0 = 0, box_j0 = 0, box_ni = 0, box_nj = 0;
  std::vector<double> background;  // per depth
  std::vector<std::size_t> grid;   // offsets of the background's A-scans
  std::vector<float> values;
  std::vector<float> row;
  std::vector<float> amplitude;         ///< peak per A-scan of the box, -1 where not examined
  std::vector<float> top_um;            ///< top surface per A-scan of the box (optical, um), NaN where none
  std::vector<int> region;              ///< 1 where the A-scan belongs to the needle's footprint
  std::vector<float> window_center_um;  // per A-scan: depth its window was centred on
  std::vector<int> stack;
  std::vector<double> profile;
  std::vector<Eigen::Vector3d> near_points;
  std::vector<Eigen::Vector3d> shaft_points;  // (t, l, z) of the elevation's section
};

/// Measures the tip around the prior `prior_tip_V_um` with the axis `prior_axis_V` (unit, towards the
/// tip). Lost B-scans are never read (they count as no needle). Never throws for data (only for invalid
/// options); returns a code and a message when no tip could be measured.
/// `gate` (optional) limits the footprint in XY.
NeedleTipFit FitNeedleTip(const Volume& volume, const Eigen::Vector3d& prior_tip_V_um,
                          const Eigen::Vector3d& prior_axis_V, const NeedleTipFitOptions& options,
                          NeedleTipFitScratch* scratch, const NeedleFootprintGate* gate = nullptr);

}  // namespace ioct::host
