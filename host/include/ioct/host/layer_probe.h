#pragma once
/// @file The second intelligent virtual B-scan of the planner (DESIGN.md step 8): a vertical slice
/// through the target along the needle's lateral direction, its layers found as surfaces
/// (layer_surfaces.h, the B-scan network's maps as evidence), turned into a LayerProfile (ILM and RPE
/// optical depths per column, with confidences) for refraction correction and safety checks. Where the
/// slice's layers are hidden (the needle lies in the slice and shadows the retina under it), two parallel
/// slices `neighbour_offset_um` to either side are searched too (near the target), and a column the centre slice did not see
/// takes the mean of the two neighbours where both saw it, marked interpolated with a lower confidence:
/// the layers come from the volume, not one slice (issue 12).
///
/// Frames and units: V = volume frame, um, optical depth (volume.h); profile columns as layer_profile.h.

#include <Eigen/Core>
#include <memory>
#include <string>

#include "ioct/host/layer_boundaries.h"
#include "ioct/host/layer_profile.h"
#include "ioct/host/layer_surfaces.h"
#include "ioct/host/segmenter.h"
#include "ioct/host/virtual_bscan.h"
#include "ioct/host/volume.h"

namespace ioct::host {

/// Outcome of one probe.
struct [[nodiscard]] LayerProbeStatus {
  bool ok = true;
  std::string message;  ///< why not ok (line misses the volume, network failed)
};

/// Options of LayerProbe. Aggregate; Validate() throws std::invalid_argument naming the field and range.
struct LayerProbeOptions {
  LayerSurfaceOptions surfaces{};
  double column_pitch_um = 0.0;  ///< 0 = the volume's x spacing; else finite, > 0
  /// Lateral offset of the two neighbouring slices, um; 0 = the centre slice only; else (0, 2000]. Wider
  /// than half a needle's shadow (a 36 G needle: ~55 um), narrow enough that the retina is still flat.
  double neighbour_offset_um = 100.0;
  /// The neighbouring slices cover this far along the line to either side of the target, um; > 0.
  double neighbour_half_length_um = 400.0;
  void Validate() const;
};

/// Owns a B-scan network (may be null: the image's edges alone) and its buffers. Not thread-safe: one
/// instance per thread.
class LayerProbe {
 public:
  /// `bscan_network`: classes {background, needle, ILM, RPE} or null. Throws std::invalid_argument with
  /// fewer than 4 classes, or for invalid options.
  explicit LayerProbe(std::unique_ptr<Segmenter> bscan_network, const LayerProbeOptions& options = {});

  /// Samples the full-width virtual B-scan through lateral point `through_xy_V_um` along `direction_xy`
  /// (non-zero; normalised here), finds its layers and fills `profile` (origin at the first column, unit
  /// direction, NaN depths where a layer was not found, confidences and interpolated flags). Never throws.
  LayerProbeStatus Probe(const Volume& volume, const Eigen::Vector2d& through_xy_V_um,
                         const Eigen::Vector2d& direction_xy, LayerProfile* profile);

  /// Buffers of the last probe (for the console): the centre slice and its layers after the merge.
  const VirtualBScan& bscan() const { return bscan_; }
  const LayerBoundaries& boundaries() const { return boundaries_; }
  const LayerSurfaceSummary& summary() const { return summary_; }
  const LayerProbeOptions& options() const { return options_; }
  /// Columns of the last probe filled from the neighbouring slices.
  int columns_from_neighbours() const { return columns_from_neighbours_; }

 private:
  // Samples the slice start..end and finds its layers: the centre slice (with the network) into bscan_,
  // a neighbour (edges only) into neighbour_bscan_. Each has its own buffers, so neither's differing
  // width makes the other's be allocated again.
  LayerProbeStatus FindInSlice(const Volume& volume, const Eigen::Vector2d& start, const Eigen::Vector2d& end,
                               bool centre, LayerBoundaries* boundaries);

  std::unique_ptr<Segmenter> network_;
  LayerProbeOptions options_;
  VirtualBScan bscan_;
  VirtualBScan neighbour_bscan_;
  cv::Mat input_;
  cv::Mat neighbour_input_;
  SegmentationOutput output_;
  LayerBoundaries boundaries_;
  LayerBoundaries neighbours_[2];
  LayerSurfaceSummary summary_;
  LayerSurfaceWorkspace workspace_;
  LayerSurfaceWorkspace neighbour_workspace_;
  int columns_from_neighbours_ = 0;
};

}  // namespace ioct::host
