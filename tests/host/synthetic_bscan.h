#pragma once
// A synthetic retinal B-scan with known boundaries, for the layer-surface tests and benchmark. Independent
// of tools/sim: a layered reflectivity model per column (vitreous, nerve fibre layer, a dark and a bright
// inner band, the outer nuclear layer, the ellipsoid zone, the RPE, the choroid), exponential speckle,
// an additive noise floor, and either log display (dB to [0, 1]) or raw linear reflectivity. Shadows
// (a vessel's or a metal needle's) attenuate everything below their depth in a run of columns.
//
// Frames and units: rows = depth, row r covering depths [(r - 0.5), (r + 0.5)) * pitch; columns lateral;
// depths in um, optical.

#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <opencv2/core.hpp>
#include <random>
#include <vector>

namespace ioct::host::testing {

struct SyntheticShadow {
  int first_column = 0;
  int last_column = -1;      ///< inclusive; empty when < first_column
  double depth_um = 0.0;     ///< everything deeper is attenuated
  double attenuation_db = 25.0;
  bool needle_surface = false;  ///< draw a bright specular line at depth_um (a metal needle's top)
};

struct SyntheticBScanSpec {
  int rows = 400;
  int columns = 300;
  double row_pitch_um = 3.3;
  double column_pitch_um = 10.0;
  /// ILM depth per column (um); the default is a gentle curve.
  std::function<double(int)> ilm_um = [](int c) { return 300.0 + 0.002 * (c - 150.0) * (c - 150.0); };
  double retina_um = 250.0;   ///< ILM to BM
  double rpe_um = 24.0;       ///< RPE inner to outer edge
  bool linear = false;        ///< raw reflectivity instead of log display
  double speckle_looks = 2.0; ///< gamma speckle with this many looks (1 = exponential)
  std::vector<SyntheticShadow> shadows;
  std::vector<int> blank_columns;  ///< columns with no data (NaN)
  std::uint64_t seed = 1;
};

struct SyntheticBScanTruth {
  /// Continuous rows of the boundaries: row r's centre lies at depth r * pitch, so a boundary at depth z
  /// is at row z / pitch (the upper edge of the first row below it).
  std::vector<float> ilm_px, rpe_inner_px, bm_px;
};

// Reflectivity (dB above the noise floor) of depth z in a column with the given boundaries.
inline double SyntheticReflectivityDb(double z, double ilm, double bm, double rpe) {
  if (z < ilm) return 0.0;            // vitreous: noise only
  const double d = z - ilm;
  const double retina = bm - ilm;
  if (z >= bm) return std::max(18.0 - 0.08 * (z - bm), 4.0);  // choroid, fading
  if (z >= bm - rpe) return 30.0;      // RPE
  if (z >= bm - rpe - 12.0) return 20.0;  // outer segments
  if (z >= bm - rpe - 22.0) return 28.0;  // ellipsoid zone
  if (d < 0.18 * retina) return 26.0;  // nerve fibre layer
  if (d < 0.35 * retina) return 14.0;  // ganglion / plexiform
  if (d < 0.5 * retina) return 10.0;   // inner nuclear
  if (d < 0.6 * retina) return 16.0;   // outer plexiform
  return 8.0;                          // outer nuclear
}

inline cv::Mat RenderSyntheticBScan(const SyntheticBScanSpec& spec, SyntheticBScanTruth* truth) {
  cv::Mat image(spec.rows, spec.columns, CV_32F);
  std::mt19937_64 random(spec.seed);
  std::gamma_distribution<double> speckle(spec.speckle_looks, 1.0 / spec.speckle_looks);
  truth->ilm_px.assign(static_cast<std::size_t>(spec.columns), 0.0f);
  truth->rpe_inner_px = truth->ilm_px;
  truth->bm_px = truth->ilm_px;
  for (int c = 0; c < spec.columns; ++c) {
    const double ilm = spec.ilm_um(c);
    const double bm = ilm + spec.retina_um;
    const auto cc = static_cast<std::size_t>(c);
    truth->ilm_px[cc] = static_cast<float>(ilm / spec.row_pitch_um);
    truth->rpe_inner_px[cc] = static_cast<float>((bm - spec.rpe_um) / spec.row_pitch_um);
    truth->bm_px[cc] = static_cast<float>(bm / spec.row_pitch_um);
    for (int r = 0; r < spec.rows; ++r) {
      // The pixel covers [r - 0.5, r + 0.5) rows: average the model over 4 sub-samples.
      double linear = 0.0;
      for (int q = 0; q < 4; ++q) {
        const double z = (r - 0.5 + (q + 0.5) / 4.0) * spec.row_pitch_um;
        double db = SyntheticReflectivityDb(z, ilm, bm, spec.rpe_um);
        for (const SyntheticShadow& shadow : spec.shadows) {
          if (c < shadow.first_column || c > shadow.last_column) continue;
          if (shadow.needle_surface && std::abs(z - shadow.depth_um) < spec.row_pitch_um) db = 40.0;
          else if (z > shadow.depth_um) db -= shadow.attenuation_db;
        }
        linear += std::pow(10.0, std::max(db, 0.0) / 10.0) / 4.0;
      }
      const double value = (linear - 1.0) * speckle(random) + 1.0 * speckle(random);  // signal + noise floor
      image.at<float>(r, c) = spec.linear ? static_cast<float>(value / 1000.0)
                                          : static_cast<float>(std::clamp(10.0 * std::log10(std::max(value, 1e-3)) / 45.0 + 0.2, 0.0, 1.0));
    }
  }
  for (const int c : spec.blank_columns) image.col(c).setTo(std::numeric_limits<float>::quiet_NaN());
  return image;
}

}  // namespace ioct::host::testing
