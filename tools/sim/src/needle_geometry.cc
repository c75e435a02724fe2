#include "ioct/sim/needle_geometry.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>

namespace ioct::sim {

NeedleGeometry::NeedleGeometry(const NeedleParameters& needle)
    : direction_(NeedleDirection(needle.theta_z_rad, needle.theta_y_rad)),
      tip_um_(needle.p_VN_um),
      outer_radius_um_(0.5 * needle.outer_diameter_um),
      inner_radius_um_(0.5 * needle.inner_diameter_um) {
  // u0: perpendicular to d in the vertical plane through d, pointing up (-Z).
  const Eigen::Vector3d up(0.0, 0.0, -1.0);
  Eigen::Vector3d u0 = up - up.dot(direction_) * direction_;
  u0.normalize();  // |d_z| <= sin(45 deg), so u0 is well defined
  const Eigen::Vector3d w = direction_.cross(u0);
  const Eigen::Vector3d u = std::cos(needle.bevel_roll_rad) * u0 + std::sin(needle.bevel_roll_rad) * w;
  axis_point_um_ = tip_um_ + outer_radius_um_ * u;
  bevel_normal_ = std::sin(needle.bevel_angle_rad) * direction_ + std::cos(needle.bevel_angle_rad) * u;
}

bool NeedleGeometry::CylinderInterval(double x_um, double y_um, double radius_um, double* top_um,
                                      double* bottom_um) const {
  // Ray p(t) = (x, y, c_z + t); squared distance to the axis is a t^2 + b t + c.
  const Eigen::Vector3d q0(x_um - axis_point_um_.x(), y_um - axis_point_um_.y(), 0.0);
  const double qd = q0.dot(direction_);
  const double dz = direction_.z();
  const double a = 1.0 - dz * dz;
  const double b = -2.0 * dz * qd;
  const double c = q0.squaredNorm() - qd * qd - radius_um * radius_um;
  const double discriminant = b * b - 4.0 * a * c;
  if (discriminant <= 0.0 || a <= 1e-12) return false;
  const double root = std::sqrt(discriminant);
  *top_um = axis_point_um_.z() + (-b - root) / (2.0 * a);
  *bottom_um = axis_point_um_.z() + (-b + root) / (2.0 * a);
  return true;
}

NeedleHit NeedleGeometry::Intersect(double x_um, double y_um) const {
  NeedleHit hit;
  double top_um, bottom_um;
  if (!CylinderInterval(x_um, y_um, outer_radius_um_, &top_um, &bottom_um)) return hit;
  // Solid side of the bevel: n_b . (p - tip) <= 0, linear in z.
  const double nz = bevel_normal_.z();
  const double lateral = bevel_normal_.x() * (x_um - tip_um_.x()) + bevel_normal_.y() * (y_um - tip_um_.y());
  double low_um = -std::numeric_limits<double>::infinity();
  double high_um = std::numeric_limits<double>::infinity();
  if (std::abs(nz) < 1e-12) {
    if (lateral > 0.0) return hit;
  } else {
    const double bound_um = tip_um_.z() - lateral / nz;
    if (nz > 0.0) {
      high_um = bound_um;  // solid above the plane
    } else {
      low_um = bound_um;  // solid below the plane (the bevel faces up)
    }
  }
  const double enter_um = std::max(top_um, low_um);
  const double exit_um = std::min(bottom_um, high_um);
  if (exit_um <= enter_um) return hit;
  hit.hit = true;
  hit.enter_um = enter_um;
  hit.exit_um = exit_um;
  hit.entry_on_bevel = low_um > top_um;
  if (hit.entry_on_bevel) {
    hit.entry_cos_incidence = std::abs(nz);
  } else {
    const Eigen::Vector3d q(x_um - axis_point_um_.x(), y_um - axis_point_um_.y(),
                            enter_um - axis_point_um_.z());
    const Eigen::Vector3d radial = q - q.dot(direction_) * direction_;
    hit.entry_cos_incidence = std::abs(radial.z()) / std::max(radial.norm(), 1e-12);
  }
  double lumen_top_um, lumen_bottom_um;
  if (inner_radius_um_ > 0.0 &&
      CylinderInterval(x_um, y_um, inner_radius_um_, &lumen_top_um, &lumen_bottom_um)) {
    lumen_top_um = std::max(lumen_top_um, low_um);
    lumen_bottom_um = std::min(lumen_bottom_um, high_um);
    if (lumen_bottom_um > lumen_top_um) {
      hit.lumen_hit = true;
      hit.lumen_enter_um = lumen_top_um;
      hit.lumen_exit_um = lumen_bottom_um;
    }
  }
  return hit;
}

bool NeedleGeometry::Contains(const Eigen::Vector3d& p_V_um) const {
  const Eigen::Vector3d q = p_V_um - axis_point_um_;
  const Eigen::Vector3d radial = q - q.dot(direction_) * direction_;
  return radial.norm() <= outer_radius_um_ + 1e-9 && bevel_normal_.dot(p_V_um - tip_um_) <= 1e-9;
}

}  // namespace ioct::sim
