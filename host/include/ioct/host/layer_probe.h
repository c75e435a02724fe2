#pragma once
/// @file The second intelligent virtual B-scan of the planner (DESIGN.md step 8): a vertical slice
/// through the target along the needle's lateral direction, segmented by the B-scan network, turned into
/// a LayerProfile (ILM and RPE optical depths per column) for refraction correction and safety checks.
///
/// Frames and units: V = volume frame, um, optical depth (volume.h); profile columns as layer_profile.h.

#include <Eigen/Core>
#include <memory>
#include <string>

#include "ioct/host/layer_boundaries.h"
#include "ioct/host/layer_profile.h"
#include "ioct/host/segmenter.h"
#include "ioct/host/virtual_bscan.h"
#include "ioct/host/volume.h"

namespace ioct::host {

/// Outcome of one probe.
struct [[nodiscard]] LayerProbeStatus {
  bool ok = true;
  std::string message;  ///< why not ok (line misses the volume, network failed)
};

/// Owns a B-scan network and its buffers. Not thread-safe: one instance per thread.
class LayerProbe {
 public:
  /// `bscan_network`: classes {background, needle, ILM, RPE}. Throws std::invalid_argument when null or
  /// with fewer than 4 classes, or for invalid options.
  explicit LayerProbe(std::unique_ptr<Segmenter> bscan_network, const LayerBoundaryOptions& options = {},
                      double column_pitch_um = 0.0);

  /// Samples the full-width virtual B-scan through lateral point `through_xy_V_um` along `direction_xy`
  /// (non-zero; normalised here), segments it and fills `profile` (origin at the first column, unit
  /// direction, NaN depths where a layer was not found). Never throws.
  LayerProbeStatus Probe(const Volume& volume, const Eigen::Vector2d& through_xy_V_um,
                         const Eigen::Vector2d& direction_xy, LayerProfile* profile);

  /// Buffers of the last probe (for the console).
  const VirtualBScan& bscan() const { return bscan_; }
  const LayerBoundaries& boundaries() const { return boundaries_; }

 private:
  std::unique_ptr<Segmenter> network_;
  LayerBoundaryOptions options_;
  double column_pitch_um_;
  VirtualBScan bscan_;
  cv::Mat input_;
  SegmentationOutput output_;
  LayerBoundaries boundaries_;
};

}  // namespace ioct::host
