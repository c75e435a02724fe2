#include "ioct/sim/ascan_profile.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "ioct/proto/check.h"

namespace ioct::sim {
namespace {

float Linear(double db) { return static_cast<float>(std::pow(10.0, db / 10.0)); }
float PerUm(double per_mm) { return static_cast<float>(per_mm / 1000.0); }

// Metal: the reflection decays within a few um below the surface (skin depth plus the saturation tail
// of a real detector), then nothing passes.
constexpr float kMetalAttenuationPerUm = 0.12f;
// Glass wall: thin interface reflections at each surface, weak volume scatter.
constexpr double kGlassInnerSurfaceShare = 0.5;

}  // namespace

void AScanMedia::Reset(const Medium& first) {
  count_ = 1;
  intervals_[0] = {-std::numeric_limits<double>::infinity(), first};
}

void AScanMedia::Append(double top_um, const Medium& medium) {
  IOCT_CHECK(count_ < kCapacity, "AScanMedia full at " + std::to_string(count_));
  IOCT_CHECK(top_um >= intervals_[count_ - 1].top_um,
             "AScanMedia::Append out of order: " + std::to_string(top_um) + " after " +
                 std::to_string(intervals_[count_ - 1].top_um));
  intervals_[count_++] = {top_um, medium};
}

void AScanMedia::Overlay(double top_um, double bottom_um, const Medium& medium) {
  if (!(bottom_um > top_um)) return;
  IOCT_CHECK(count_ + 2 <= kCapacity, "AScanMedia full at " + std::to_string(count_));
  // The medium that is active at bottom_um resumes below the overlay.
  int resume = 0;
  for (int n = 0; n < count_; ++n) {
    if (intervals_[n].top_um <= bottom_um) resume = n;
  }
  Medium resumed = intervals_[resume].medium;
  resumed.entry_reflection = 0.0f;
  resumed.entry_transmission = 1.0f;
  std::array<MediumInterval, kCapacity> merged;
  int out = 0;
  for (int n = 0; n < count_ && intervals_[n].top_um < top_um; ++n) merged[out++] = intervals_[n];
  merged[out++] = {top_um, medium};
  const bool bottom_is_boundary = [&] {
    for (int n = 0; n < count_; ++n) {
      if (intervals_[n].top_um == bottom_um) return true;
    }
    return false;
  }();
  if (!bottom_is_boundary && std::isfinite(bottom_um)) merged[out++] = {bottom_um, resumed};
  for (int n = 0; n < count_; ++n) {
    if (intervals_[n].top_um >= bottom_um) merged[out++] = intervals_[n];
  }
  intervals_ = merged;
  count_ = out;
}

SceneMedia MakeSceneMedia(const SceneParameters& scene) {
  const double n = scene.refractive_index;
  const RetinaParameters& r = scene.retina;
  const VitreousParameters& v = scene.vitreous;
  SceneMedia media;
  media.air = {0.0f, 0.0f, 1.0f, 1.0f, 0.0f};
  media.vitreous = {Linear(v.reflectivity_db), PerUm(v.attenuation_per_mm), static_cast<float>(n), 1.0f,
                    Linear(v.surface_reflectivity_db)};
  media.rpe_layer = static_cast<int>(r.layers.size()) - 1;
  for (std::size_t l = 0; l < r.layers.size(); ++l) {
    media.layers[l] = {Linear(r.layers[l].reflectivity_db), PerUm(r.layers[l].attenuation_per_mm),
                       static_cast<float>(n), 1.0f, 0.0f};
    if (r.layers[l].name == "retinal_pigment_epithelium") media.rpe_layer = static_cast<int>(l);
  }
  media.layers[0].entry_reflection = Linear(r.ilm_reflectivity_db);
  media.choroid = {Linear(r.choroid_reflectivity_db), PerUm(r.choroid_attenuation_per_mm),
                   static_cast<float>(n), 1.0f, 0.0f};
  media.sclera = {Linear(r.sclera_reflectivity_db), PerUm(r.sclera_attenuation_per_mm), static_cast<float>(n),
                  1.0f, 0.0f};
  media.retinal_vessel = {Linear(r.vessel_reflectivity_db), PerUm(r.vessel_attenuation_per_mm),
                          static_cast<float>(n), 1.0f, 0.0f};
  media.choroid_vessel = {Linear(r.choroid_vessel_reflectivity_db), PerUm(r.choroid_attenuation_per_mm),
                          static_cast<float>(n), 1.0f, 0.0f};
  media.lumen_fluid = {Linear(v.reflectivity_db), PerUm(v.attenuation_per_mm), static_cast<float>(n), 1.0f,
                       0.0f};
  return media;
}

void BuildAScanMedia(const SceneParameters& scene, const SceneMedia& media, const AScanAnatomy& anatomy,
                     const NeedleHit& needle, AScanMedia* out) {
  out->Reset(media.air);
  if (anatomy.has_vitreous) out->Append(anatomy.vitreous_surface_um, media.vitreous);
  if (anatomy.has_retina) {
    const int layers = anatomy.layer_count;
    for (int l = 0; l < layers; ++l) out->Append(anatomy.boundary_um[l], media.layers[l]);
    out->Append(anatomy.boundary_um[layers], media.choroid);
    out->Append(anatomy.boundary_um[layers + 1], media.sclera);
    for (int v = 0; v < anatomy.vessel_count; ++v) {
      const VesselChord& chord = anatomy.vessels[v];
      out->Overlay(chord.top_um, chord.bottom_um,
                   chord.choroidal ? media.choroid_vessel : media.retinal_vessel);
    }
  }
  if (!needle.hit) return;
  const NeedleParameters& p = scene.needle;
  const double angular = p.diffuse_fraction + (1.0 - p.diffuse_fraction) *
                                                  std::pow(needle.entry_cos_incidence, p.specular_exponent);
  if (p.kind == NeedleKind::kMetal) {
    Medium metal{static_cast<float>(std::pow(10.0, p.surface_reflectivity_db / 10.0) * angular),
                 kMetalAttenuationPerUm, 1.0f, 1.0f, 0.0f};
    out->Overlay(needle.enter_um, std::numeric_limits<double>::infinity(), metal);
    return;
  }
  // Glass: outer wall, lumen (fluid, or air above the first interface), inner wall.
  const float wall_reflection = Linear(p.glass_wall_reflectivity_db);
  Medium outer_wall{0.05f * wall_reflection, 0.0f, static_cast<float>(p.glass_refractive_index),
                    static_cast<float>(p.glass_transmission), static_cast<float>(wall_reflection * angular)};
  Medium inner_wall = outer_wall;
  inner_wall.entry_reflection = static_cast<float>(kGlassInnerSurfaceShare * wall_reflection);
  Medium lumen = needle.enter_um > anatomy.first_interface_um ? media.lumen_fluid : media.air;
  lumen.entry_reflection = static_cast<float>(kGlassInnerSurfaceShare * wall_reflection);
  out->Overlay(needle.enter_um, needle.exit_um, outer_wall);
  if (needle.lumen_hit) {
    out->Overlay(needle.lumen_enter_um, needle.lumen_exit_um, lumen);
    out->Overlay(needle.lumen_exit_um, needle.exit_um, inner_wall);
  }
}

void RenderMeanProfile(const AScanMedia& media, double spacing_z_um, std::span<float> profile) {
  std::fill(profile.begin(), profile.end(), 0.0f);
  const auto intervals = media.intervals();
  const int samples = static_cast<int>(profile.size());
  double transmission = 1.0;
  // Optical depth of the current interval's top. Media above the first finite top are air (n = 1).
  double optical_um = intervals.size() > 1 ? intervals[1].top_um : 0.0;
  for (std::size_t e = 0; e < intervals.size(); ++e) {
    const MediumInterval& interval = intervals[e];
    const Medium& m = interval.medium;
    const double top_um = e == 0 ? -std::numeric_limits<double>::infinity() : interval.top_um;
    const double bottom_um =
        e + 1 < intervals.size() ? intervals[e + 1].top_um : std::numeric_limits<double>::infinity();
    const double optical_top_um = e == 0 ? -std::numeric_limits<double>::infinity() : optical_um;
    const double optical_bottom_um =
        std::isinf(bottom_um) ? std::numeric_limits<double>::infinity()
                              : (e == 0 ? bottom_um : optical_um + m.refractive_index * (bottom_um - top_um));
    if (e > 0) transmission *= m.entry_transmission;
    if (transmission < 1e-12) break;
    // Thin reflection at the top surface, split between the two nearest samples.
    if (e > 0 && m.entry_reflection > 0.0f) {
      const double position = optical_top_um / spacing_z_um;
      const int k0 = static_cast<int>(std::floor(position));
      const double w1 = position - k0;
      const double amplitude = m.entry_reflection * transmission;
      if (k0 >= 0 && k0 < samples) profile[k0] += static_cast<float>(amplitude * (1.0 - w1));
      if (k0 + 1 >= 0 && k0 + 1 < samples) profile[k0 + 1] += static_cast<float>(amplitude * w1);
    }
    // Samples inside [optical_top, optical_bottom).
    const double first = std::max(0.0, std::ceil(optical_top_um / spacing_z_um));
    const double last = std::min(static_cast<double>(samples), std::ceil(optical_bottom_um / spacing_z_um));
    if (m.backscatter > 0.0f && last > first) {
      const double step_um = spacing_z_um / m.refractive_index;  // geometric length per sample
      const double start_geometric_um =
          std::isinf(optical_top_um) ? 0.0 : (first * spacing_z_um - optical_top_um) / m.refractive_index;
      double value =
          m.backscatter * transmission * std::exp(-2.0 * m.attenuation_per_um * start_geometric_um);
      const double decay = std::exp(-2.0 * m.attenuation_per_um * step_um);
      for (int k = static_cast<int>(first); k < static_cast<int>(last) && value > 1e-6; ++k) {
        profile[k] += static_cast<float>(value);
        value *= decay;
      }
    }
    if (!std::isinf(bottom_um) && !std::isinf(top_um)) {
      transmission *= std::exp(-2.0 * m.attenuation_per_um * (bottom_um - top_um));
    }
    if (e > 0 || intervals.size() == 1) optical_um = optical_bottom_um;
    if (optical_um > samples * spacing_z_um + 1.0 && e > 0) break;
  }
}

}  // namespace ioct::sim
