#pragma once
// The column graph of the layer-surface search (layer_surfaces.cc): the best path of one boundary across
// the columns, its position to a fraction of a row, and the keeping or bridging of the columns where it
// was not seen. Private to host/src.
//
// Frames and units: image rows and columns (rows = depth, pixel centres at integers).

#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

namespace ioct::host::layer_internal {

/// Best path through `benefit` (CV_32F, rows x columns): row r_c in [low[c], high[c]] per column,
/// |r_c - r_{c-1}| <= max_step, maximising sum of column_weight * benefit - step_cost * |step| (a dynamic
/// programme over the columns: the shortest path of the column graph). `accumulated` and `backtrack` are
/// reused buffers.
void BestPath(const cv::Mat& benefit, const std::vector<int>& low, const std::vector<int>& high, int max_step,
              float column_weight, float step_cost, cv::Mat* accumulated, cv::Mat* backtrack,
              std::vector<int>* path);

/// Row of the extremum of sign * gradient near row r of column c, to a fraction of a row.
float SubRowPeak(const cv::Mat& gradient, int r, int c, float sign);

/// Where column c of `smoothed` crosses edge_level of the way from the dark to the bright side of the
/// edge near row `peak` (sign +1 for a rise with depth, -1 for a fall), within +-span rows; `peak` where
/// the column shows no two levels.
float LevelCrossing(const cv::Mat& smoothed, float peak, int c, float sign, int span, float edge_level);

/// Lateral box mean of `values` over +-half columns.
std::vector<float> BoxMean(const std::vector<float>& values, int half);

/// What KeepOrBridge needs of LayerSurfaceOptions.
struct BridgeOptions {
  float min_confidence = 0.3f;
  float interpolated_confidence = 0.6f;
};

/// Columns kept and bridged by KeepOrBridge.
struct GapResult {
  int confident = 0;
  int interpolated = 0;
};

/// Keeps the columns of `rows_px` whose confidence reaches options.min_confidence, bridges runs of at most
/// `max_gap_columns` other columns between two kept ones whose depths differ by at most
/// max_bridge_rows_per_column x (gap + 1) + 2 rows (linearly, marked interpolated, with a lower
/// confidence), and leaves the rest as they are in the outputs (missing).
GapResult KeepOrBridge(const std::vector<float>& rows_px, const std::vector<float>& confidence,
                       const BridgeOptions& options, int max_gap_columns, float max_bridge_rows_per_column,
                       std::vector<float>* out_px, std::vector<float>* out_confidence,
                       std::vector<std::uint8_t>* out_interpolated);

}  // namespace ioct::host::layer_internal
