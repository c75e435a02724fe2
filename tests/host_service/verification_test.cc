#include "ioct/host/service/verification.h"

#include <doctest/doctest.h>

#include <cmath>

namespace ioct::host::service {
namespace {

// Air (n = 1): optical = geometric, so V and G coincide.
struct Air {
  ioct::host::LayerMap layers;
  ioct::host::RefractionCorrection correction{layers, {1.0, 1.0}};
};

ioct::host::NeedlePose PoseAt(const Eigen::Vector3d& p_V, double sigma_um) {
  ioct::host::NeedlePose pose;
  pose.code = ioct::host::PoseCode::kOk;
  pose.p_VN_um = p_V;
  pose.tip_covariance_um2 = sigma_um * sigma_um * Eigen::Matrix3d::Identity();
  return pose;
}

// The stop's registration: R = G shifted by (1000, 0, 0) um.
CarriedEstimate CarriedAt(double sigma_um) {
  CarriedEstimate carried;
  carried.T_RG = Eigen::Translation3d(1000.0, 0.0, 0.0) * Eigen::Affine3d::Identity();
  carried.covariance_um2 = sigma_um * sigma_um * Eigen::Matrix3d::Identity();
  return carried;
}

TEST_CASE("VerifyTip without a carried estimate decides on the verification's own tip") {
  Air air;
  NavigationOptions options;
  const Verification verification =
      VerifyTip(PoseAt({100.0, 200.0, 300.0}, 4.0), air.correction, std::nullopt, {0.0, 0.0, 0.0},
                {100.0, 200.0, 303.0}, options);
  CHECK(verification.consistency_chi2 < 0.0);
  CHECK((verification.tip_G_um - Eigen::Vector3d(100.0, 200.0, 300.0)).norm() < 1e-9);
  CHECK(verification.tip_sigma_um == doctest::Approx(4.0));
  CHECK(verification.decision.estimated_error_um == doctest::Approx(3.0));
  CHECK(verification.decision.verdict == ioct::host::CorrectionVerdict::kWithinTolerance);
}

TEST_CASE("VerifyTip fuses the carried estimate by covariance when the two agree") {
  Air air;
  NavigationOptions options;
  options.robot_motion_sigma_um = 0.0;
  // Verification at z = 300 (sigma 4 um), carried at z = 306 (the robot's tip (1100, 200, 306) in R,
  // sigma 4 um): equal weights, the fused tip halfway, its variance halved.
  const Verification verification =
      VerifyTip(PoseAt({100.0, 200.0, 300.0}, 4.0), air.correction, CarriedAt(4.0), {1100.0, 200.0, 306.0},
                {100.0, 200.0, 303.0}, options);
  CHECK(verification.consistency_chi2 == doctest::Approx(36.0 / 32.0));
  CHECK((verification.tip_G_um - Eigen::Vector3d(100.0, 200.0, 303.0)).norm() < 1e-6);
  CHECK(verification.tip_sigma_um == doctest::Approx(std::sqrt(8.0)));
  CHECK((verification.measurement.p_N - Eigen::Vector3d(100.0, 200.0, 300.0)).norm() < 1e-9);  // unfused
  CHECK(verification.decision.estimated_error_um == doctest::Approx(0.0).epsilon(1e-6));
}

TEST_CASE("VerifyTip does not fuse an estimate that disagrees, and the decision says so") {
  Air air;
  NavigationOptions options;
  const Verification verification =
      VerifyTip(PoseAt({100.0, 200.0, 300.0}, 3.0), air.correction, CarriedAt(3.0), {1100.0, 200.0, 380.0},
                {100.0, 200.0, 340.0}, options);
  CHECK(verification.consistency_chi2 > options.correction.consistency_chi2);
  CHECK((verification.tip_G_um - Eigen::Vector3d(100.0, 200.0, 300.0)).norm() < 1e-9);
  CHECK(verification.decision.verdict == ioct::host::CorrectionVerdict::kInconsistent);
  SUBCASE("without odometry the carried estimate is not used") {
    options.fuse_odometry = false;
    const Verification alone =
        VerifyTip(PoseAt({100.0, 200.0, 300.0}, 3.0), air.correction, CarriedAt(3.0), {1100.0, 200.0, 380.0},
                  {100.0, 200.0, 340.0}, options);
    CHECK(alone.consistency_chi2 < 0.0);
    CHECK(alone.decision.verdict != ioct::host::CorrectionVerdict::kInconsistent);
  }
}

}  // namespace
}  // namespace ioct::host::service
