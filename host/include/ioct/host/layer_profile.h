#pragma once
/// @file Retinal layer depths (ILM, RPE) along lines in the X-Y plane of the volume, as found in
/// needle-aligned virtual B-scans (DESIGN.md steps 4-5, 8). The planner reads the ILM and RPE under the
/// insertion line from the virtual B-scan through the target along the needle direction; the safety
/// checks read the ILM under the lateral move t_A.
///
/// Frames and units: V = volume frame (docs/architecture.md), micrometres, z = OPTICAL depth along the
/// A-scan. A profile lies on a lateral line of V: column c sits at origin_V_um + c * column_spacing_um *
/// direction_V (x, y only). Depths are optical z in V, NaN where the layer was not found.

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <vector>

namespace ioct::host {

/// ILM and RPE optical depths at one lateral position (V, um).
struct LayerDepths {
  double ilm_depth_um = 0.0;  ///< optical z of the inner limiting membrane
  double rpe_depth_um = 0.0;  ///< optical z of the retinal pigment epithelium (its inner edge)
};

/// Layer depths sampled along one lateral line of V (one virtual B-scan's columns).
struct LayerProfile {
  Eigen::Vector2d origin_V_um = Eigen::Vector2d::Zero();   ///< (x, y) of column 0 in V
  Eigen::Vector2d direction_V = Eigen::Vector2d::UnitX();  ///< unit lateral direction of increasing column
  double column_spacing_um = 1.0;                          ///< lateral distance between columns (> 0)
  std::vector<double> ilm_depth_um;  ///< per column, optical z in V; NaN where not found
  std::vector<double> rpe_depth_um;  ///< per column, optical z in V; NaN where not found
  /// Per column, in [0, 1], how much the layer there was seen (layer_surfaces.h); empty = all 1 (a
  /// profile from a source without confidences). Lower where bridged across a shadow.
  std::vector<float> ilm_confidence;
  std::vector<float> rpe_confidence;
  /// Per column, 1 where the depth was interpolated (across a shadow, or from neighbouring slices); empty
  /// = none.
  std::vector<std::uint8_t> ilm_interpolated;
  std::vector<std::uint8_t> rpe_interpolated;

  /// Throws std::invalid_argument naming the field: non-finite origin, direction not unit (|1 - norm| >
  /// 1e-6), spacing not finite and > 0, ILM and RPE arrays of different sizes, or a non-empty confidence or
  /// interpolated array of another size (or a confidence outside [0, 1]).
  void Validate() const;

  std::size_t column_count() const { return ilm_depth_um.size(); }

  /// Continuous column coordinate of the lateral point p_V (x, y) projected onto the line.
  double ColumnOf(const Eigen::Vector2d& p_V_um) const;

  /// Lateral distance (um) of p_V from the profile line.
  double DistanceFromLine(const Eigen::Vector2d& p_V_um) const;

  /// (x, y) in V of continuous column `column`.
  Eigen::Vector2d LateralPointOf(double column) const {
    return origin_V_um + column * column_spacing_um * direction_V;
  }

  /// Both depths at continuous column `column`, linearly interpolated between the two nearest columns.
  /// nullopt outside [0, column_count - 1] or where either neighbour lacks a layer.
  std::optional<LayerDepths> DepthsAtColumn(double column) const;

  /// Fraction of columns within `half_width_columns` of `column` where both layers were found with a
  /// confidence of at least `min_confidence` each, in [0, 1] (0 when the window is empty). A measure of
  /// layer quality near a point of interest: interpolated samples count when still confident enough.
  double FoundFraction(double column, double half_width_columns, double min_confidence = 0.0) const;

  /// Confidence of layer depth sample `c` (1 when the profile has none); precondition c < column_count.
  float IlmConfidence(std::size_t c) const { return ilm_confidence.empty() ? 1.0f : ilm_confidence[c]; }
  float RpeConfidence(std::size_t c) const { return rpe_confidence.empty() ? 1.0f : rpe_confidence[c]; }
};

/// Drops the ILM and RPE samples of `profile` that are the needle's own reflection: columns within
/// `band_um` laterally of the needle's axis (tip `tip_V_um`, optical, and unit `direction_V` towards the
/// tip), from the shaft up to 30 um beyond the tip, whose depth lies within `band_um` of the axis. For a
/// profile along the needle (the pose's slice, or the planner's slice through a target the needle points
/// at) that is the band around the needle's line in the slice. Returns how many samples were dropped.
/// `below_band_um` (< 0: the same as band_um) narrows the band below the axis: a layer found as a surface
/// (layer_surfaces.h) under a metal needle lies in its shadow, not on it, and the RPE a few tens of um
/// under a tip placed just above it is the layer the plan needs.
int DropLayerSamplesOnNeedle(const Eigen::Vector3d& tip_V_um, const Eigen::Vector3d& direction_V,
                             double band_um, LayerProfile* profile, double below_band_um = -1.0);

/// Several layer profiles of the same volume; a query uses the nearest profile whose line passes within
/// a tolerance. Not thread-safe for modification; const queries are.
class LayerMap {
 public:
  /// `max_line_distance_um`: how far from a profile line a query point may lie (> 0, finite).
  /// Throws std::invalid_argument otherwise.
  explicit LayerMap(double max_line_distance_um = 15.0);

  /// Adds a profile (validated, throws on invalid). Profiles added first win ties.
  void Add(LayerProfile profile);

  /// Depths at lateral point p_V (x, y in um) from the nearest profile within the tolerance that has
  /// both layers there; nullopt when none has.
  std::optional<LayerDepths> DepthsAt(const Eigen::Vector2d& p_V_um) const;

  const std::vector<LayerProfile>& profiles() const { return profiles_; }
  double max_line_distance_um() const { return max_line_distance_um_; }

 private:
  double max_line_distance_um_;
  std::vector<LayerProfile> profiles_;
};

}  // namespace ioct::host
