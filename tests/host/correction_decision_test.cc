#include "ioct/host/correction_decision.h"

#include <doctest/doctest.h>

#include <limits>
#include <stdexcept>

namespace {

using ioct::host::CorrectionOptions;
using ioct::host::CorrectionVerdict;
using ioct::host::DecideCorrection;

Eigen::Matrix3d Isotropic(double sigma_um) { return sigma_um * sigma_um * Eigen::Matrix3d::Identity(); }

CorrectionOptions WithSignificanceTest() {
  CorrectionOptions options;
  options.significance_chi2 = 7.815;  // chi-square 95 %, 3 degrees of freedom
  return options;
}

}  // namespace

TEST_CASE("A tip within the threshold of the target needs no corrective step") {
  const auto decision = DecideCorrection({0, 0, 4}, Isotropic(1.0), {0, 0, 0}, -1.0, CorrectionOptions{});
  CHECK(decision.verdict == CorrectionVerdict::kWithinTolerance);
  CHECK(decision.estimated_error_um == doctest::Approx(4.0));
  CHECK_FALSE(decision.step());
  CHECK(decision.message.find("4.0 um <= 5.0 um") != std::string::npos);
}

TEST_CASE("With the significance test, an offset inside the tip's uncertainty takes no step") {
  // 15 um offset, 14 um sigma per axis: chi2 = (15/14)^2 = 1.15 < 7.8.
  CHECK(DecideCorrection({15, 0, 0}, Isotropic(14.0), {0, 0, 0}, -1.0, CorrectionOptions{}).step());
  const auto decision = DecideCorrection({15, 0, 0}, Isotropic(14.0), {0, 0, 0}, -1.0, WithSignificanceTest());
  CHECK(decision.verdict == CorrectionVerdict::kNotSignificant);
  CHECK(decision.significance_chi2 == doctest::Approx(225.0 / 196.0));
  CHECK_FALSE(decision.step());
  CHECK(decision.message.find("uncertainty") != std::string::npos);
}

TEST_CASE("A significant offset takes a step, and the test follows the covariance's shape") {
  // 15 um along x: significant with 3 um sigma along x, not with 14 um sigma along x and 3 um elsewhere.
  Eigen::Matrix3d elongated = Isotropic(3.0);
  elongated(0, 0) = 14.0 * 14.0;
  CHECK(DecideCorrection({15, 0, 0}, Isotropic(3.0), {0, 0, 0}, -1.0, WithSignificanceTest()).step());
  CHECK(DecideCorrection({15, 0, 0}, elongated, {0, 0, 0}, -1.0, WithSignificanceTest()).verdict ==
        CorrectionVerdict::kNotSignificant);
  CHECK(DecideCorrection({0, 15, 0}, elongated, {0, 0, 0}, -1.0, WithSignificanceTest()).step());
  CHECK(DecideCorrection({15, 0, 0}, elongated, {0, 0, 0}, -1.0, CorrectionOptions{}).step());
}

TEST_CASE("A verification that disagrees with the robot's motion takes no step, even one at the target") {
  const CorrectionOptions options;
  const auto far = DecideCorrection({110, 0, 0}, Isotropic(5.0), {0, 0, 0}, 40.0, options);
  CHECK(far.verdict == CorrectionVerdict::kInconsistent);
  CHECK_FALSE(far.step());
  CHECK(far.message.find("40.0 > 16.3") != std::string::npos);
  CHECK(DecideCorrection({1, 0, 0}, Isotropic(5.0), {0, 0, 0}, 40.0, options).verdict ==
        CorrectionVerdict::kInconsistent);
  CHECK(DecideCorrection({110, 0, 0}, Isotropic(5.0), {0, 0, 0}, 3.0, options).step());
  CHECK(DecideCorrection({110, 0, 0}, Isotropic(5.0), {0, 0, 0}, std::numeric_limits<double>::quiet_NaN(),
                         options)
            .verdict == CorrectionVerdict::kInconsistent);
}

TEST_CASE("A covariance that is not positive definite never makes an offset look insignificant") {
  const auto decision =
      DecideCorrection({15, 0, 0}, Eigen::Matrix3d::Zero(), {0, 0, 0}, -1.0, WithSignificanceTest());
  CHECK(decision.step());
  CHECK(decision.significance_chi2 == std::numeric_limits<double>::infinity());
}

TEST_CASE("Inside the retina a step needs an offset the verification's own measurement shows") {
  // The fused estimate (5 um sigma) says 15 um off; the unfused inserted measurement has 25 um per axis:
  // chi2 = (15/25)^2 = 0.36 -> no step inside the retina, a step outside it.
  using ioct::host::VerificationMeasurement;
  const VerificationMeasurement inserted{.p_N = {15, 0, 0}, .covariance_um2 = Isotropic(25.0), .inside_retina = true};
  const auto decision = DecideCorrection({15, 0, 0}, Isotropic(5.0), {0, 0, 0}, 1.0, CorrectionOptions{}, &inserted);
  CHECK(decision.verdict == CorrectionVerdict::kNotSignificant);
  CHECK(decision.measurement_significance_chi2 == doctest::Approx(0.36));
  CHECK(decision.message.find("inside the retina") != std::string::npos);
  VerificationMeasurement outside = inserted;
  outside.inside_retina = false;
  CHECK(DecideCorrection({15, 0, 0}, Isotropic(5.0), {0, 0, 0}, 1.0, CorrectionOptions{}, &outside).step());
  // 80 um off by the measurement alone: chi2 10.2 > 7.8, a step also inside the retina.
  const VerificationMeasurement far{.p_N = {80, 0, 0}, .covariance_um2 = Isotropic(25.0), .inside_retina = true};
  CHECK(DecideCorrection({60, 0, 0}, Isotropic(5.0), {0, 0, 0}, 1.0, CorrectionOptions{}, &far).step());
  // Turned off, the fused estimate alone decides.
  CorrectionOptions off;
  off.inserted_significance_chi2 = 0.0;
  CHECK(DecideCorrection({15, 0, 0}, Isotropic(5.0), {0, 0, 0}, 1.0, off, &inserted).step());
  // Without a measurement nothing changes.
  CHECK(DecideCorrection({15, 0, 0}, Isotropic(5.0), {0, 0, 0}, 1.0, CorrectionOptions{}).step());
}

TEST_CASE("InnovationChi2 is the squared distance in units of the joint covariance") {
  CHECK(ioct::host::InnovationChi2({3, 4, 0}, Isotropic(3.0), {0, 0, 0}, Isotropic(4.0)) ==
        doctest::Approx(1.0));
  CHECK(ioct::host::InnovationChi2({3, 0, 0}, -Isotropic(1.0), {0, 0, 0}, -Isotropic(1.0)) ==
        std::numeric_limits<double>::infinity());
}

TEST_CASE("CorrectionOptions::Validate names the field and the accepted range") {
  CorrectionOptions options;
  options.threshold_um = -1.0;
  CHECK_THROWS_WITH_AS(options.Validate(), doctest::Contains("threshold_um"), std::invalid_argument);
  options = {};
  options.consistency_chi2 = 0.0;
  CHECK_THROWS_WITH_AS(options.Validate(), doctest::Contains("consistency_chi2"), std::invalid_argument);
  options = {};
  options.inserted_significance_chi2 = -1.0;
  CHECK_THROWS_WITH_AS(options.Validate(), doctest::Contains("inserted_significance_chi2"), std::invalid_argument);
  options = {};
  options.significance_chi2 = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_AS(DecideCorrection({0, 0, 0}, Isotropic(1.0), {0, 0, 0}, -1.0, options), std::invalid_argument);
}
