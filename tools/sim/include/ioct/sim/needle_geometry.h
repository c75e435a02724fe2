#pragma once
/// @file The needle solid: a straight cylinder (outer radius, optional lumen) cut at the tip by the bevel
/// plane, and where a vertical A-scan ray meets it.
///
/// Frames and units: V (scene_parameters.h), micrometres, GEOMETRIC depth. d = NeedleDirection(theta_z,
/// theta_y) points from the shaft to the tip. The bevel face has normal n_b = sin(b) d + cos(b) u, b the
/// bevel angle, u the unit vector perpendicular to d pointing up (towards -Z) rotated by bevel_roll
/// about d. The axis passes through tip + r u, so the tip p_VN is the sharp point of the bevel and the
/// innermost (largest d component) point of the solid. The shaft extends to infinity along -d.

#include <Eigen/Core>

#include "ioct/sim/scene_parameters.h"

namespace ioct::sim {

/// Where a vertical ray at (x, y) crosses the needle, geometric depths in um.
struct NeedleHit {
  bool hit = false;
  double enter_um = 0.0;  ///< top surface
  double exit_um = 0.0;   ///< bottom surface
  /// |cos| of the angle between the ray and the entry surface normal (1 = normal incidence).
  double entry_cos_incidence = 1.0;
  bool entry_on_bevel = false;  ///< entered through the bevel face
  /// Lumen crossing (glass pipette; inner_diameter_um > 0), inside [enter, exit].
  bool lumen_hit = false;
  double lumen_enter_um = 0.0;
  double lumen_exit_um = 0.0;
};

/// Immutable needle geometry; thread-safe.
class NeedleGeometry {
 public:
  explicit NeedleGeometry(const NeedleParameters& needle);

  /// Crossing of the vertical ray at (x_um, y_um) (all depths).
  NeedleHit Intersect(double x_um, double y_um) const;

  /// Whether p_V_um (geometric) is inside the solid (lumen counts as inside).
  bool Contains(const Eigen::Vector3d& p_V_um) const;

  const Eigen::Vector3d& direction() const { return direction_; }
  const Eigen::Vector3d& tip_um() const { return tip_um_; }
  const Eigen::Vector3d& bevel_normal() const { return bevel_normal_; }
  double outer_radius_um() const { return outer_radius_um_; }

 private:
  /// Depth interval of the ray inside the cylinder of `radius_um` about the axis; false when missed.
  bool CylinderInterval(double x_um, double y_um, double radius_um, double* top_um, double* bottom_um) const;

  Eigen::Vector3d direction_;
  Eigen::Vector3d tip_um_;
  Eigen::Vector3d axis_point_um_;  ///< tip + r u: a point on the axis
  Eigen::Vector3d bevel_normal_;   ///< outward normal of the bevel face
  double outer_radius_um_;
  double inner_radius_um_;
};

}  // namespace ioct::sim
