#pragma once
/// @file Online robot-to-volume registration (DESIGN.md step 6; Dehghani et al., "robot-to-volume
/// registration"). The robot's Z axis is anti-parallel to the A-scans (v_z = -k) and its Y axis is the
/// needle's lateral direction, so one needle pose fixes the rotation:
///   v_y = (sin theta_z, cos theta_z, 0),  v_x = v_y x v_z,  C = [v_x v_y v_z],  d_R = C^-1 d_G.
/// C holds the robot axes expressed in G, so C = R_GR and C^-1 = C^T = R_RG. The translation is fixed by
/// anchoring: the tip estimated in the volume and the tip the controller reports are the same point.
///
/// Frames and units: G = volume frame with geometric depth (refraction.h), um; R = robot base, um;
/// N = needle tip. theta_z (radians) is the angle of the needle's lateral direction from the +y axis of
/// the volume towards +x, so the needle points along (sin theta_z, cos theta_z) in the X-Y plane.

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace ioct::host {

/// theta_z of a needle direction in V or G (only x and y are used): atan2(x, y). Precondition: the
/// direction has a lateral component (checked: aborts when x = y = 0, a caller bug).
double ThetaZFromNeedleDirection(const Eigen::Vector3d& needle_direction);

/// C = [v_x v_y v_z] = R_GR for needle angle `theta_z_rad` (robot axes as columns, in G).
Eigen::Matrix3d OnlineRotation_GR(double theta_z_rad);

/// X_RG: rigid pose of G in R from the online rotation for `theta_z_rad`, anchored so that the tip p_GN
/// (um, G) maps onto the tip p_RN (um, R) the controller measured: p_R = X_RG * p_G.
/// Precondition: finite inputs (checked).
Eigen::Isometry3d OnlineRegistration_RG(double theta_z_rad, const Eigen::Vector3d& p_GN,
                                        const Eigen::Vector3d& p_RN);

/// Same, with a general linear part A_RG (e.g. from the calibration fit, which may include per-axis
/// scale): p_R = p_RN + A_RG (p_G - p_GN). A non-rigid map, hence T_.
Eigen::Affine3d AnchoredRegistration_RG(const Eigen::Matrix3d& A_RG, const Eigen::Vector3d& p_GN,
                                        const Eigen::Vector3d& p_RN);

}  // namespace ioct::host
