#pragma once
/// @file Renders an iOCT volume of a scene and its ground truth.
///
/// Image formation per A-scan (issue 3): mean intensity from the media (ascan_profile.h), times the
/// depth-dependent sensitivity roll-off (-6 dB at rolloff_6db_depth_um from zero delay, Gaussian in
/// depth) and the confocal focal gain 1 / (1 + ((z - z_f) / z_R)^2), blurred by the axial PSF, plus the
/// optional mirror image about zero delay; then multiplicative speckle (a complex Gaussian field with
/// exponential lateral/axial correlation, so Rayleigh amplitude; or the mean of `looks` such fields,
/// so gamma intensity), plus the additive noise floor (exponential intensity), log-compressed to the
/// display range. Lost B-scans (zero or repeated frames) and axial motion between B-scans are optional.
///
/// Frames and units: V and I as in host/volume.h; the output volume's depth is optical. Truth maps hold
/// optical depth in samples k (divide by spacing to get um), NaN where the surface does not exist.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "ioct/host/volume.h"
#include "ioct/sim/scene_parameters.h"

namespace ioct::sim {

/// The ground truth of one rendered volume.
struct GroundTruth {
  host::VoxelIndex tip_voxel;                         ///< continuous (i, j, k), k in optical samples
  Eigen::Vector3d p_VN_um = Eigen::Vector3d::Zero();  ///< tip in V, geometric depth
  double tip_optical_depth_um = 0.0;                  ///< tip depth as the volume shows it (optical path)
  double theta_z_rad = 0.0;
  double theta_y_rad = 0.0;  ///< geometric pitch
  /// Pitch as it appears in the volume's optical depth: atan(n tan(theta_y)) when the tip is below
  /// the first interface, else theta_y.
  double theta_y_optical_rad = 0.0;
  std::string contact_state;            ///< "none", "touching", "inserted"
  double indentation_depth_um = 0.0;    ///< dimple depth under the tip (0 when not touching)
  std::vector<int> lost_bscans;         ///< sorted j of lost B-scans
  std::vector<double> axial_offset_um;  ///< per B-scan, tissue shift by axial motion (geometric)
  /// Per A-scan maps, index j * ascan_count + i, optical depth in samples k; NaN where absent.
  std::vector<float> vitreous_surface_k;
  std::vector<float> ilm_k;
  std::vector<float> rpe_top_k;     ///< top of the RPE layer
  std::vector<float> bruch_k;       ///< bottom of the RPE (Bruch's membrane)
  std::vector<float> needle_top_k;  ///< needle entry (optical depth ignoring the needle)
  std::vector<float> needle_bottom_k;
  SceneParameters scene;
  double render_seconds = 0.0;  ///< wall time of RenderVolume

  /// Map value at A-scan (i, j); precondition: in range (checked).
  float At(const std::vector<float>& map, int i, int j) const;
  /// Whether A-scan (i, j) crosses the needle.
  bool NeedleAt(int i, int j) const;
};

/// Options of RenderVolume. Aggregate with defaults; Validate() throws std::invalid_argument.
struct RenderOptions {
  /// Worker threads over B-scans, 1 .. 64. The result does not depend on it.
  int threads = 2;
  void Validate() const;
};

/// Renders `scene` into `out` (reshaped to scene.geometry and sample type; memory reused) and fills
/// `truth` (may be null). Lost B-scans are marked not present in `out`. Deterministic for scene.seed.
/// Throws std::invalid_argument when scene or options are invalid (before any work).
/// Thread safety: uses its own worker threads; concurrent calls with distinct outputs are safe.
void RenderVolume(const SceneParameters& scene, host::Volume* out, GroundTruth* truth,
                  const RenderOptions& options = {});

/// The B-scans a fraction of `bscan_count` lost for `seed`: round(fraction * count) distinct j, sorted.
std::vector<int> ChooseLostBScans(std::uint64_t seed, int bscan_count, double fraction);

}  // namespace ioct::sim
