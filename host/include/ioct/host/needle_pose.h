#pragma once
/// @file 5-DoF needle pose from one iOCT volume (DESIGN.md steps 2-6; Dehghani et al., "Robotic
/// Navigation Autonomy for Subretinal Injection via Intelligent Real-Time Virtual iOCT Volume Slicing"):
/// axial projection -> projection network -> Huber line fit of the top 1 % needle probabilities in the
/// XY plane (theta_z) -> intelligent virtual B-scan through that line -> B-scan network (needle, ILM,
/// RPE) -> Huber line fit of the needle pixels in the (along-line, depth) plane (theta_y, tip).
///
/// Frames and units: V = volume frame (volume.h), um, z = OPTICAL depth. Angles in radians.
///   theta_z: angle of the needle's in-plane direction from +Y towards +X, in (-pi, pi]; the in-plane
///            direction is (sin theta_z, cos theta_z).
///   theta_y: pitch below the horizontal, positive when the tip is deeper (+Z), in [-pi/2, pi/2],
///            measured in V (optical depth).
///   d_V = (cos theta_y sin theta_z, cos theta_y cos theta_z, sin theta_y): unit needle axis towards
///         the tip. The tip N is the innermost needle point along d_V.
///   R_VN = Rz(pi/2 - theta_z) * Ry(-theta_y) with right-handed elementary rotations
///         (Rz(a) = [c -s 0; s c 0; 0 0 1], Ry(b) = [c 0 s; 0 1 0; -s 0 c]): the paper's
///         "R = Rz(theta_z) Ry(theta_y)" written for these angle conventions. It maps the needle's
///         x_N axis to d_V, y_N to the horizontal (-cos theta_z, sin theta_z, 0), and
///         z_N = x_N x y_N.
///   p_VN: tip in V (optical depth); p_VN_geometric: the same with z converted to geometric depth
///         below the ILM found in the virtual B-scan (refraction.h; unchanged when no ILM is found).

#include <Eigen/Core>
#include <array>
#include <chrono>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "ioct/host/axial_projection.h"
#include "ioct/host/bscan_needle_tip.h"
#include "ioct/host/layer_boundaries.h"
#include "ioct/host/needle_line_fit.h"
#include "ioct/host/needle_tip_fit.h"
#include "ioct/host/refraction.h"
#include "ioct/host/segmenter.h"
#include "ioct/host/virtual_bscan.h"
#include "ioct/host/volume.h"

namespace ioct::host {

/// Why no pose was produced.
enum class PoseCode {
  kOk,
  kNeedleNotFound,      ///< too few needle pixels in the projection or the virtual B-scan
  kTipHidden,           ///< the needle is cut by the volume edge so that the tip is not inside
  kTooManyLostBScans,   ///< too many B-scans lost overall or next to the tip
  kSegmentationFailed,  ///< a network failed or returned maps of the wrong shape
  kFitFailed,           ///< a line fit did not produce a usable line
};

/// Stable text: "ok", "needle_not_found", "tip_hidden", "too_many_lost_bscans", "segmentation_failed",
/// "fit_failed".
const char* PoseCodeName(PoseCode code);

/// Options of NeedlePoseEstimator. Aggregate with defaults; Validate() throws std::invalid_argument
/// naming the field and the accepted range.
struct NeedlePoseOptions {
  double top_fraction = 0.01;  ///< projection pixels fitted: top fraction; (0, 1]
  /// Needle pixel threshold (both networks). Accepted: (0, 1].
  float min_probability = 0.5f;
  int min_projection_pixels = 10;  ///< fewer needle pixels in the projection: not found; >= 2
  int min_bscan_pixels = 10;       ///< fewer needle pixels in the virtual B-scan: not found; >= 2
  HuberLineFitOptions projection_fit{.huber_threshold_um = 20.0, .inlier_threshold_um = 60.0};
  HuberLineFitOptions bscan_fit{.huber_threshold_um = 10.0, .inlier_threshold_um = 40.0};
  /// Virtual B-scan column pitch, um; 0 = the volume's spacing_x_um. Accepted: 0 or finite > 0.
  double column_pitch_um = 0.0;
  /// A needle end closer than this to the XY border of the volume counts as cut by the edge, um. >= 0.
  double edge_margin_um = 30.0;
  /// A tip closer than this to the bottom of the volume counts as hidden, um. >= 0.
  double bottom_margin_um = 20.0;
  /// More than this fraction of all B-scans lost: kTooManyLostBScans. [0, 1].
  double max_lost_fraction = 0.5;
  /// Largest span between the present B-scans interpolated at the tip, in B-scan spacings; beyond it
  /// kTooManyLostBScans. The default 2.5 accepts one lost B-scan beside the tip and rejects two or
  /// more consecutive ones. Accepted: finite, >= 1.
  double max_tip_bscan_span = 2.5;
  /// Needle pixels of the virtual B-scan count as agreeing with the projection when they lie within this
  /// distance of the needle's extent along the projected line, um; the connected component with the
  /// most probability inside that extent (less what lies outside it) is the needle. Finite, >= 0.
  double extent_margin_um = 100.0;
  /// Needle pixels within this orthogonal distance of the B-scan axis take part in the tip end (the
  /// bevel's sharp point lies about one needle radius below the axis), um. Finite, > 0.
  double tip_band_um = 80.0;
  /// Refine the network's tip along the needle's top-surface reflection at full resolution
  /// (bscan_needle_tip.h).
  bool refine_tip_along_ridge = true;
  /// ILM / RPE found within this distance (um, optical) of the needle's axis, behind the tip and up to
  /// 30 um beyond it, are the needle's own reflection misread as a layer, not tissue: they are dropped
  /// from the pose's layer profile (the planner would otherwise see tissue at the needle). >= 0.
  double needle_layer_exclusion_um = 90.0;
  RidgeTipOptions ridge{};
  /// Measure the tip in 3-D from the raw intensities around the networks' tip (needle_tip_fit.h, stage
  /// 5b). When it fails for a reason other than the border, the networks' tip is kept with the fallback
  /// covariance below.
  bool fit_tip_in_volume = true;
  NeedleTipFitOptions tip_fit{};
  /// When the B-scan network finds the ILM in at least gate_tissue_fraction of the virtual B-scan's
  /// columns (tissue in the slice), the 3-D fit's footprint stays where the projection network's needle
  /// probability reaches gate_probability, dilated by gate_margin_um (at least one A-scan / B-scan pitch).
  /// Without tissue (a needle in air) the intensities alone decide. gate_probability 0 = never gated.
  /// [0, 1), [0, 1] and finite >= 0.
  double gate_probability = 0.2;
  double gate_tissue_fraction = 0.2;
  double gate_margin_um = 10.0;
  /// With tissue in the slice, the 3-D fit also requires the needle's shadow (NeedleTipFitOptions::
  /// require_shadow); a glass pipette, which casts little, then keeps the networks' tip.
  bool shadow_in_tissue = true;
  /// When the 3-D fit's footprint runs at more than this angle to the prior's direction in XY, the fit
  /// is repeated along the footprint's direction (the tip search only; theta_z stays the projection's).
  /// (0, pi/2].
  double refit_angle_rad = 0.035;
  /// theta_y from the 3-D fit's shaft surface behind the bevel (NeedleTipFit::elevation_slope) instead of
  /// the virtual B-scan's line fit of the needle's band (which includes the bevel and tilts the tip
  /// down), when the fit measured it with a standard deviation of at most max_elevation_sigma_rad.
  /// (0, pi/2].
  /// elevation_model_sigma_rad is added in quadrature to the fit's own standard deviation: what the
  /// shaft's surface does not show (on the simulator the fit claims ~0.03 deg, the median error is
  /// 0.22 deg); finite, >= 0.
  bool elevation_from_shaft = true;
  double max_elevation_sigma_rad = 0.02;
  double elevation_model_sigma_rad = 0.005;
  /// Standard deviation of each axis of the networks' tip when the 3-D fit did not measure it, added to the
  /// network pixel's quantisation, um. Finite, > 0.
  double network_tip_sigma_um = 40.0;
  /// Standard deviation per axis added to the tip's covariance when the tip lies more than
  /// inserted_depth_um below the ILM above it (inside the retina the bevel's reflection merges with the
  /// layers: the simulator's inserted tips err by a median 35.6 um, about 23 um per axis, where the fit's
  /// own covariance says ~10), um; finite, >= 0.
  double inserted_tip_sigma_um = 25.0;
  double inserted_depth_um = 20.0;  ///< finite, >= 0
  RefractionOptions refraction{};
  LayerBoundaryOptions layers{};
  int threads = 2;  ///< for the projection; 1..64
  void Validate() const;
};

/// Milliseconds per stage of the last Estimate().
struct PoseTiming {
  double projection_ms = 0.0;
  double projection_network_ms = 0.0;
  double projection_fit_ms = 0.0;
  double virtual_bscan_ms = 0.0;
  double bscan_network_ms = 0.0;
  double bscan_fit_ms = 0.0;
  double total_ms = 0.0;
  /// The stages by name, as the JSON of `ioct-host estimate` (timing_ms) and `ioct-demo`
  /// (timing_ms.pose_stages) write them, the total last.
  std::array<std::pair<const char*, double>, 7> Named() const {
    return {{{"projection", projection_ms},
             {"projection_network", projection_network_ms},
             {"projection_fit", projection_fit_ms},
             {"virtual_bscan", virtual_bscan_ms},
             {"bscan_network", bscan_network_ms},
             {"bscan_fit", bscan_fit_ms},
             {"total", total_ms}}};
  }
};

/// What each stage did (STYLE.md: results with a summary).
struct PoseSummary {
  bool projection_ok = false;       ///< a line was fitted in the projection
  bool bscan_ok = false;            ///< a line was fitted in the virtual B-scan
  int projection_points = 0;        ///< top-fraction pixels fitted
  int bscan_points = 0;             ///< needle pixels fitted in the virtual B-scan
  int layer_samples_on_needle = 0;  ///< ILM / RPE samples dropped as the needle's reflection
  LineFitSummary projection_fit;
  LineFitSummary bscan_fit;
  int lost_bscans = 0;
  double tip_bscan_span_um = 0.0;  ///< span between the present B-scans used at the tip column
  /// How the tip end was told from the shaft end: "edge" (the other end touches the volume edge in the
  /// projection) or "depth" (neither does: the deeper end is the tip).
  std::string orientation = "edge";
  /// Needle components in the virtual B-scan (network resolution) and the score of the one chosen: its
  /// probability inside the projection's extent less that outside, times its contrast against the
  /// volume's mean A-scan at the same depths.
  int bscan_components = 0;
  double bscan_component_mass = 0.0;
  /// The tip refinement along the top-surface ridge (bscan_needle_tip.h): whether it moved the tip, by
  /// how much along the line (um, positive = towards the tip) and how many columns it followed.
  bool tip_refined = false;
  double tip_refinement_um = 0.0;
  int tip_ridge_columns = 0;
  int virtual_bscan_columns = 0;
  /// The 3-D tip fit (needle_tip_fit.h): its code ("ok", "no_shaft", ..., or "off"), how far it moved the
  /// tip along the axis from the networks' tip (um, positive = forward), the A-scans of the needle's
  /// footprint, and the depths suppressed as fixed-pattern reflections.
  std::string tip_fit = "off";
  bool tissue_in_slice = false;   ///< the B-scan network found the ILM in the slice (the fit was gated)
  bool tip_inserted = false;  ///< the tip lies below the ILM above it: inserted_tip_sigma_um was added
  bool tip_fit_refitted = false;  ///< fitted a second time along the footprint's own direction
  /// theta_y came from the shaft's top surface (elevation_from_shaft), not the B-scan's line fit.
  bool theta_y_from_shaft = false;
  double tip_fit_moved_um = 0.0;
  int tip_fit_footprint_ascans = 0;
  int tip_fit_suppressed_rows = 0;
  /// NeedleTipFit::surface_step_x_um, _y_um, surface_incoherence.
  double tip_fit_surface_step_x_um = 0.0, tip_fit_surface_step_y_um = 0.0, tip_fit_surface_incoherence = 0.0;
};

/// The estimate: a pose when code == kOk, otherwise the code and a message (stage fields as far as
/// they got).
struct NeedlePose {
  PoseCode code = PoseCode::kNeedleNotFound;
  std::string message;
  double theta_z_rad = 0.0;
  double theta_y_rad = 0.0;
  Eigen::Vector3d direction_V = Eigen::Vector3d::UnitY();  ///< d_V, unit
  Eigen::Matrix3d R_VN = Eigen::Matrix3d::Identity();
  Eigen::Vector3d p_VN_um = Eigen::Vector3d::Zero();            ///< tip, optical depth
  Eigen::Vector3d p_VN_geometric_um = Eigen::Vector3d::Zero();  ///< tip, geometric depth
  VoxelIndex tip_voxel;                                         ///< T_IV(p_VN_um)
  /// Covariance of p_VN_um in V, um^2 (3 x 3, symmetric): from the 3-D tip fit when it measured the tip,
  /// otherwise the networks' pixel quantisation plus network_tip_sigma_um.
  Eigen::Matrix3d tip_covariance_um2 = Eigen::Matrix3d::Identity();
  /// Standard deviations of theta_z and theta_y from their line fits' residuals and lengths, rad.
  double theta_z_sigma_rad = 0.0;
  double theta_y_sigma_rad = 0.0;
  bool ilm_found_at_tip = false;
  double ilm_depth_at_tip_um = 0.0;  ///< optical z of the ILM above the tip when found
  /// ILM / RPE (inner edge) optical depths along the virtual B-scan's columns (planner's layer map).
  LayerProfile layers;
  PoseSummary summary;
  PoseTiming timing;
  bool ok() const { return code == PoseCode::kOk; }
};

/// R_VN for the angles above (see the file comment).
Eigen::Matrix3d RotationVNFromAngles(double theta_z_rad, double theta_y_rad);
/// d_V for the angles above.
Eigen::Vector3d NeedleAxisFromAngles(double theta_z_rad, double theta_y_rad);

/// Runs the pipeline on volumes. Owns the two networks and every buffer: after the first volume of a
/// geometry, Estimate() allocates nothing itself (the networks may, see their engines). Not
/// thread-safe: one estimator per thread.
class NeedlePoseEstimator {
 public:
  /// `projection_network`: classes {background, needle}; `bscan_network`: {background, needle, ILM,
  /// RPE}. Throws std::invalid_argument for null networks, too few classes or invalid options.
  NeedlePoseEstimator(std::unique_ptr<Segmenter> projection_network, std::unique_ptr<Segmenter> bscan_network,
                      const NeedlePoseOptions& options = {});

  /// Estimates the pose in `volume` into `pose` (reused). `projection`: the volume's axial projection
  /// when the caller has it already (e.g. from BScanAssembler, same geometry); null to compute it here.
  /// Never throws.
  void Estimate(const Volume& volume, const AxialProjection* projection, NeedlePose* pose);

  /// Buffers of the last Estimate(), for the console and debugging.
  const AxialProjection& projection() const { return projection_; }
  const cv::Mat& projection_input() const { return projection_input_; }
  const SegmentationOutput& projection_output() const { return projection_output_; }
  const VirtualBScan& virtual_bscan() const { return virtual_bscan_; }
  const SegmentationOutput& bscan_output() const { return bscan_output_; }
  const NeedlePoseOptions& options() const { return options_; }
  /// The 3-D tip fit's maps of the last Estimate() (needle_tip_fit.h), valid when summary.tip_fit ran.
  const NeedleTipFitScratch& tip_fit_maps() const { return tip_fit_scratch_; }

 private:
  bool FitProjection(const Volume& volume, const AxialProjection& projection, NeedlePose* pose);
  bool FitVirtualBScan(const Volume& volume, NeedlePose* pose);
  bool MeasureTipInVolume(const Volume& volume, NeedlePose* pose, Eigen::Vector2d* tip_xy,
                          Eigen::Vector2d* tip_sz);

  std::unique_ptr<Segmenter> projection_network_;
  std::unique_ptr<Segmenter> bscan_network_;
  NeedlePoseOptions options_;
  AxialProjection projection_;
  cv::Mat projection_input_;
  SegmentationOutput projection_output_;
  VirtualBScan virtual_bscan_;
  cv::Mat bscan_input_;
  SegmentationOutput bscan_output_;
  LayerBoundaries boundaries_;
  std::vector<float> scratch_;
  std::vector<ProbablePixel> pixels_;
  std::vector<Eigen::Vector2d> points_;
  std::vector<double> weights_;
  std::vector<int> labels_;
  std::vector<int> stack_;
  std::vector<double> component_mass_;
  std::vector<double> component_contrast_;  // per component: sum p (sample - mean A-scan), sum p sample
  std::vector<double> mean_ascan_;
  std::vector<int> pixel_labels_;
  std::vector<float> ridge_scratch_;
  NeedleTipFitScratch tip_fit_scratch_;
  NeedleFootprintGate gate_;
  // Between the stages: the XY line (oriented towards the tip when known) and the needle's extent
  // along it in the projection (ends in V, um).
  Line2 line_xy_;
  Eigen::Vector2d extent_low_xy_ = Eigen::Vector2d::Zero();
  Eigen::Vector2d extent_high_xy_ = Eigen::Vector2d::Zero();
  bool orientation_known_ = true;
};

}  // namespace ioct::host
