#pragma once
/// @file The retinal boundaries of one B-scan as continuous surfaces (DESIGN.md steps 5 and 8, issue 12):
/// ILM, inner RPE edge and outer RPE edge (Bruch's membrane, BM), each the best path across the columns
/// of a constrained shortest-path search in the style of graph-search OCT segmentation (Chiu et al.,
/// "Automatic segmentation of seven retinal layers in SDOCT images congruent with expert manual
/// segmentation", Opt. Express 18(18), 2010; Garvin et al., IEEE TMI 28(9), 2009). The evidence is the
/// image's own axial gradient, with the B-scan network's probabilities added where given (evidence, not
/// the answer):
///   ILM:       a dark-to-bright edge with dark vitreous above it and tissue below it, topmost;
///   BM:        a bright-to-dark edge under the bright RPE band, within [min, max] retina thickness of
///              the ILM, the deeper the better up to a typical thickness;
///   RPE inner: a dark-to-bright edge within [min, max] RPE thickness above the BM, the nearer the BM the
///              better (the ellipsoid zone's rise lies just above).
/// Each path moves at most `max_slope` (optical um per lateral um) per column and pays for every um it
/// moves, so it follows steep but not jumpy boundaries. Every column gets a confidence from its edge
/// strength (in units of the image's gradient noise) and context (tissue below the ILM; a bright band above
/// the BM and signal below it: under a metal needle's top surface, which looks like an RPE, there is only
/// the noise floor; below a quarter of the columns' 90th-percentile signal the BM's confidence is 0, from half of
/// it on 1); a column below `min_confidence` is bridged by
/// linear interpolation from the confident columns beside it when the gap is at most `max_gap_um`
/// (a vessel's or the needle's shadow), marked interpolated with a lower confidence, and is missing
/// (NaN) otherwise. Lengths are in um and converted with the spacing, so the same options serve a
/// Heidelberg Spectralis B-scan (3.9 x 11 um), a RESCAN-class one (~2 x 12 um) and the simulator's
/// virtual B-scans (3.3 x 2.5 um); raw linear reflectivity is recognised and compressed first.
///
/// Frames and units: input pixels, column c, row r (rows = depth, pixel centres at integers, the upper
/// edge of row r at r - 0.5); spacings and lengths in um (optical depth along the rows).

#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "ioct/host/layer_boundaries.h"
#include "ioct/host/segmenter.h"

namespace ioct::host {

/// How the input's intensities relate to the reflectivity.
enum class IntensityScale {
  kAuto,    ///< linear when the 99.9th percentile exceeds the 90th tenfold and the 99th the median
            ///< a hundredfold (decades of range), else log
  kLinear,  ///< raw reflectivity (e.g. a Heidelberg .vol's floats): compressed as v^0.25 first
  kLog,     ///< log-compressed display values (the simulator, most B-scan exports)
};

/// Pixel pitch of a B-scan.
struct BScanSpacing {
  double row_pitch_um = 3.3;     ///< optical depth per row, (0, 100]
  double column_pitch_um = 2.5;  ///< lateral distance between columns, (0, 1000]
};

/// Options of FindLayerSurfaces. Aggregate; Validate() throws std::invalid_argument naming the field
/// and the accepted range.
struct LayerSurfaceOptions {
  IntensityScale scale = IntensityScale::kAuto;
  double lateral_smoothing_um = 15.0;  ///< Gaussian sigma across columns (speckle), [0, 200]
  double axial_smoothing_um = 3.0;     ///< Gaussian sigma along the rows, [0, 50]
  double edge_half_width_um = 4.0;     ///< the gradient is the difference over +-this, (0, 50]
  /// A boundary lies where the intensity has risen (fallen) this fraction of the way from the dark to the
  /// bright side of its edge: in log display the half-reflectivity point of a blurred edge sits above the
  /// middle of the log ramp (3 dB below the bright side); (0, 1).
  double edge_level = 0.75;
  double max_slope = 1.5;              ///< optical um per lateral um between columns, (0, 20]
  /// Path cost per um of depth change per 10 um of lateral distance, in units of a full-strength edge
  /// per 10 um; [0, 10].
  double smoothness = 0.15;
  double min_retina_um = 60.0;   ///< ILM to BM, optical, (0, max_retina_um)
  double max_retina_um = 900.0;  ///< ILM to BM, optical (the optic nerve head's cup is deep), (0, 5000]
  double min_rpe_um = 8.0;       ///< RPE inner to outer edge, (0, max_rpe_um)
  double max_rpe_um = 45.0;      ///< RPE inner to outer edge, (0, 200]
  double vitreous_window_um = 80.0;  ///< above the ILM, must be dark; (0, 1000]
  double tissue_window_um = 50.0;    ///< below the ILM, must be tissue; (0, 1000]
  double rpe_window_um = 40.0;       ///< above the BM, must be bright (the RPE complex); (0, 500]
  /// Tissue above an ILM candidate (in um of full-brightness tissue) that costs one full edge; (0, 1000].
  /// This makes the ILM the topmost rise: the rise of the RPE band has the whole retina above it.
  double tissue_above_um = 20.0;
  /// Bonus, in full edges, for a BM candidate's depth below the ILM, growing to depth_weight at
  /// typical_retina_um: the BM is the retina's deepest bright-to-dark edge (a thick bright nerve fibre
  /// layer's lower edge lies higher); [0, 10] and (0, 5000]. The RPE's inner edge gets the same bonus for
  /// nearness to the BM.
  double depth_weight = 0.6;
  double typical_retina_um = 300.0;
  /// Weight of the network's band edges against the image's own; [0, 10] (0 = image only).
  double network_weight = 1.0;
  /// Edge strength, in units of the gradient noise, at which confidence starts (0) and saturates (1);
  /// 0 <= low < high.
  double confidence_low_sigma = 3.0;
  double confidence_high_sigma = 12.0;
  double confidence_window_um = 20.0;  ///< lateral averaging of the edge strength, [0, 500]
  float min_confidence = 0.3f;         ///< a column below is bridged or missing, (0, 1]
  double max_gap_um = 400.0;           ///< widest stretch bridged by interpolation, [0, 1e4]
  /// A bridge's two ends may differ in depth by at most this slope times the gap (plus 2 rows): ends at
  /// very different depths are two different things (a needle's top surface and the retina), not one
  /// surface under a shadow; optical um per lateral um, [0, 20].
  double max_bridge_slope = 0.3;
  /// An interpolated sample's confidence: this times the weaker end's, falling linearly to half of that
  /// at a gap of max_gap_um; (0, 1].
  float interpolated_confidence = 0.6f;
  /// Columns finer than this are averaged in groups to about this pitch for the search, and each input
  /// column is read back from the two nearest groups (the lateral smoothing is wider anyway: 2x faster on
  /// the simulator's 2.5 um columns), um; 0 = never; [0, 100].
  double working_column_pitch_um = 5.0;
  void Validate() const;
};

/// What the search saw, for logs and the console.
struct LayerSurfaceSummary {
  bool linear_input = false;         ///< the input was treated as linear reflectivity
  double gradient_noise = 0.0;       ///< robust sigma of the normalised axial gradient
  int valid_columns = 0;             ///< columns with image data
  int ilm_confident = 0;             ///< columns where the ILM was seen (not interpolated)
  int rpe_confident = 0;
  int ilm_interpolated = 0;
  int rpe_interpolated = 0;
  double elapsed_ms = 0.0;
  std::string message;  ///< why nothing was found (empty image, no valid column)
};

/// Reusable buffers of FindLayerSurfaces (one per thread).
struct LayerSurfaceWorkspace {
  cv::Mat normalised, smoothed, gradient, prefix, tissue_prefix, benefit, accumulated;
  cv::Mat backtrack;
  std::vector<float> row_values;
};

/// Finds ILM, RPE inner and BM in `image` (CV_32F, rows = depth; NaN or infinite pixels are invalid;
/// any non-negative range). `column_valid` (may be null, else one entry per column, 0 = no data) marks
/// columns without data (outside the volume). `network` (may be null or have fewer than 4 maps, then
/// unused) is the B-scan network's output for this image (segmenter.h classes): its ILM and RPE band
/// edges are added to the image's own. `out` is reused, `workspace` may be null. Returns false, with `out` all
/// missing and the summary's message set, when the image is empty or has no valid column; never throws
/// except for invalid options or spacing (std::invalid_argument). Thread-compatible.
[[nodiscard]] bool FindLayerSurfaces(const cv::Mat& image, const BScanSpacing& spacing,
                                     const LayerSurfaceOptions& options, const SegmentationOutput* network,
                                     const std::vector<std::uint8_t>* column_valid, LayerBoundaries* out,
                                     LayerSurfaceSummary* summary = nullptr,
                                     LayerSurfaceWorkspace* workspace = nullptr);

}  // namespace ioct::host
