#include "ioct/host/pose_fusion.h"

#include <doctest/doctest.h>

#include <vector>

namespace ioct::host {
namespace {

NeedlePose Estimate(const Eigen::Vector3d& tip, double theta_z_rad) {
  NeedlePose pose;
  pose.code = PoseCode::kOk;
  pose.p_VN_um = tip;
  pose.p_VN_geometric_um = tip;
  pose.theta_z_rad = theta_z_rad;
  return pose;
}

TEST_CASE("FuseRestingPoses takes the per-axis median tip and the rest of the nearest estimate") {
  // One volume's tip 40 um short along the needle (x here); the median ignores it.
  const std::vector<NeedlePose> estimates = {Estimate({1000.0, 500.0, 800.0}, 0.10),
                                             Estimate({960.0, 502.0, 801.0}, 0.20),
                                             Estimate({1004.0, 499.0, 803.0}, 0.30)};
  NeedlePose fused;
  REQUIRE(FuseRestingPoses(estimates, &fused) == 3);
  CHECK(fused.ok());
  CHECK(fused.p_VN_um.x() == doctest::Approx(1000.0));
  CHECK(fused.p_VN_um.y() == doctest::Approx(500.0));
  CHECK(fused.p_VN_um.z() == doctest::Approx(801.0));
  CHECK(fused.theta_z_rad == doctest::Approx(0.10));  // the first estimate is nearest to the median
  CHECK(fused.p_VN_geometric_um.z() == doctest::Approx(801.0));  // moved with the tip
}

TEST_CASE("FuseRestingPoses skips failed estimates, averages the middle two of an even count") {
  NeedlePose failed;
  failed.code = PoseCode::kNeedleNotFound;
  failed.p_VN_um = {0.0, 0.0, 0.0};
  const std::vector<NeedlePose> estimates = {Estimate({1000.0, 500.0, 800.0}, 0.1), failed,
                                             Estimate({1010.0, 504.0, 806.0}, 0.2)};
  NeedlePose fused;
  REQUIRE(FuseRestingPoses(estimates, &fused) == 2);
  CHECK(fused.p_VN_um.x() == doctest::Approx(1005.0));
  CHECK(fused.p_VN_um.z() == doctest::Approx(803.0));

  NeedlePose untouched = Estimate({1.0, 2.0, 3.0}, 0.0);
  CHECK(FuseRestingPoses({failed, failed}, &untouched) == 0);
  CHECK(untouched.p_VN_um.x() == doctest::Approx(1.0));
  CHECK(FuseRestingPoses({}, &untouched) == 0);
}

}  // namespace
}  // namespace ioct::host

namespace ioct::host {
namespace {

TEST_CASE("FuseByCovariance weights two estimates by their covariances") {
  // Equal covariances: the mean, with half the covariance.
  Eigen::Vector3d fused;
  Eigen::Matrix3d covariance;
  const Eigen::Matrix3d unit = 100.0 * Eigen::Matrix3d::Identity();
  REQUIRE(FuseByCovariance({0, 0, 0}, unit, {10, 20, 30}, unit, &fused, &covariance));
  CHECK((fused - Eigen::Vector3d(5, 10, 15)).norm() < 1e-9);
  CHECK((covariance - 50.0 * Eigen::Matrix3d::Identity()).norm() < 1e-9);
  // A precise estimate along x only: x comes from it, y and z from the other.
  const Eigen::Matrix3d precise_x = Eigen::Vector3d(1.0, 1e4, 1e4).asDiagonal();
  const Eigen::Matrix3d precise_yz = Eigen::Vector3d(1e4, 1.0, 1.0).asDiagonal();
  REQUIRE(FuseByCovariance({1, 100, 100}, precise_x, {100, 2, 3}, precise_yz, &fused, &covariance));
  CHECK(fused.x() == doctest::Approx(1.0).epsilon(0.02));
  CHECK(fused.y() == doctest::Approx(2.0).epsilon(0.02));
  CHECK(fused.z() == doctest::Approx(3.0).epsilon(0.02));
  CHECK(covariance(0, 0) < 1.0);
}

TEST_CASE("FuseByCovariance refuses a covariance that is not positive definite") {
  Eigen::Vector3d fused(7, 7, 7);
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Identity();
  const Eigen::Matrix3d singular = Eigen::Vector3d(1.0, 1.0, 0.0).asDiagonal();
  CHECK_FALSE(
      FuseByCovariance({0, 0, 0}, singular, {1, 1, 1}, Eigen::Matrix3d::Identity(), &fused, &covariance));
  CHECK_FALSE(FuseByCovariance({0, 0, std::nan("")}, Eigen::Matrix3d::Identity(), {1, 1, 1},
                               Eigen::Matrix3d::Identity(), &fused, &covariance));
  CHECK(fused == Eigen::Vector3d(7, 7, 7));
}

}  // namespace
}  // namespace ioct::host
