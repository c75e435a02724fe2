#include "ioct/host/correction_decision.h"

#include "option_range.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace ioct::host {

namespace {

/// d' S^-1 d, infinite when S is not symmetric positive definite or a value is not finite.
double Chi2(const Eigen::Vector3d& d, const Eigen::Matrix3d& covariance) {
  if (!d.allFinite() || !covariance.allFinite() || !covariance.isApprox(covariance.transpose()))
    return std::numeric_limits<double>::infinity();
  const Eigen::LLT<Eigen::Matrix3d> llt(covariance);
  if (llt.info() != Eigen::Success) return std::numeric_limits<double>::infinity();
  return d.dot(llt.solve(d));
}

/// One decimal, as the messages show every figure.
std::string Num(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.1f", value);
  return text;
}

}  // namespace

void CorrectionOptions::Validate() const {
  auto check = [](const char* name, double value, double low, double high, bool low_open) {
    options_internal::CheckOptionRange("CorrectionOptions::Validate", name, value, low, high, low_open);
  };
  check("threshold_um", threshold_um, 0.0, 1000.0, false);
  check("significance_chi2", significance_chi2, 0.0, 1000.0, false);
  check("consistency_chi2", consistency_chi2, 0.0, 1e6, true);
  check("inserted_significance_chi2", inserted_significance_chi2, 0.0, 1000.0, false);
}

const char* CorrectionVerdictName(CorrectionVerdict verdict) {
  switch (verdict) {
    case CorrectionVerdict::kWithinTolerance:
      return "within-tolerance";
    case CorrectionVerdict::kNotSignificant:
      return "not-significant";
    case CorrectionVerdict::kInconsistent:
      return "inconsistent";
    case CorrectionVerdict::kCorrect:
      return "correct";
  }
  return "unknown";
}

double InnovationChi2(const Eigen::Vector3d& a, const Eigen::Matrix3d& covariance_a, const Eigen::Vector3d& b,
                      const Eigen::Matrix3d& covariance_b) {
  return Chi2(a - b, covariance_a + covariance_b);
}

CorrectionDecision DecideCorrection(const Eigen::Vector3d& p_N, const Eigen::Matrix3d& tip_covariance_um2,
                                    const Eigen::Vector3d& p_T, double consistency_chi2,
                                    const CorrectionOptions& options,
                                    const VerificationMeasurement* measurement) {
  options.Validate();
  CorrectionDecision decision;
  const Eigen::Vector3d offset = p_T - p_N;
  if (measurement != nullptr)
    decision.measurement_significance_chi2 = Chi2(p_T - measurement->p_N, measurement->covariance_um2);
  const bool inserted_test =
      measurement != nullptr && measurement->inside_retina && options.inserted_significance_chi2 > 0.0;
  decision.estimated_error_um = offset.allFinite() ? offset.norm() : std::numeric_limits<double>::infinity();
  decision.significance_chi2 = Chi2(offset, tip_covariance_um2);
  decision.consistency_chi2 = std::isnan(consistency_chi2) ? std::numeric_limits<double>::infinity()
                                                           : std::max(consistency_chi2, 0.0);
  if (!(consistency_chi2 < 0.0) && !(decision.consistency_chi2 <= options.consistency_chi2)) {
    decision.verdict = CorrectionVerdict::kInconsistent;
    decision.message = "the verification's tip and the one the robot's motion predicts disagree (chi2 " +
                       Num(decision.consistency_chi2) + " > " + Num(options.consistency_chi2) +
                       "): where the tip is is not known, no corrective step (estimated error " +
                       Num(decision.estimated_error_um) + " um)";
  } else if (decision.estimated_error_um <= options.threshold_um) {
    decision.verdict = CorrectionVerdict::kWithinTolerance;
    decision.message =
        "estimated error " + Num(decision.estimated_error_um) + " um <= " + Num(options.threshold_um) + " um";
  } else if (options.significance_chi2 > 0.0 && decision.significance_chi2 <= options.significance_chi2) {
    decision.verdict = CorrectionVerdict::kNotSignificant;
    decision.message = "estimated error " + Num(decision.estimated_error_um) + " um > " +
                       Num(options.threshold_um) + " um but within the verification's uncertainty (chi2 " +
                       Num(decision.significance_chi2) + " <= " + Num(options.significance_chi2) +
                       "): no corrective step";
  } else if (inserted_test && decision.measurement_significance_chi2 <= options.inserted_significance_chi2) {
    decision.verdict = CorrectionVerdict::kNotSignificant;
    decision.message = "estimated error " + Num(decision.estimated_error_um) + " um > " +
                       Num(options.threshold_um) +
                       " um, but the tip is inside the retina and the verification alone does not show the "
                       "offset (chi2 " +
                       Num(decision.measurement_significance_chi2) + " <= " +
                       Num(options.inserted_significance_chi2) + "): no corrective step";
  } else {
    decision.verdict = CorrectionVerdict::kCorrect;
    decision.message = "estimated error " + Num(decision.estimated_error_um) + " um > " +
                       Num(options.threshold_um) + " um" +
                       (options.significance_chi2 > 0.0 ? ", chi2 " + Num(decision.significance_chi2) + " > " +
                                                              Num(options.significance_chi2)
                                                        : std::string()) +
                       ": corrective step";
  }
  return decision;
}

}  // namespace ioct::host
