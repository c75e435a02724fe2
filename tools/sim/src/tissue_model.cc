#include "ioct/sim/tissue_model.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace ioct::sim {
namespace {
constexpr double kTwoPi = 2.0 * std::numbers::pi;
// Share of the ILM's indentation that reaches Bruch's membrane (the soft retina compresses).
constexpr double kIndentationAtBruch = 0.3;
// Inserted: the punctured surface keeps a small dimple, this share of the penetration, at most 25 um.
constexpr double kPuncturedDimpleShare = 0.2;
constexpr double kPuncturedDimpleMaxUm = 25.0;
}  // namespace

TissueModel::TissueModel(const SceneParameters& scene)
    : scene_(scene),
      center_x_um_(0.5 * (scene.geometry.ascan_count - 1) * scene.geometry.spacing_x_um),
      center_y_um_(0.5 * (scene.geometry.bscan_count - 1) * scene.geometry.spacing_y_um),
      tip_x_um_(scene.needle.p_VN_um.x()),
      tip_y_um_(scene.needle.p_VN_um.y()) {
  if (!scene.retina.present || !scene.needle.present) return;
  const double ilm_um = UndeformedIlmUm(tip_x_um_, tip_y_um_);
  const double below_um = scene.needle.p_VN_um.z() - ilm_um;
  if (below_um <= 0.0) return;
  if (scene.needle.punctured) {
    contact_state_ = "inserted";
    indentation_depth_um_ = std::min(kPuncturedDimpleShare * below_um, kPuncturedDimpleMaxUm);
  } else {
    contact_state_ = "touching";
    indentation_depth_um_ = below_um + 1.0;  // the ILM lies just under the tip
  }
}

double TissueModel::BruchUm(double x_um, double y_um) const {
  const RetinaParameters& r = scene_.retina;
  const double dx = x_um - center_x_um_;
  const double dy = y_um - center_y_um_;
  const double k = kTwoPi / r.undulation_wavelength_um;
  const double undulation =
      0.5 * r.undulation_amplitude_um *
      (std::sin(k * x_um + r.undulation_phase_rad) + std::sin(0.8 * k * y_um + 1.7 * r.undulation_phase_rad));
  return r.bruch_depth_um + std::tan(r.tilt_x_rad) * dx + std::tan(r.tilt_y_rad) * dy +
         (dx * dx + dy * dy) / (2.0 * r.curvature_radius_um) + undulation;
}

double TissueModel::RetinaThicknessUm(double x_um, double y_um, std::array<double, 16>* layer_um) const {
  const RetinaParameters& r = scene_.retina;
  // One smooth field modulates all layers, with alternating sign, so thicknesses vary across the field.
  const double field = std::sin(kTwoPi * x_um / 1900.0 + r.undulation_phase_rad) *
                       std::cos(kTwoPi * y_um / 2300.0 - 0.5 * r.undulation_phase_rad);
  double pit = 0.0;
  if (r.fovea) {
    const double fx = x_um - r.fovea_x_um;
    const double fy = y_um - r.fovea_y_um;
    pit = r.fovea_depth_fraction *
          std::exp(-(fx * fx + fy * fy) / (2.0 * r.fovea_radius_um * r.fovea_radius_um));
  }
  double total = 0.0;
  for (std::size_t l = 0; l < r.layers.size(); ++l) {
    const double sign = (l % 2 == 0) ? 1.0 : -0.6;
    double t = r.layers[l].thickness_um * r.thickness_scale * (1.0 + r.thickness_variation * sign * field);
    if (r.layers[l].thins_at_fovea) t *= 1.0 - pit;
    (*layer_um)[l] = t;
    total += t;
  }
  return total;
}

double TissueModel::UndeformedIlmUm(double x_um, double y_um) const {
  std::array<double, 16> layer_um;
  return BruchUm(x_um, y_um) - RetinaThicknessUm(x_um, y_um, &layer_um);
}

void TissueModel::Evaluate(double x_um, double y_um, double axial_offset_um, AScanAnatomy* out) const {
  constexpr double kInfinity = std::numeric_limits<double>::infinity();
  const RetinaParameters& r = scene_.retina;
  out->has_vitreous = scene_.vitreous.present;
  if (out->has_vitreous) {
    const VitreousParameters& v = scene_.vitreous;
    out->vitreous_surface_um = v.surface_depth_um + std::tan(v.surface_tilt_x_rad) * (x_um - center_x_um_) +
                               std::tan(v.surface_tilt_y_rad) * (y_um - center_y_um_) + axial_offset_um;
  }
  out->has_retina = r.present;
  out->vessel_count = 0;
  out->layer_count = 0;
  if (r.present) {
    std::array<double, 16> layer_um;
    const double total_um = RetinaThicknessUm(x_um, y_um, &layer_um);
    const double bruch_um = BruchUm(x_um, y_um) + axial_offset_um;
    double shift_um = 0.0;
    if (indentation_depth_um_ > 0.0) {
      const double w = scene_.needle.indentation_width_um;
      const double dx = x_um - tip_x_um_;
      const double dy = y_um - tip_y_um_;
      shift_um = indentation_depth_um_ * std::exp(-(dx * dx + dy * dy) / (2.0 * w * w));
    }
    const int layers = static_cast<int>(r.layers.size());
    out->layer_count = layers;
    double depth_um = bruch_um - total_um;
    double above_um = 0.0;
    for (int l = 0; l <= layers; ++l) {
      const double fraction = above_um / total_um;
      out->boundary_um[l] = depth_um + shift_um * (1.0 - (1.0 - kIndentationAtBruch) * fraction);
      if (l < layers) {
        depth_um += layer_um[l];
        above_um += layer_um[l];
      }
    }
    out->boundary_um[layers + 1] = out->boundary_um[layers] + r.choroid_thickness_um;
    if (out->has_vitreous)
      out->boundary_um[0] = std::max(out->boundary_um[0], out->vitreous_surface_um + 1.0);

    for (const Vessel& vessel : r.vessels) {
      if (out->vessel_count == kMaxVesselChords) break;
      const double ex = std::sin(vessel.direction_rad);
      const double ey = std::cos(vessel.direction_rad);
      const double s = std::abs((x_um - vessel.x_um) * ey - (y_um - vessel.y_um) * ex);
      if (s >= vessel.radius_um) continue;
      const double half_um = std::sqrt(vessel.radius_um * vessel.radius_um - s * s);
      const double centre_um =
          (vessel.choroidal ? out->boundary_um[layers] : out->boundary_um[0]) + vessel.depth_um;
      VesselChord& chord = out->vessels[out->vessel_count++];
      chord.choroidal = vessel.choroidal;
      chord.top_um = centre_um - half_um;
      chord.bottom_um = centre_um + half_um;
      if (!vessel.choroidal) chord.top_um = std::max(chord.top_um, out->boundary_um[0] + 2.0);
      if (chord.bottom_um <= chord.top_um) --out->vessel_count;
    }
    std::sort(out->vessels.begin(), out->vessels.begin() + out->vessel_count,
              [](const VesselChord& a, const VesselChord& b) { return a.top_um < b.top_um; });
  }
  out->first_interface_um = out->has_vitreous ? out->vitreous_surface_um
                            : out->has_retina ? out->boundary_um[0]
                                              : kInfinity;
}

}  // namespace ioct::sim
