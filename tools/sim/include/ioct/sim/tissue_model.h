#pragma once
/// @file The eye's anatomy along one A-scan: vitreous surface, retinal layer boundaries, vessels,
/// choroid, including the dimple that a touching needle tip presses into the retina.
///
/// Frames and units: V (scene_parameters.h), micrometres, GEOMETRIC depth z. Every A-scan is a vertical
/// ray at (x, y); refraction bends no ray here (depths are stretched by n, not displaced laterally).

#include <array>
#include <cstdint>

#include "ioct/sim/scene_parameters.h"

namespace ioct::sim {

/// Most boundaries an A-scan has: ILM, 16 layer bottoms, choroid bottom.
inline constexpr int kMaxTissueBoundaries = 18;
/// Most vessel chords one A-scan crosses.
inline constexpr int kMaxVesselChords = 8;

/// A vessel crossing along the A-scan: geometric depth interval and its kind.
struct VesselChord {
  double top_um = 0.0;
  double bottom_um = 0.0;
  bool choroidal = false;
};

/// The anatomy under one A-scan, geometric depths in um, top to bottom.
struct AScanAnatomy {
  bool has_vitreous = false;
  double vitreous_surface_um = 0.0;  ///< air/vitreous interface (valid when has_vitreous)
  bool has_retina = false;
  /// boundary_um[0] = ILM, boundary_um[l + 1] = bottom of layer l, so boundary_um[layer_count] is
  /// Bruch's membrane and boundary_um[layer_count + 1] the choroid/sclera boundary.
  std::array<double, kMaxTissueBoundaries> boundary_um{};
  int layer_count = 0;
  std::array<VesselChord, kMaxVesselChords> vessels{};
  int vessel_count = 0;
  /// First interface with n > 1 (the vitreous surface, else the ILM); +infinity when there is none.
  double first_interface_um = 0.0;
  /// Geometric depth -> optical depth along this A-scan (ignoring the needle).
  double OpticalFromGeometric(double z_um, double refractive_index) const {
    return z_um <= first_interface_um ? z_um
                                      : first_interface_um + refractive_index * (z_um - first_interface_um);
  }
  /// Optical depth -> geometric depth along this A-scan (ignoring the needle).
  double GeometricFromOptical(double z_optical_um, double refractive_index) const {
    return z_optical_um <= first_interface_um
               ? z_optical_um
               : first_interface_um + (z_optical_um - first_interface_um) / refractive_index;
  }
};

/// Evaluates the anatomy of a scene at any (x, y). Immutable after construction; thread-safe.
class TissueModel {
 public:
  /// Precondition: scene.Validate() passed (the caller validates).
  explicit TissueModel(const SceneParameters& scene);

  /// The anatomy under the A-scan at (x_um, y_um), with the tissue shifted down by axial_offset_um
  /// (axial eye motion; the needle does not move with it).
  void Evaluate(double x_um, double y_um, double axial_offset_um, AScanAnatomy* out) const;

  /// Geometric ILM depth at (x, y) without indentation and without axial motion.
  double UndeformedIlmUm(double x_um, double y_um) const;

  /// Depth by which the needle presses the ILM down at the tip (0 when not touching), um.
  double indentation_depth_um() const { return indentation_depth_um_; }
  /// "none" (tip above the retina or no retina), "touching" or "inserted".
  const char* contact_state() const { return contact_state_; }

 private:
  double BruchUm(double x_um, double y_um) const;
  double RetinaThicknessUm(double x_um, double y_um, std::array<double, 16>* layer_um) const;

  const SceneParameters& scene_;
  double center_x_um_;
  double center_y_um_;
  double indentation_depth_um_ = 0.0;
  double tip_x_um_;
  double tip_y_um_;
  const char* contact_state_ = "none";
};

}  // namespace ioct::sim
