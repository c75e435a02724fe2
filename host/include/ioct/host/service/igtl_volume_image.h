#pragma once
/// @file The iOCT volume as 3D Slicer sees it over OpenIGTLink: the RAS frame, the IMAGE of a volume and
/// the NeedleTipToVolume transform (docs/slicer.md).
///
/// Frames and units: V = volume frame (volume.h), um, optical depth; S = 3D Slicer's RAS frame of the
/// volume, mm. The same geometry as the NRRD writer (nrrd_io.h: LPS, axis 0 = k with direction
/// (0, 0, -spacing_z), axis 1 = i with (spacing_x, 0, 0), axis 2 = j with (0, -spacing_y, 0), voxel (0, 0, 0)
/// at the origin), written in RAS: p_S_mm = diag(-1, 1, -1) * p_V_um / 1000, a rotation by pi about the
/// anterior axis (rigid, determinant +1). The IMAGE's axes are the volume's memory order (k fastest, then
/// i, then j), so a volume goes out without reordering; its origin field is the image's centre.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <span>
#include <string>

#include "ioct/host/service/igtl_messages.h"
#include "ioct/host/volume.h"

namespace ioct::host::service::igtl {

/// p_S in mm of a point p_V in um.
Eigen::Vector3d SlicerFromVolumeMm(const Eigen::Vector3d& p_V_um);
/// p_V in um of a point p_S in mm.
Eigen::Vector3d VolumeFromSlicerUm(const Eigen::Vector3d& p_S_mm);

/// NeedleTipToVolume (PLUS naming) = X_SN in mm: the needle tip frame N (x_N along the needle) in S,
/// from R_VN and p_VN_um (needle_pose.h).
Eigen::Matrix4d NeedleTipToVolume(const Eigen::Matrix3d& R_VN, const Eigen::Vector3d& p_VN_um);

/// RobotToVolume (PLUS naming) = X_SR in mm (robot points in mm to S in mm), from the online registration
/// X_GR (p_G = X_GR * p_R, um; G = V's axes with geometric depth, refraction.h). Rigid. A robot point lands
/// on the IMAGE's voxel where optical and geometric depth agree: above the ILM in an open-sky eye (air, n =
/// 1); deeper points are shown at their geometric depth, above the optical image of them.
Eigen::Matrix4d RobotToVolume(const Eigen::Isometry3d& X_GR);

/// The IMAGE of a volume: its body's header, and the voxels (owned by `keep_alive`).
struct VolumeImage {
  ImageHeader header;
  std::span<const std::uint8_t> voxels;
  std::shared_ptr<const void> keep_alive;
};

/// The IMAGE of `volume` downsampled by `factor` along every axis (1: all voxels, no copy: the image
/// shares `volume`). A factor > 1 averages blocks of factor^3 voxels (the last partial block of an axis is
/// left out) and places each at its block's centre. Throws std::invalid_argument when factor is outside
/// [1, 16], larger than an axis, or an axis has more than 65535 voxels.
VolumeImage MakeVolumeImage(std::shared_ptr<const ioct::host::Volume> volume, int factor);

/// The position in S (mm) of the image's voxel (i, j, k) (IMAGE axes), from its header alone: what a
/// client computes, written once for the tests.
Eigen::Vector3d SlicerFromImageVoxelMm(const ImageHeader& image, const Eigen::Vector3d& ijk);

}  // namespace ioct::host::service::igtl
