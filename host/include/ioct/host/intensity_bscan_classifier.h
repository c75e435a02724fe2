#pragma once
/// @file A classical (non-learned) B-scan classifier behind the Segmenter interface, with the B-scan
/// network's classes {background, needle, ILM band, RPE band}. A baseline for the pipeline and the
/// demo while the trained network does not find the needle: it uses the image formation of a metal
/// needle and of the retina in OCT instead of training data.
///   needle: a thin bright run of rows (the needle's specular top surface, at most
///           `max_needle_thickness_um`) followed by a shadow (the metal blocks the beam: mean
///           intensity below `shadow_level` over the next rows);
///   ILM:    the first row below any needle where the intensity rises above `tissue_level` and stays
///           there on average over the next rows (the top of the retina's bright band);
///   RPE:    the deepest run of rows within `retina_search_um` below the ILM brighter than
///           `rpe_fraction` of the brightest row there (the bright band at the bottom of the retina).
/// Output maps are at the input resolution (scale 1), hard 0/1 probabilities.
///
/// Frames and units: input rows are depth samples (row pitch given in the options, optical um),
/// columns positions along the B-scan. Intensities in [0, 1].

#include <memory>

#include "ioct/host/segmenter.h"

namespace ioct::host {

/// Options. Aggregate; Validate() throws std::invalid_argument naming the field and the range.
struct IntensityBScanOptions {
  double row_pitch_um = 3.3;       ///< optical depth per row, (0, 100]
  float needle_level = 0.6f;       ///< needle surface (tissue bands reach it too: the shadow decides), (0, 1]
  float shadow_level = 0.15f;      ///< mean below the needle surface, (0, 1)
  double shadow_depth_um = 150.0;  ///< extent of the shadow test below the surface, (0, 2000]
  /// The specular surface is thin: a longer bright run (e.g. the RPE over the choroid) is no needle, (0,
  /// 1000].
  double max_needle_thickness_um = 40.0;
  float tissue_level = 0.3f;        ///< ILM rise, (0, 1)
  double tissue_depth_um = 60.0;    ///< the band must stay bright on average over this, (0, 1000]
  double band_thickness_um = 10.0;  ///< thickness of the ILM band written to the map, (0, 100]
  double retina_search_um = 600.0;  ///< RPE search below the ILM (optical), (0, 3000]
  float rpe_fraction = 0.6f;        ///< of the brightest row in the search window, (0, 1)
  void Validate() const;
};

/// Builds the classifier. Throws std::invalid_argument for invalid options.
std::unique_ptr<Segmenter> MakeIntensityBScanClassifier(const IntensityBScanOptions& options = {});

/// The name that selects this classifier wherever a B-scan model file is accepted (`--bscan-model`).
inline constexpr const char* kClassicalBScanModel = "classical";

/// The B-scan classes' source: model_path == kClassicalBScanModel -> this classifier (the other fields
/// unused), otherwise MakeSegmenter(options) (a trained network; throws as it does).
std::unique_ptr<Segmenter> MakeBScanClasses(const SegmenterOptions& options);

}  // namespace ioct::host
