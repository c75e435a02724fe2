#include "ioct/host/bscan_needle_tip.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace ioct::host {
namespace {

// Mean of `smoothing` columns centred on `column` at `row` (valid columns only); NaN when none is valid.
float SmoothedSample(const VirtualBScan& bscan, int column, int row, int smoothing) {
  const int half = smoothing / 2;
  float sum = 0.0f;
  int count = 0;
  for (int c = std::max(column - half, 0); c <= std::min(column + half, bscan.columns() - 1); ++c) {
    if (!bscan.column_valid[static_cast<std::size_t>(c)]) continue;
    sum += bscan.image.at<float>(row, c);
    ++count;
  }
  return count > 0 ? sum / static_cast<float>(count) : std::nanf("");
}

struct Peak {
  float value = std::nanf("");
  double row = 0.0;  // subpixel (parabola through the maximum and its neighbours)
};

// Largest smoothed sample of `column` between depths z_low and z_high (um, clipped to the image).
Peak PeakInWindow(const VirtualBScan& bscan, int column, double z_low_um, double z_high_um, int smoothing) {
  Peak peak;
  if (column < 0 || column >= bscan.columns() || !bscan.column_valid[static_cast<std::size_t>(column)]) {
    return peak;
  }
  const int low = std::max(0, static_cast<int>(std::ceil(z_low_um / bscan.row_pitch_um)));
  const int high = std::min(bscan.rows() - 1, static_cast<int>(std::floor(z_high_um / bscan.row_pitch_um)));
  int best = -1;
  for (int r = low; r <= high; ++r) {
    const float v = SmoothedSample(bscan, column, r, smoothing);
    if (best < 0 || v > peak.value) {
      peak.value = v;
      best = r;
    }
  }
  if (best < 0) return peak;
  peak.row = best;
  if (best > 0 && best < bscan.rows() - 1) {
    const double a = SmoothedSample(bscan, column, best - 1, smoothing);
    const double b = peak.value;
    const double c = SmoothedSample(bscan, column, best + 1, smoothing);
    const double curvature = a - 2.0 * b + c;
    if (curvature < 0.0) peak.row += std::clamp(0.5 * (a - c) / curvature, -0.5, 0.5);
  }
  return peak;
}

// Median of scratch[0, n) (reorders it); NaN when n == 0.
double Median(std::vector<float>* values) {
  if (values->empty()) return std::nan("");
  const auto middle = values->begin() + static_cast<std::ptrdiff_t>(values->size() / 2);
  std::nth_element(values->begin(), middle, values->end());
  return *middle;
}

}  // namespace

int ConnectedComponents(const cv::Mat& probability, float threshold, std::vector<int>* labels,
                        std::vector<int>* stack) {
  if (probability.type() != CV_32F) {
    throw std::invalid_argument("ConnectedComponents: probability map of type " +
                                std::to_string(probability.type()) + "; expected CV_32F");
  }
  const int rows = probability.rows, cols = probability.cols;
  labels->assign(static_cast<std::size_t>(rows) * static_cast<std::size_t>(cols), -1);
  stack->clear();
  auto set = [&](int r, int c) { return probability.at<float>(r, c) >= threshold; };
  int count = 0;
  for (int r0 = 0; r0 < rows; ++r0) {
    for (int c0 = 0; c0 < cols; ++c0) {
      const std::size_t index0 = static_cast<std::size_t>(r0) * cols + c0;
      if ((*labels)[index0] >= 0 || !set(r0, c0)) continue;
      (*labels)[index0] = count;
      stack->push_back(static_cast<int>(index0));
      while (!stack->empty()) {
        const int index = stack->back();
        stack->pop_back();
        const int r = index / cols, c = index % cols;
        for (int dr = -1; dr <= 1; ++dr) {
          for (int dc = -1; dc <= 1; ++dc) {
            const int rr = r + dr, cc = c + dc;
            if (rr < 0 || rr >= rows || cc < 0 || cc >= cols) continue;
            const std::size_t next = static_cast<std::size_t>(rr) * cols + cc;
            if ((*labels)[next] >= 0 || !set(rr, cc)) continue;
            (*labels)[next] = count;
            stack->push_back(static_cast<int>(next));
          }
        }
      }
      ++count;
    }
  }
  return count;
}

void RidgeTipOptions::Validate() const {
  auto fail = [](const std::string& what) {
    throw std::invalid_argument("RidgeTipOptions::Validate: " + what);
  };
  if (!std::isfinite(search_ahead_um) || search_ahead_um < 0.0)
    fail("search_ahead_um = " + std::to_string(search_ahead_um) + "; expected a finite value >= 0 um");
  if (!std::isfinite(reference_length_um) || reference_length_um <= 0.0)
    fail("reference_length_um = " + std::to_string(reference_length_um) + "; expected a finite value > 0 um");
  if (!std::isfinite(window_half_height_um) || window_half_height_um <= 0.0)
    fail("window_half_height_um = " + std::to_string(window_half_height_um) +
         "; expected a finite value > 0 um");
  if (!std::isfinite(max_step_um) || max_step_um <= 0.0)
    fail("max_step_um = " + std::to_string(max_step_um) + "; expected a finite value > 0 um");
  if (!std::isfinite(smoothing_um) || smoothing_um < 0.0)
    fail("smoothing_um = " + std::to_string(smoothing_um) + "; expected a finite value >= 0 um");
  if (!(level > 0.0 && level < 1.0)) fail("level = " + std::to_string(level) + "; expected (0, 1)");
  if (!std::isfinite(end_gap_um) || end_gap_um < 0.0)
    fail("end_gap_um = " + std::to_string(end_gap_um) + "; expected a finite value >= 0 um");
}

RidgeTip RefineTipAlongRidge(const VirtualBScan& bscan, const Eigen::Vector2d& tip_sz_um,
                             const Eigen::Vector2d& direction_sz, const RidgeTipOptions& options,
                             std::vector<float>* scratch, double search_ahead_um) {
  RidgeTip result;
  result.tip_sz_um = tip_sz_um;
  const int columns = bscan.columns();
  if (columns < 2 || bscan.rows() < 3 || !(std::abs(direction_sz.x()) > 1e-9) ||
      !std::isfinite(tip_sz_um.x()) || !std::isfinite(tip_sz_um.y())) {
    return result;
  }
  const double pitch = bscan.column_pitch_um;
  const int step = direction_sz.x() > 0.0 ? 1 : -1;  // column step towards the tip
  const double slope_um = direction_sz.y() / std::abs(direction_sz.x()) * pitch;  // axis z per column step
  const double c_tip = tip_sz_um.x() / pitch;
  const int c0 = static_cast<int>(std::lround(c_tip));
  if (c0 < 0 || c0 >= columns) return result;
  auto axis_z = [&](int column) { return tip_sz_um.y() + (column - c_tip) * step * slope_um; };
  const double half = options.window_half_height_um;
  const int smoothing = 2 * static_cast<int>(std::lround(0.5 * (options.smoothing_um / pitch - 1.0))) + 1;
  const int smoothing_columns = std::max(1, smoothing);
  const int end_columns = std::max(3, static_cast<int>(std::lround(options.end_gap_um / pitch)));
  // The walk starts a little behind the network's tip (which may sit on a speckle fade).
  const int back = std::max(2, static_cast<int>(std::lround(20.0 / pitch)));
  const double max_step_um = std::max(options.max_step_um, 2.0 * bscan.row_pitch_um);

  // Needle level: the median peak over the shaft behind the tip, in the window about the axis.
  const int reference = std::max(1, static_cast<int>(std::lround(options.reference_length_um / pitch)));
  scratch->clear();
  double ridge_z = std::nan("");
  for (int m = 0; m <= reference; ++m) {
    const int c = c0 - step * m;
    const Peak peak = PeakInWindow(bscan, c, axis_z(c) - half, axis_z(c) + half, smoothing_columns);
    if (!std::isfinite(peak.value)) continue;
    scratch->push_back(peak.value);
    if (!std::isfinite(ridge_z)) ridge_z = peak.row * bscan.row_pitch_um;  // the column nearest the tip
  }
  if (scratch->size() < 3) return result;
  result.needle_level = Median(scratch);

  // Background: the same window beyond the search range, or above the needle where that is outside.
  const int ahead = static_cast<int>(std::lround(std::max(options.search_ahead_um, search_ahead_um) / pitch));
  scratch->clear();
  for (int m = ahead + smoothing_columns; m <= ahead + smoothing_columns + reference; ++m) {
    const int c = c0 + step * m;
    const Peak peak = PeakInWindow(bscan, c, axis_z(c) - half, axis_z(c) + half, smoothing_columns);
    if (std::isfinite(peak.value)) scratch->push_back(peak.value);
  }
  if (scratch->size() < 3) {
    scratch->clear();
    for (int m = 0; m <= reference; ++m) {
      const int c = c0 - step * m;
      const Peak peak =
          PeakInWindow(bscan, c, axis_z(c) - 3.0 * half, axis_z(c) - 1.5 * half, smoothing_columns);
      if (std::isfinite(peak.value)) scratch->push_back(peak.value);
    }
  }
  if (scratch->size() < 3) return result;
  result.background_level = Median(scratch);
  if (!(result.needle_level > result.background_level)) return result;
  const double threshold =
      result.background_level + options.level * (result.needle_level - result.background_level);

  // Follow the ridge forwards: depth within max_step of the axis-slope prediction (the whole window in
  // the first column).
  double last_s = tip_sz_um.x(), last_z = ridge_z, last_value = std::nan("");
  int misses = 0, last_m = -back - 1;
  bool started = false;
  for (int m = -back; m <= ahead; ++m) {
    const int c = c0 + step * m;
    const double expected = started ? ridge_z + slope_um : axis_z(c);
    const double reach = started ? max_step_um : half;
    const Peak peak = PeakInWindow(bscan, c, expected - reach, expected + reach, smoothing_columns);
    if (!std::isfinite(peak.value)) {
      if (!started) continue;
      break;  // outside the B-scan or an invalid column
    }
    started = true;
    if (peak.value >= threshold) {
      ridge_z = peak.row * bscan.row_pitch_um;
      last_s = c * pitch;
      last_z = ridge_z;
      last_value = peak.value;
      last_m = m;
      misses = 0;
    } else {
      ridge_z = expected;
      if (last_m >= -back && m == last_m + 1 && last_value > peak.value) {
        // Subpixel: where the peak crosses the threshold between the last bright and the next column.
        last_s += step * pitch * std::clamp((last_value - threshold) / (last_value - peak.value), 0.0, 1.0);
      }
      if (++misses >= end_columns) break;
    }
  }
  if (last_m < 0) return result;  // the ridge does not reach the network's tip: keep it
  result.refined = true;
  result.columns_followed = last_m;
  result.tip_sz_um = {last_s, last_z};
  return result;
}

}  // namespace ioct::host
