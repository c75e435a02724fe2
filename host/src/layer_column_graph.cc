#include "layer_column_graph.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace ioct::host::layer_internal {

// Best path through `benefit` (rows x columns): row r_c in [low[c], high[c]] per column, |r_c - r_{c-1}|
// <= max_step, maximising sum of column_weight * benefit - step_cost * |step|. A dynamic programme over
// the columns (the shortest path of the column graph).
void BestPath(const cv::Mat& benefit, const std::vector<int>& low, const std::vector<int>& high, int max_step,
              float column_weight, float step_cost, cv::Mat* accumulated, cv::Mat* backtrack,
              std::vector<int>* path) {
  constexpr float kMinusInfinity = -std::numeric_limits<float>::infinity();
  const int rows = benefit.rows;
  const int columns = benefit.cols;
  (*accumulated).create(rows, columns, CV_32F);
  (*backtrack).create(rows, columns, CV_32S);
  (*accumulated).setTo(kMinusInfinity);
  for (int r = low[0]; r <= high[0]; ++r) {
    (*accumulated).at<float>(r, 0) = column_weight * benefit.at<float>(r, 0);
  }
  for (int c = 1; c < columns; ++c) {
    for (int r = low[static_cast<std::size_t>(c)]; r <= high[static_cast<std::size_t>(c)]; ++r) {
      float best = kMinusInfinity;
      int from = -1;
      const int p0 = std::max(r - max_step, low[static_cast<std::size_t>(c - 1)]);
      const int p1 = std::min(r + max_step, high[static_cast<std::size_t>(c - 1)]);
      for (int p = p0; p <= p1; ++p) {
        const float value =
            (*accumulated).at<float>(p, c - 1) - step_cost * static_cast<float>(std::abs(r - p));
        if (value > best) {
          best = value;
          from = p;
        }
      }
      if (from < 0) {  // ranges that do not overlap within the slope: join the nearest row
        from = std::clamp(r, low[static_cast<std::size_t>(c - 1)], high[static_cast<std::size_t>(c - 1)]);
        best = (*accumulated).at<float>(from, c - 1) - step_cost * static_cast<float>(std::abs(r - from));
      }
      (*accumulated).at<float>(r, c) = best + column_weight * benefit.at<float>(r, c);
      (*backtrack).at<int>(r, c) = from;
    }
  }
  path->assign(static_cast<std::size_t>(columns), 0);
  int r_end = low.back();
  for (int r = low.back(); r <= high.back(); ++r) {
    if ((*accumulated).at<float>(r, columns - 1) > (*accumulated).at<float>(r_end, columns - 1)) r_end = r;
  }
  (*path)[static_cast<std::size_t>(columns - 1)] = r_end;
  for (int c = columns - 1; c > 0; --c) {
    (*path)[static_cast<std::size_t>(c - 1)] = (*backtrack).at<int>((*path)[static_cast<std::size_t>(c)], c);
  }
}

// Row of the extremum of sign * gradient near row r of column c, to a fraction of a row (parabola through
// the three samples around the larger neighbour pair).
float SubRowPeak(const cv::Mat& gradient, int r, int c, float sign) {
  const int rows = gradient.rows;
  // The path's row may sit beside the extremum: step to the larger neighbour first.
  for (int step = 0; step < 2; ++step) {
    const float here = sign * gradient.at<float>(r, c);
    const float up = r > 0 ? sign * gradient.at<float>(r - 1, c) : -1e30f;
    const float down = r + 1 < rows ? sign * gradient.at<float>(r + 1, c) : -1e30f;
    if (up > here && up >= down) {
      --r;
    } else if (down > here) {
      ++r;
    } else {
      break;
    }
  }
  if (r <= 0 || r + 1 >= rows) return static_cast<float>(r);
  const float a = sign * gradient.at<float>(r - 1, c);
  const float b = sign * gradient.at<float>(r, c);
  const float d = sign * gradient.at<float>(r + 1, c);
  const float curvature = a - 2.0f * b + d;
  if (!(curvature < 0.0f)) return static_cast<float>(r);
  return static_cast<float>(r) + std::clamp(0.5f * (a - d) / curvature, -0.5f, 0.5f);
}

// Where column c of `smoothed` crosses the level edge_level of the way from the dark to the bright side
// of the edge near row `peak` (a fraction of a row; sign +1 for a rise with depth, -1 for a fall), searched
// within +-span rows. Falls back to `peak` where the column has no clear two levels.
float LevelCrossing(const cv::Mat& smoothed, float peak, int c, float sign, int span, float edge_level) {
  const int rows = smoothed.rows;
  const int centre = std::clamp(static_cast<int>(std::lround(peak)), 0, rows - 1);
  const int top = std::max(centre - span, 0);
  const int bottom = std::min(centre + span, rows - 1);
  float dark = std::numeric_limits<float>::infinity(), bright = -dark;
  // For a rise the dark side is above, for a fall below.
  for (int r = top; r <= bottom; ++r) {
    const float v = smoothed.at<float>(r, c);
    const bool dark_side = sign > 0.0f ? r <= centre : r >= centre;
    if (dark_side) dark = std::min(dark, v);
    if (!dark_side || r == centre) bright = std::max(bright, v);
  }
  if (!(bright > dark)) return peak;
  const float level = dark + edge_level * (bright - dark);
  // Walk from the dark side's extreme row towards the bright side to the first crossing.
  if (sign > 0.0f) {
    for (int r = top; r < bottom; ++r) {
      const float a = smoothed.at<float>(r, c), b = smoothed.at<float>(r + 1, c);
      if (a < level && b >= level && r + 1 >= centre - 1)
        return static_cast<float>(r) + (level - a) / (b - a);
    }
  } else {
    for (int r = bottom; r > top; --r) {
      const float a = smoothed.at<float>(r, c), b = smoothed.at<float>(r - 1, c);
      if (a < level && b >= level && r - 1 <= centre + 1)
        return static_cast<float>(r) - (level - a) / (b - a);
    }
  }
  return peak;
}

// Lateral box mean of `values` over +-half columns.
std::vector<float> BoxMean(const std::vector<float>& values, int half) {
  std::vector<float> out(values.size(), 0.0f);
  const int n = static_cast<int>(values.size());
  for (int c = 0; c < n; ++c) {
    double sum = 0.0;
    int count = 0;
    for (int d = std::max(0, c - half); d <= std::min(n - 1, c + half); ++d) {
      sum += values[static_cast<std::size_t>(d)];
      ++count;
    }
    out[static_cast<std::size_t>(c)] = static_cast<float>(sum / std::max(count, 1));
  }
  return out;
}

GapResult KeepOrBridge(const std::vector<float>& rows_px, const std::vector<float>& confidence,
                       const BridgeOptions& options, int max_gap_columns, float max_bridge_rows_per_column,
                       std::vector<float>* out_px, std::vector<float>* out_confidence,
                       std::vector<std::uint8_t>* out_interpolated) {
  GapResult result;
  const int n = static_cast<int>(rows_px.size());
  auto seen = [&](int c) { return confidence[static_cast<std::size_t>(c)] >= options.min_confidence; };
  for (int c = 0; c < n;) {
    if (seen(c)) {
      (*out_px)[static_cast<std::size_t>(c)] = rows_px[static_cast<std::size_t>(c)];
      (*out_confidence)[static_cast<std::size_t>(c)] = confidence[static_cast<std::size_t>(c)];
      ++result.confident;
      ++c;
      continue;
    }
    int end = c;
    while (end < n && !seen(end)) ++end;  // [c, end) not seen
    const int gap = end - c;
    const float a = c > 0 ? rows_px[static_cast<std::size_t>(c - 1)] : 0.0f;
    const float b = end < n ? rows_px[static_cast<std::size_t>(end)] : 0.0f;
    // A bridge joins the two sides of one surface: ends at very different depths are two different things
    // (the needle's top surface on one side, the retina on the other).
    const bool same_surface =
        std::abs(b - a) <= max_bridge_rows_per_column * static_cast<float>(gap + 1) + 2.0f;
    if (c > 0 && end < n && gap <= max_gap_columns && same_surface) {
      const float ends =
          std::min(confidence[static_cast<std::size_t>(c - 1)], confidence[static_cast<std::size_t>(end)]);
      const float fall =
          1.0f - 0.5f * static_cast<float>(gap) / static_cast<float>(std::max(max_gap_columns, 1));
      for (int d = c; d < end; ++d) {
        const float t = static_cast<float>(d - c + 1) / static_cast<float>(gap + 1);
        (*out_px)[static_cast<std::size_t>(d)] = a + t * (b - a);
        (*out_confidence)[static_cast<std::size_t>(d)] = options.interpolated_confidence * ends * fall;
        (*out_interpolated)[static_cast<std::size_t>(d)] = 1;
        ++result.interpolated;
      }
    }
    c = end;
  }
  return result;
}

}  // namespace ioct::host::layer_internal
