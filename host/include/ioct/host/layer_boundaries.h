#pragma once
/// @file ILM and RPE boundaries per column from the B-scan network's probability maps (DESIGN.md step 5):
/// the ILM is the upper edge of the ILM band, the RPE's inner edge the upper and its outer edge (the
/// one comparable to a device's Bruch's membrane line) the lower edge of the RPE band.
///
/// Frames and units: pixels of the network's input image (a B-scan or virtual B-scan): column c, row r,
/// pixel centres at integers, so the upper edge of row r is r - 0.5. NaN where a layer is not found.

#include <cstdint>
#include <vector>

#include "ioct/host/segmenter.h"

namespace ioct::host {

/// Class indices of the B-scan network (segmenter.h): background, needle, ILM band, RPE.
inline constexpr int kBScanClassNeedle = 1;
inline constexpr int kBScanClassIlm = 2;
inline constexpr int kBScanClassRpe = 3;

/// Boundaries per input column, rows in input pixels (continuous); NaN where not found.
struct LayerBoundaries {
  std::vector<float> ilm_px;        ///< upper edge of the ILM band
  std::vector<float> rpe_inner_px;  ///< upper edge of the RPE band
  std::vector<float> rpe_outer_px;  ///< lower edge of the RPE band (compare with Bruch's membrane)
  /// Per column, in [0, 1]: how strongly the image shows the boundary there (0 where missing). The RPE's
  /// confidence covers both of its edges.
  std::vector<float> ilm_confidence;
  std::vector<float> rpe_confidence;
  /// Per column, 1 where the boundary was bridged across a shadow or a weak stretch from its neighbours
  /// (in the slice or the neighbouring slices) rather than seen.
  std::vector<std::uint8_t> ilm_interpolated;
  std::vector<std::uint8_t> rpe_interpolated;

  std::size_t column_count() const { return ilm_px.size(); }
  /// Sets `columns` columns, all missing (NaN, confidence 0, not interpolated).
  void Reset(std::size_t columns);
};

/// Options of ExtractLayerBoundaries. Aggregate; Validate() throws std::invalid_argument.
struct LayerBoundaryOptions {
  float min_probability = 0.5f;  ///< a pixel belongs to a band at or above this; accepted (0, 1]
  /// A band must be at least this many consecutive network pixels thick in a column; accepted >= 1.
  int min_band_pixels = 1;
  void Validate() const;
};

/// Extracts boundaries for an input image of `input_columns` x `input_rows` from `output` (a B-scan
/// network result with at least 4 classes). Each input column reads the nearest network column; the
/// ILM is the first qualifying ILM run from the top, the RPE the last qualifying RPE run below the ILM
/// (or anywhere when no ILM). `out` is reused. Returns false (out all NaN) when `output` has fewer than
/// 4 maps or empty maps. Found samples get confidence 1, none is interpolated. Throws only on invalid
/// options. (The planner's layers come from FindLayerSurfaces in layer_surfaces.h, which uses these maps
/// as evidence; this reading of the bands alone is the pose stage's test for tissue in the slice.)
[[nodiscard]] bool ExtractLayerBoundaries(const SegmentationOutput& output, int input_columns, int input_rows,
                                          const LayerBoundaryOptions& options, LayerBoundaries* out);

}  // namespace ioct::host
