#pragma once
/// @file Calibration mode of the robot-to-volume registration: the robot moves the needle through a few
/// known displacements, the tip is estimated in each volume, and a least-squares fit gives the rotation,
/// the per-axis scale of the volume axes and the translation:
///   p_V = S R_VR p_R + p_VR,  S = diag(s_x, s_y, s_z)
/// (S absorbs spacing errors and the refractive index along z). Initialised by Kabsch/Umeyama on the
/// centred points, refined by Levenberg-Marquardt on the 9 parameters (rotation vector increment,
/// scales, translation). Residuals are reported per sample.
/// When the robot also rotates its end effector E between samples (e.g. a hexapod), the tip is
/// p_RN = p_RE + R_RE p_EN with an unknown tip offset p_EN: `fit_tip_offset` estimates it as well
/// (3 more parameters, initialised at 0), so the samples then carry p_RE and R_RE.
/// An OCT's depth drifts slowly with time (the reference and sample arms' path lengths change with
/// temperature; over the 21 hours of the Laves needle recordings the depth residual follows the
/// acquisition time and steps once, docs/vision.md): with `depth_drift_knot_s` > 0 the depth gets a
/// drift term, piecewise linear in the sample's acquisition time with knots every depth_drift_knot_s from
/// the earliest sample, 0 at the first knot (the translation carries the constant), one more parameter
/// per further knot:  p_V.z += drift(t).
///
/// Frames and units: R = robot base (commanded tip positions), um; V = volume frame (estimated tips),
/// um, in whichever depth convention the caller uses (optical V, or geometric G after refraction.h).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <span>
#include <string>
#include <vector>

namespace ioct::host {

/// One calibration sample: the same tip seen by the robot and in the volume.
struct CalibrationSample {
  /// Tip in R from the robot's kinematics, um; with fit_tip_offset: the end-effector origin p_RE.
  Eigen::Vector3d p_RN = Eigen::Vector3d::Zero();
  Eigen::Vector3d p_VN = Eigen::Vector3d::Zero();      ///< tip estimated in the volume, um
  Eigen::Matrix3d R_RE = Eigen::Matrix3d::Identity();  ///< end-effector orientation (fit_tip_offset only)
  double time_s = 0.0;  ///< acquisition time of the volume, any origin, s (depth drift only)
};

/// Options of the fit. Aggregate; Validate() is called by the fit.
struct CalibrationOptions {
  bool fit_scale = true;        ///< false: rigid fit (S = I)
  bool fit_tip_offset = false;  ///< also fit p_EN (samples with end-effector rotations); needs >= 5
  /// Spacing of the depth drift's knots, s; 0: no drift term. 0 or finite > 0. Every knot needs samples
  /// between its neighbours (kDegenerate names the empty stretch otherwise).
  double depth_drift_knot_s = 0.0;
  int max_iterations = 50;        ///< Levenberg-Marquardt iterations, in [1, 1000]
  double step_tolerance = 1e-10;  ///< stop when the parameter step norm falls below this, in (0, 1e-2]
  /// Throws std::invalid_argument naming the field and the accepted range.
  void Validate() const;
};

/// Why the fit stopped.
enum class CalibrationStop { kConverged, kMaxIterations, kTooFewSamples, kDegenerate, kNonFinite };

/// Stable text for a CalibrationStop, e.g. "degenerate".
const char* CalibrationStopName(CalibrationStop stop);

/// Result of the fit with its summary. ok() only when converged (or ran out of iterations with a
/// finite residual); otherwise the transform is identity and `message` says why.
struct [[nodiscard]] CalibrationResult {
  CalibrationStop stop = CalibrationStop::kTooFewSamples;
  std::string message;
  int iterations = 0;
  Eigen::Matrix3d R_VR = Eigen::Matrix3d::Identity();  ///< rotation of R in V
  Eigen::Vector3d scale = Eigen::Vector3d::Ones();     ///< S along the V axes (dimensionless)
  Eigen::Vector3d p_VR = Eigen::Vector3d::Zero();      ///< translation: robot origin in V, um
  Eigen::Vector3d p_EN = Eigen::Vector3d::Zero();      ///< tip in the end effector (fit_tip_offset), um
  /// The depth drift (depth_drift_knot_s > 0): its value at each knot, um (the first 0), the first
  /// knot's time and the knots' spacing, s. Empty without a drift term.
  std::vector<double> depth_drift_um;
  double depth_drift_start_s = 0.0;
  double depth_drift_knot_s = 0.0;
  std::vector<double> residuals_um;  ///< |Map(sample) - p_V| per sample
  double rms_residual_um = 0.0;
  double max_residual_um = 0.0;

  bool ok() const { return stop == CalibrationStop::kConverged || stop == CalibrationStop::kMaxIterations; }
  /// Where the fit puts a sample's tip in V: T_VR (p_RN + R_RE p_EN) plus the depth drift at its time_s
  /// (held at the end values outside the fitted time range).
  Eigen::Vector3d Map(const CalibrationSample& sample) const;
  /// The depth drift at time_s, um; 0 without a drift term.
  double DepthDriftUm(double time_s) const;
  /// T_VR: p_V = T_VR * p_R (non-rigid when scale != 1), without the depth drift.
  Eigen::Affine3d T_VR() const;
  /// T_RV, the inverse map.
  Eigen::Affine3d T_RV() const;
  /// One-line summary for logs: stop reason, iterations, RMS and max residual, scales.
  std::string Summary() const;
};

/// Fits T_VR (and p_EN, and the depth drift) to `samples`. Needs >= 4 samples whose robot positions span
/// 3-D for a scaled fit, >= 3 not collinear for a rigid one, 2 more with fit_tip_offset, 1 more per drift
/// knot after the first, with finite times and samples around every knot (kTooFewSamples / kDegenerate /
/// kNonFinite otherwise). Throws only on invalid options.
CalibrationResult FitRobotToVolume(std::span<const CalibrationSample> samples,
                                   const CalibrationOptions& options = {});

}  // namespace ioct::host
