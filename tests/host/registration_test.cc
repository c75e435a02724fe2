#include "ioct/host/registration.h"

#include <doctest/doctest.h>

#include <cmath>
#include <numbers>
#include <random>

namespace ioct::host {
namespace {

TEST_CASE("OnlineRotation_GR builds a proper rotation with robot Z anti-parallel to the A-scans") {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> angle(-std::numbers::pi, std::numbers::pi);
  for (int trial = 0; trial < 200; ++trial) {
    const double theta_z = angle(rng);
    const Eigen::Matrix3d C = OnlineRotation_GR(theta_z);
    CHECK((C.transpose() * C - Eigen::Matrix3d::Identity()).norm() < 1e-12);
    CHECK(C.determinant() == doctest::Approx(1.0).epsilon(1e-12));
    CHECK((C.col(2) - Eigen::Vector3d(0, 0, -1)).norm() < 1e-15);
    CHECK(C.col(1).x() == doctest::Approx(std::sin(theta_z)));
    CHECK(C.col(1).y() == doctest::Approx(std::cos(theta_z)));
  }
}

TEST_CASE("OnlineRegistration_RG maps the needle direction onto robot Y and depth onto robot minus Z") {
  const double theta_z = 0.3;
  const Eigen::Vector3d p_GN(1200.0, 800.0, 400.0);
  const Eigen::Vector3d p_RN(-50.0, 20.0, 3000.0);
  const Eigen::Isometry3d X_RG = OnlineRegistration_RG(theta_z, p_GN, p_RN);
  CHECK((X_RG * p_GN - p_RN).norm() < 1e-9);
  // 100 um along the needle's lateral direction is +100 um along robot Y.
  const Eigen::Vector3d along_needle_G(100.0 * std::sin(theta_z), 100.0 * std::cos(theta_z), 0.0);
  CHECK((X_RG.linear() * along_needle_G - Eigen::Vector3d(0, 100.0, 0)).norm() < 1e-9);
  // 100 um deeper into the eye is -100 um along robot Z.
  CHECK((X_RG.linear() * Eigen::Vector3d(0, 0, 100.0) - Eigen::Vector3d(0, 0, -100.0)).norm() < 1e-9);
  // Robot X completes a right-handed frame: v_x = v_y x v_z.
  const Eigen::Vector3d v_x_G = X_RG.linear().transpose() * Eigen::Vector3d::UnitX();
  CHECK((v_x_G - Eigen::Vector3d(-std::cos(theta_z), std::sin(theta_z), 0.0)).norm() < 1e-12);
}

TEST_CASE("ThetaZFromNeedleDirection inverts the paper's v_y convention") {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> angle(-3.0, 3.0);
  std::uniform_real_distribution<double> tilt(-1.0, 1.0);
  for (int trial = 0; trial < 100; ++trial) {
    const double theta_z = angle(rng);
    const Eigen::Vector3d direction =
        Eigen::Vector3d(std::sin(theta_z), std::cos(theta_z), tilt(rng)).normalized();
    CHECK(ThetaZFromNeedleDirection(direction) == doctest::Approx(theta_z).epsilon(1e-12));
  }
}

TEST_CASE("AnchoredRegistration_RG applies a general linear part about the anchored tip") {
  Eigen::Matrix3d A_RG;
  A_RG << 1.1, 0.0, 0.0, 0.0, 0.9, 0.1, 0.0, 0.0, -1.38;
  const Eigen::Vector3d p_GN(10, 20, 30);
  const Eigen::Vector3d p_RN(1, 2, 3);
  const Eigen::Affine3d T_RG = AnchoredRegistration_RG(A_RG, p_GN, p_RN);
  CHECK((T_RG * p_GN - p_RN).norm() < 1e-12);
  const Eigen::Vector3d d(5, -7, 11);
  CHECK((T_RG * (p_GN + d) - (p_RN + A_RG * d)).norm() < 1e-12);
}

}  // namespace
}  // namespace ioct::host
