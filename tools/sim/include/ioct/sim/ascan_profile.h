#pragma once
/// @file The mean (speckle-free) intensity profile of one A-scan: the media the ray crosses (air,
/// vitreous, retinal layers, vessels, choroid, sclera, needle), each with a backscatter coefficient, an
/// attenuation coefficient and a refractive index, walked top-down in optical path length.
///
/// Frames and units: media are placed by GEOMETRIC depth (um, V); the profile is sampled in OPTICAL
/// depth, sample k at k * spacing_z_um. Intensities are linear, relative to the mean noise floor
/// (10^(dB/10)). Attenuation (Beer-Lambert, intensity) is applied for the round trip: exp(-2 mu L).

#include <array>
#include <span>

#include "ioct/sim/needle_geometry.h"
#include "ioct/sim/scene_parameters.h"
#include "ioct/sim/tissue_model.h"

namespace ioct::sim {

/// One medium: backscatter (linear, per sample), attenuation and refractive index.
struct Medium {
  float backscatter = 0.0f;
  float attenuation_per_um = 0.0f;
  float refractive_index = 1.0f;
  float entry_transmission = 1.0f;  ///< intensity factor applied once when the ray enters it
  float entry_reflection = 0.0f;    ///< thin reflection at its top surface (linear, in sample units)
};

/// A medium from `top_um` (geometric) down to the next interval's top.
struct MediumInterval {
  double top_um = 0.0;
  Medium medium;
};

/// The media under one A-scan, sorted by top. Fixed capacity: no allocation per A-scan.
class AScanMedia {
 public:
  static constexpr int kCapacity = 48;

  /// Starts with one medium from -infinity.
  void Reset(const Medium& first);
  /// Appends a medium from top_um down; precondition: top_um >= the last top (checked).
  void Append(double top_um, const Medium& medium);
  /// Replaces whatever lies in [top_um, bottom_um) by `medium`; below bottom_um the previous media
  /// resume. A medium without entry reflection/transmission resumes there.
  void Overlay(double top_um, double bottom_um, const Medium& medium);
  std::span<const MediumInterval> intervals() const {
    return {intervals_.data(), static_cast<std::size_t>(count_)};
  }

 private:
  std::array<MediumInterval, kCapacity> intervals_;
  int count_ = 0;
};

/// Media of a scene, precomputed once per render (linear units).
struct SceneMedia {
  Medium air;
  Medium vitreous;
  std::array<Medium, 16> layers;
  Medium choroid;
  Medium sclera;
  Medium retinal_vessel;
  Medium choroid_vessel;
  Medium lumen_fluid;
  int rpe_layer = 0;  ///< index of the retinal_pigment_epithelium layer (the last one if not named)
};

/// Linear media of `scene` (validated).
SceneMedia MakeSceneMedia(const SceneParameters& scene);

/// Builds the media along the A-scan from its anatomy and needle crossing.
void BuildAScanMedia(const SceneParameters& scene, const SceneMedia& media, const AScanAnatomy& anatomy,
                     const NeedleHit& needle, AScanMedia* out);

/// Fills profile[k] (k = 0 .. profile.size()-1) with the mean intensity at optical depth k * spacing_z_um.
void RenderMeanProfile(const AScanMedia& media, double spacing_z_um, std::span<float> profile);

}  // namespace ioct::sim
