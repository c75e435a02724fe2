#pragma once
/// @file Fusing the needle poses of several volumes taken while the needle is at rest (the robot has
/// not moved between them). The tip's position along the needle varies from volume to volume by about
/// 15 um in the simulator (speckle on the thin, faint tip; docs/results.md), while the needle does not
/// move: the per-axis median of a few estimates keeps one bad volume from steering the next motion.
///
/// Frames and units: V, um, optical depth (needle_pose.h).

#include <Eigen/Core>
#include <vector>

#include "ioct/host/needle_pose.h"

namespace ioct::host {

/// Fuses `estimates` (ok poses of volumes at rest; failed ones are skipped) into `fused`: the tip
/// p_VN_um is the per-axis median (the mean of the middle two for an even count); everything else
/// (direction, angles, layers, summary, timing, tip_voxel) is that of the estimate whose tip lies nearest
/// to it, and p_VN_geometric_um moves with the tip by the same offset (exact above the ILM; below it
/// the depth part is off by the refraction of that offset, under 5 um for a 15 um spread).
/// Returns how many estimates were used; 0 leaves `fused` unchanged.
/// tip_covariance_um2 is that nearest estimate's (conservative: the median of N is better than one).
int FuseRestingPoses(const std::vector<NeedlePose>& estimates, NeedlePose* fused);

/// Two independent estimates of one point with their covariances (um, um^2, any common frame) fused by
/// inverse-covariance weighting: covariance (A^-1 + B^-1)^-1, point = covariance (A^-1 a + B^-1 b). E.g. the
/// verification's tip and the last stop's tip carried by the robot's measured motion. Returns false (and
/// leaves the outputs unchanged) when a covariance is not symmetric positive definite or a value is not
/// finite. Pure function.
[[nodiscard]] bool FuseByCovariance(const Eigen::Vector3d& a, const Eigen::Matrix3d& covariance_a,
                                    const Eigen::Vector3d& b, const Eigen::Matrix3d& covariance_b,
                                    Eigen::Vector3d* fused, Eigen::Matrix3d* fused_covariance);

}  // namespace ioct::host
