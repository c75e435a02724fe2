#pragma once
/// @file Whether to take a corrective step after an execution (DESIGN.md step 10, verify -> correct).
/// The verification measures the tip once more; a step towards the target is taken when the estimated
/// offset is above the tolerance, and only when that measurement agrees with where the robot's measured
/// motion says the tip is (the last stop's estimate carried forward). When they disagree one of them is
/// wrong, and a step would move the needle inside the retina by the size of the mistake: a CI run went
/// from 2.7 um off the target to 112 um after a "correction" on a verification misdetection, because the
/// covariance-weighted fusion of two inconsistent estimates is no better than either.
///
/// An optional significance test (off by default) also refuses offsets inside the tip's own uncertainty.
/// Measured twice on the demo (docs/results.md, issue 12 and this file's change): it stopped harmful
/// steps in tissue but also the useful ones in air (air 12.7 -> 14.2 um mean), because the demo's
/// verification is already the fusion with the carried estimate, whose step is weighted by the gain.
/// A caller that corrects from a single unfused measurement may want it (e.g. 7.815, chi-square 95 %).
///
/// Inside the retina the rule is stricter (`inserted_significance_chi2`, on by default): the step must
/// also be significant against the verification's own, unfused measurement. The inserted tip's estimate
/// carries a bias the fusion cannot remove (docs/results.md: on seed 1 every tissue step but one moved the
/// needle deeper, 12.3 -> 16.8 um mean, because the verification placed the inserted tip ~10-20 um too
/// shallow), and a step there moves the needle through tissue towards the RPE.
///
/// Frames and units: any one frame for all points (the demo uses geometric G), um and um^2; the
/// covariances are 1-sigma (NeedleObservation::tip_covariance_um2).

#include <Eigen/Core>
#include <string>

namespace ioct::host {

/// Aggregate with defaults; Validate() throws std::invalid_argument naming the field and the range.
struct CorrectionOptions {
  double threshold_um = 5.0;  ///< estimated tip-to-target distance at or below this: within tolerance, [0, 1000]
  /// The offset is real when d' S^-1 d (d = tip - target, S = the tip's covariance) exceeds this (the
  /// chi-square 95 % quantile for 3 degrees of freedom is 7.815). [0, 1000]; 0 (default) = no test.
  double significance_chi2 = 0.0;
  /// The verification and the carried estimate (the last stop's tip moved by the robot's measured motion)
  /// disagree when their innovation's e' (A + B)^-1 e exceeds this; the default is the chi-square 99.9 %
  /// quantile for 3 degrees of freedom. (0, 1e6].
  double consistency_chi2 = 16.27;
  /// When the verified tip lies inside the retina (VerificationMeasurement::inside_retina), the offset
  /// from the verification's own measurement, d' M^-1 d with M its unfused covariance, must exceed this
  /// (chi-square 95 %). [0, 1000]; 0 = no such test.
  double inserted_significance_chi2 = 7.815;
  void Validate() const;
};

/// The verification's own measurement of the tip, before any fusion with a carried estimate.
struct VerificationMeasurement {
  Eigen::Vector3d p_N = Eigen::Vector3d::Zero();
  Eigen::Matrix3d covariance_um2 = Eigen::Matrix3d::Identity();  ///< 1-sigma, um^2
  bool inside_retina = false;  ///< below the ILM (NeedlePose::summary.tip_inserted)
};

/// What the verification decided.
enum class CorrectionVerdict {
  kWithinTolerance,  ///< estimated error <= threshold
  kNotSignificant,   ///< above the threshold but within the verification's uncertainty: no step
  kInconsistent,     ///< the verification and the robot's motion disagree: no step, the surgeon decides
  kCorrect,          ///< take one corrective step
};

/// Stable text of a CorrectionVerdict, e.g. "not-significant".
const char* CorrectionVerdictName(CorrectionVerdict verdict);

/// The decision with the figures it rests on.
struct CorrectionDecision {
  CorrectionVerdict verdict = CorrectionVerdict::kWithinTolerance;
  double estimated_error_um = 0.0;  ///< |tip - target|
  double significance_chi2 = 0.0;   ///< d' S^-1 d; infinite when S is not positive definite
  double consistency_chi2 = 0.0;    ///< e' (A + B)^-1 e; 0 without a carried estimate
  /// d' M^-1 d against the verification's own measurement; -1 when not computed (no measurement given)
  double measurement_significance_chi2 = -1.0;
  std::string message;              ///< one line with the figures and the limits they were compared with
  bool step() const { return verdict == CorrectionVerdict::kCorrect; }
};

/// e' (A + B)^-1 e for e = a - b: how far apart two estimates of one point are in units of their joint
/// uncertainty (chi-square with 3 degrees of freedom when both are right). Infinite when A + B is not
/// symmetric positive definite or a value is not finite. Pure function.
double InnovationChi2(const Eigen::Vector3d& a, const Eigen::Matrix3d& covariance_a, const Eigen::Vector3d& b,
                      const Eigen::Matrix3d& covariance_b);

/// Decides on the tip `p_N` with covariance `tip_covariance_um2` (the verification's, or its fusion with
/// the carried estimate) and the target `p_T`. `consistency_chi2` is InnovationChi2 of the verification
/// and the carried estimate, or a negative value when there is none (no test). Order: consistency first
/// (when the two disagree, where the tip is is not known, also not whether it is at the target), then
/// tolerance, then significance, then (with `measurement` inside the retina) the measurement's own
/// significance. Throws std::invalid_argument only for invalid `options`. Pure function.
CorrectionDecision DecideCorrection(const Eigen::Vector3d& p_N, const Eigen::Matrix3d& tip_covariance_um2,
                                    const Eigen::Vector3d& p_T, double consistency_chi2,
                                    const CorrectionOptions& options,
                                    const VerificationMeasurement* measurement = nullptr);

}  // namespace ioct::host
