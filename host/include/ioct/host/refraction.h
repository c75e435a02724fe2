#pragma once
/// @file Refraction correction of OCT depths (DESIGN.md step 8; Dehghani et al., section on trajectory
/// planning). An A-scan measures optical path length: below an interface of refractive index n the
/// geometric depth advances by optical / n. Two regions are modelled along each A-scan: above the ILM
/// (air 1.0 in an open-sky ex-vivo eye, or vitreous 1.38) and from the ILM down (retina and below, 1.38).
/// Lateral coordinates are not changed (A-scans are taken as parallel to Z; ray bending is neglected).
///
/// Frames and units: V = volume frame, um, z = optical depth (origin at voxel (0, 0, 0)).
/// G = the same axes and origin with z = geometric depth: the frame the robot moves in. The map
/// T_GV (optical -> geometric) is not rigid and depends on the ILM depth under the point.

#include <Eigen/Core>
#include <optional>

#include "ioct/host/layer_profile.h"

namespace ioct::host {

/// Refractive indices per region. Aggregate; Validate() before use.
struct RefractionOptions {
  double index_above_ilm = 1.0;  ///< air (open sky) 1.0; vitreous 1.38
  double index_tissue = 1.38;    ///< retina and below

  /// Throws std::invalid_argument naming the field when an index is not finite or outside [1, 3].
  void Validate() const;
};

/// T_GV along one A-scan: geometric z from optical z (um). `ilm_depth_um`: optical z of the ILM on this
/// A-scan, nullopt when there is no tissue (the whole A-scan is in the medium above the ILM).
double GeometricDepthFromOptical(double z_V_um, std::optional<double> ilm_depth_um,
                                 const RefractionOptions& options);

/// T_VG, the inverse of GeometricDepthFromOptical for the same ILM.
double OpticalDepthFromGeometric(double z_G_um, std::optional<double> ilm_depth_um,
                                 const RefractionOptions& options);

/// Point maps between V and G using the ILM from a LayerMap. Where the map has no ILM under a point, the
/// point is taken to lie in the medium above the ILM. Holds a reference to `layers`, which must outlive
/// it. Thread-safe for concurrent const use.
class RefractionCorrection {
 public:
  /// Throws std::invalid_argument when `options` are invalid.
  RefractionCorrection(const LayerMap& layers, const RefractionOptions& options);

  /// T_GV: p_G from p_V (um).
  Eigen::Vector3d GeometricFromOptical(const Eigen::Vector3d& p_V) const;
  /// T_VG: p_V from p_G (um).
  Eigen::Vector3d OpticalFromGeometric(const Eigen::Vector3d& p_G) const;
  /// Unit direction in G of the unit direction `direction_V` at p_V (the local Jacobian of T_GV applied:
  /// z scaled by 1 / n of the region at p_V). Precondition: direction_V non-zero.
  Eigen::Vector3d GeometricDirection(const Eigen::Vector3d& p_V, const Eigen::Vector3d& direction_V) const;
  /// ILM optical depth under lateral point (x, y), nullopt when unknown.
  std::optional<double> IlmDepthAt(const Eigen::Vector2d& p_V_um) const;

  const RefractionOptions& options() const { return options_; }
  const LayerMap& layers() const { return layers_; }

 private:
  const LayerMap& layers_;
  RefractionOptions options_;
};

}  // namespace ioct::host
