#include "ioct/host/layer_surfaces.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>

#include "layer_column_graph.h"
#include "option_range.h"

namespace ioct::host {

using namespace layer_internal;

namespace {

constexpr float kNan = std::numeric_limits<float>::quiet_NaN();

// Quantile q in [0, 1] of `values` (reordered).
float Quantile(std::vector<float>* values, double q) {
  if (values->empty()) return 0.0f;
  const auto at =
      static_cast<std::ptrdiff_t>(std::clamp(q, 0.0, 1.0) * static_cast<double>(values->size() - 1));
  std::nth_element(values->begin(), values->begin() + at, values->end());
  return (*values)[static_cast<std::size_t>(at)];
}

// Every `stride`-th finite pixel of `image`, at most ~30k (plenty for the quantiles used).
void SampleFinite(const cv::Mat& image, std::vector<float>* out) {
  out->clear();
  const std::size_t total = image.total();
  const std::size_t stride = std::max<std::size_t>(1, total / 30000);
  const auto* data = image.ptr<float>(0);
  for (std::size_t n = 0; n < total; n += stride) {
    if (std::isfinite(data[n])) out->push_back(data[n]);
  }
}

// prefix(r, c) = sum over rows r' < r of clamp(image(r', c) - offset, 0, 1); prefix has rows + 1 rows.
void ColumnPrefixSums(const cv::Mat& image, float offset, cv::Mat* prefix) {
  prefix->create(image.rows + 1, image.cols, CV_32F);
  prefix->row(0).setTo(0.0f);
  for (int r = 0; r < image.rows; ++r) {
    const float* in = image.ptr<float>(r);
    const float* previous = prefix->ptr<float>(r);
    float* out = prefix->ptr<float>(r + 1);
    for (int c = 0; c < image.cols; ++c) out[c] = previous[c] + std::clamp(in[c] - offset, 0.0f, 1.0f);
  }
}

// Mean of the clamped, normalised image over rows [r0, r1) of column c from the column-wise prefix sums
// (prefix has rows + 1 rows); 0 for an empty range.
float WindowMean(const cv::Mat& prefix, int c, int r0, int r1) {
  const int rows = prefix.rows - 1;
  r0 = std::clamp(r0, 0, rows);
  r1 = std::clamp(r1, 0, rows);
  if (r1 <= r0) return 0.0f;
  return (prefix.at<float>(r1, c) - prefix.at<float>(r0, c)) / static_cast<float>(r1 - r0);
}

// The network's probability map `klass` at the input's size, or an empty Mat.
cv::Mat NetworkMap(const SegmentationOutput* network, int klass, cv::Size size) {
  if (network == nullptr || network->probability.size() < 4) return {};
  const cv::Mat& map = network->probability[static_cast<std::size_t>(klass)];
  if (map.empty() || map.type() != CV_32F) return {};
  cv::Mat resized;
  cv::resize(map, resized, size, 0.0, 0.0, cv::INTER_LINEAR);
  return resized;
}

}  // namespace

void LayerSurfaceOptions::Validate() const {
  auto check = [](const char* name, double value, double low, double high, bool low_open) {
    options_internal::CheckOptionRange("LayerSurfaceOptions::Validate", name, value, low, high, low_open);
  };
  check("lateral_smoothing_um", lateral_smoothing_um, 0.0, 200.0, false);
  check("axial_smoothing_um", axial_smoothing_um, 0.0, 50.0, false);
  check("edge_half_width_um", edge_half_width_um, 0.0, 50.0, true);
  check("max_slope", max_slope, 0.0, 20.0, true);
  check("smoothness", smoothness, 0.0, 10.0, false);
  check("max_retina_um", max_retina_um, 0.0, 5000.0, true);
  check("min_retina_um", min_retina_um, 0.0, max_retina_um, true);
  check("max_rpe_um", max_rpe_um, 0.0, 200.0, true);
  check("min_rpe_um", min_rpe_um, 0.0, max_rpe_um, true);
  if (!(min_retina_um < max_retina_um) || !(min_rpe_um < max_rpe_um)) {
    throw std::invalid_argument(
        "LayerSurfaceOptions::Validate: min_retina_um < max_retina_um and min_rpe_um < "
        "max_rpe_um are required");
  }
  check("vitreous_window_um", vitreous_window_um, 0.0, 1000.0, true);
  check("tissue_window_um", tissue_window_um, 0.0, 1000.0, true);
  check("rpe_window_um", rpe_window_um, 0.0, 500.0, true);
  check("tissue_above_um", tissue_above_um, 0.0, 1000.0, true);
  check("depth_weight", depth_weight, 0.0, 10.0, false);
  check("typical_retina_um", typical_retina_um, 0.0, 5000.0, true);
  check("edge_level", edge_level, 0.0, 0.999, true);
  check("network_weight", network_weight, 0.0, 10.0, false);
  check("confidence_low_sigma", confidence_low_sigma, 0.0, 1e3, false);
  check("confidence_high_sigma", confidence_high_sigma, confidence_low_sigma, 1e3, true);
  check("confidence_window_um", confidence_window_um, 0.0, 500.0, false);
  check("min_confidence", min_confidence, 0.0, 1.0, true);
  check("max_gap_um", max_gap_um, 0.0, 1e4, false);
  check("max_bridge_slope", max_bridge_slope, 0.0, 20.0, false);
  check("interpolated_confidence", interpolated_confidence, 0.0, 1.0, true);
  check("working_column_pitch_um", working_column_pitch_um, 0.0, 100.0, false);
}

bool FindLayerSurfaces(const cv::Mat& image, const BScanSpacing& spacing, const LayerSurfaceOptions& options,
                       const SegmentationOutput* network, const std::vector<std::uint8_t>* column_valid,
                       LayerBoundaries* out, LayerSurfaceSummary* summary, LayerSurfaceWorkspace* workspace) {
  options.Validate();
  if (!(std::isfinite(spacing.row_pitch_um) && spacing.row_pitch_um > 0.0 && spacing.row_pitch_um <= 100.0) ||
      !(std::isfinite(spacing.column_pitch_um) && spacing.column_pitch_um > 0.0 &&
        spacing.column_pitch_um <= 1000.0)) {
    std::ostringstream text;
    text << "FindLayerSurfaces: spacing " << spacing.row_pitch_um << " x " << spacing.column_pitch_um
         << " um (row x column); expected (0, 100] x (0, 1000]";
    throw std::invalid_argument(text.str());
  }
  const auto start = std::chrono::steady_clock::now();
  LayerSurfaceSummary local;
  LayerSurfaceSummary& s = summary != nullptr ? *summary : local;
  s = {};
  LayerSurfaceWorkspace local_workspace;
  LayerSurfaceWorkspace& w = workspace != nullptr ? *workspace : local_workspace;
  const int rows = image.rows;
  const int columns = image.cols;
  out->Reset(static_cast<std::size_t>(std::max(columns, 0)));
  auto finish = [&](bool ok, const std::string& why) {
    s.message = why;
    s.elapsed_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    return ok;
  };
  if (image.empty() || image.type() != CV_32F || rows < 8) {
    return finish(false, "FindLayerSurfaces: need a CV_32F image with at least 8 rows");
  }
  if (column_valid != nullptr && column_valid->size() != static_cast<std::size_t>(columns)) {
    return finish(false, "FindLayerSurfaces: column_valid has " + std::to_string(column_valid->size()) +
                             " entries for " + std::to_string(columns) + " columns");
  }
  // Fine lateral pitch: search on columns averaged to about working_column_pitch_um (the lateral smoothing
  // is wider anyway), then read every input column from the two nearest averaged ones.
  const int group =
      options.working_column_pitch_um > 0.0
          ? static_cast<int>(std::floor(options.working_column_pitch_um / spacing.column_pitch_um))
          : 1;
  if (group > 1 && columns >= 2 * group) {
    const int reduced_columns = (columns + group - 1) / group;
    cv::Mat reduced(rows, reduced_columns, CV_32F);
    std::vector<std::uint8_t> reduced_valid(static_cast<std::size_t>(reduced_columns), 1);
    for (int u = 0; u < reduced_columns; ++u) {
      const int c0 = u * group, c1 = std::min(c0 + group, columns);
      int valid_count = 0;
      for (int c = c0; c < c1; ++c)
        valid_count += (column_valid == nullptr || (*column_valid)[static_cast<std::size_t>(c)] != 0) ? 1 : 0;
      reduced_valid[static_cast<std::size_t>(u)] = valid_count * 2 > c1 - c0 ? 1 : 0;
    }
    for (int r = 0; r < rows; ++r) {
      const float* in = image.ptr<float>(r);
      float* o = reduced.ptr<float>(r);
      for (int u = 0; u < reduced_columns; ++u) {
        const int c0 = u * group, c1 = std::min(c0 + group, columns);
        float sum = 0.0f;
        int n = 0;
        for (int c = c0; c < c1; ++c) {
          if (std::isfinite(in[c]) &&
              (column_valid == nullptr || (*column_valid)[static_cast<std::size_t>(c)] != 0)) {
            sum += in[c];
            ++n;
          }
        }
        o[u] = n > 0 ? sum / static_cast<float>(n) : kNan;
      }
    }
    LayerSurfaceOptions at_working_pitch = options;
    at_working_pitch.working_column_pitch_um = 0.0;
    LayerBoundaries coarse;
    const bool ok = FindLayerSurfaces(reduced, {spacing.row_pitch_um, spacing.column_pitch_um * group},
                                      at_working_pitch, network, &reduced_valid, &coarse, &s, &w);
    if (!ok) return finish(false, s.message);
    s.valid_columns = s.ilm_confident = s.rpe_confident = s.ilm_interpolated = s.rpe_interpolated = 0;
    const float centre = 0.5f * static_cast<float>(group - 1);
    for (int c = 0; c < columns; ++c) {
      const auto cc = static_cast<std::size_t>(c);
      if (column_valid != nullptr && (*column_valid)[cc] == 0) continue;
      ++s.valid_columns;
      const float t = std::clamp((static_cast<float>(c) - centre) / static_cast<float>(group), 0.0f,
                                 static_cast<float>(reduced_columns - 1));
      const auto u0 = static_cast<std::size_t>(std::floor(t));
      const std::size_t u1 = std::min(u0 + 1, static_cast<std::size_t>(reduced_columns - 1));
      const float f = t - static_cast<float>(u0);
      const std::size_t nearest = f < 0.5f ? u0 : u1;
      auto read = [&](const std::vector<float>& from, std::vector<float>* to) {
        (*to)[cc] = std::isfinite(from[u0]) && std::isfinite(from[u1]) ? from[u0] + f * (from[u1] - from[u0])
                                                                       : from[nearest];
      };
      read(coarse.ilm_px, &out->ilm_px);
      read(coarse.rpe_inner_px, &out->rpe_inner_px);
      read(coarse.rpe_outer_px, &out->rpe_outer_px);
      out->ilm_confidence[cc] = std::isfinite(out->ilm_px[cc]) ? coarse.ilm_confidence[nearest] : 0.0f;
      out->rpe_confidence[cc] = std::isfinite(out->rpe_outer_px[cc]) ? coarse.rpe_confidence[nearest] : 0.0f;
      out->ilm_interpolated[cc] = coarse.ilm_interpolated[nearest];
      out->rpe_interpolated[cc] = coarse.rpe_interpolated[nearest];
      if (std::isfinite(out->ilm_px[cc]))
        (out->ilm_interpolated[cc] ? s.ilm_interpolated : s.ilm_confident)++;
      if (std::isfinite(out->rpe_outer_px[cc]))
        (out->rpe_interpolated[cc] ? s.rpe_interpolated : s.rpe_confident)++;
    }
    return finish(true, "");
  }
  const cv::Mat input = image.isContinuous() ? image : image.clone();

  // 1. Intensities to a display scale: background ~0, the brightest layers ~1.
  std::vector<float>& sample = w.row_values;  // reused for every quantile below
  SampleFinite(input, &sample);
  if (sample.empty()) return finish(false, "FindLayerSurfaces: no finite pixel");
  const float q50 = Quantile(&sample, 0.50);
  const float q90 = Quantile(&sample, 0.90);
  const float q99 = Quantile(&sample, 0.99);
  const float q999 = Quantile(&sample, 0.999);
  // Linear reflectivity spans decades: its tail is heavy at both the 99th and the 99.9th percentile. A log
  // display is heavy at the 99.9th at most (a saturated needle over a dark background).
  const bool heavy_tail = q999 > 10.0f * std::max(q90, 0.0f) && q99 > 100.0f * std::max(q50, 0.0f);
  s.linear_input = options.scale == IntensityScale::kLinear ||
                   (options.scale == IntensityScale::kAuto && q999 > 0.0f && heavy_tail);
  w.normalised.create(rows, columns, CV_32F);
  std::vector<std::uint8_t> valid(static_cast<std::size_t>(columns), 1);
  {
    const float top = std::max(q999, 1e-30f);
    for (int r = 0; r < rows; ++r) {
      const float* in = input.ptr<float>(r);
      float* o = w.normalised.ptr<float>(r);
      for (int c = 0; c < columns; ++c) {
        const float v = in[c];
        if (!std::isfinite(v)) {
          o[c] = kNan;
        } else {
          o[c] = s.linear_input ? std::pow(std::max(v, 0.0f) / top, 0.25f) : v;
        }
      }
    }
    SampleFinite(w.normalised, &sample);
    const float background = Quantile(&sample, 0.25);
    const float bright = Quantile(&sample, 0.99);
    const float scale = bright > background ? 1.0f / (bright - background) : 1.0f;
    std::vector<int> finite(static_cast<std::size_t>(columns), 0);
    for (int r = 0; r < rows; ++r) {
      const float* o = w.normalised.ptr<float>(r);
      for (int c = 0; c < columns; ++c) finite[static_cast<std::size_t>(c)] += std::isfinite(o[c]) ? 1 : 0;
    }
    for (int c = 0; c < columns; ++c) {
      const bool data = finite[static_cast<std::size_t>(c)] * 2 >= rows &&
                        (column_valid == nullptr || (*column_valid)[static_cast<std::size_t>(c)] != 0);
      valid[static_cast<std::size_t>(c)] = data ? 1 : 0;
      s.valid_columns += data ? 1 : 0;
    }
    for (int r = 0; r < rows; ++r) {
      float* o = w.normalised.ptr<float>(r);
      for (int c = 0; c < columns; ++c) {
        o[c] = (std::isfinite(o[c]) && valid[static_cast<std::size_t>(c)] != 0) ? (o[c] - background) * scale
                                                                                : 0.0f;
      }
    }
  }
  if (s.valid_columns == 0) return finish(false, "FindLayerSurfaces: no column with image data");

  // 2. Smoothing (speckle) and the axial gradient, in units of its own robust noise.
  const double sigma_x = options.lateral_smoothing_um / spacing.column_pitch_um;
  const double sigma_z = options.axial_smoothing_um / spacing.row_pitch_um;
  const int kx = sigma_x >= 0.3 ? 2 * static_cast<int>(std::ceil(3.0 * sigma_x)) + 1 : 1;
  const int kz = sigma_z >= 0.3 ? 2 * static_cast<int>(std::ceil(3.0 * sigma_z)) + 1 : 1;
  cv::GaussianBlur(w.normalised, w.smoothed, cv::Size(kx, kz), std::max(sigma_x, 0.01),
                   std::max(sigma_z, 0.01), cv::BORDER_REPLICATE);
  const int h = std::max(1, static_cast<int>(std::lround(options.edge_half_width_um / spacing.row_pitch_um)));
  w.gradient.create(rows, columns, CV_32F);
  for (int r = 0; r < rows; ++r) {
    const float* below = w.smoothed.ptr<float>(std::min(r + h, rows - 1));
    const float* above = w.smoothed.ptr<float>(std::max(r - h, 0));
    float* g = w.gradient.ptr<float>(r);
    for (int c = 0; c < columns; ++c) g[c] = below[c] - above[c];
  }
  SampleFinite(w.gradient, &sample);
  const float median = Quantile(&sample, 0.5);
  for (float& v : sample) v = std::abs(v - median);
  const float noise = std::max(1.4826f * Quantile(&sample, 0.5), 1e-6f);
  s.gradient_noise = noise;
  // Column-wise prefix sums of the smoothed image clamped to [0, 1], for the window means, and of the
  // tissue above the vitreous's level (what lies above an ILM candidate must not be tissue).
  constexpr float kTissueLevel = 0.2f;
  ColumnPrefixSums(w.smoothed, 0.0f, &w.prefix);
  ColumnPrefixSums(w.smoothed, kTissueLevel, &w.tissue_prefix);
  // The ILM's penalty counts the tissue above row r - gap (in um of full-brightness tissue, in units of
  // options.tissue_above_um, at most 2).
  const int gap = std::max(2, h + 1);
  // Edge strength in [0, 1): z / (z + high / 2), z = gradient / noise (2/3 at the confidence's high end).
  const float half = static_cast<float>(0.5 * options.confidence_high_sigma);
  auto strength = [&](float z) { return z > 0.0f ? z / (z + half) : 0.0f; };
  const cv::Mat ilm_map = NetworkMap(network, kBScanClassIlm, input.size());
  const cv::Mat rpe_map = NetworkMap(network, kBScanClassRpe, input.size());
  const float network_weight = static_cast<float>(options.network_weight);
  auto network_edge = [&](const cv::Mat& map, int r, int c, float sign) {
    if (map.empty() || network_weight == 0.0f) return 0.0f;
    const float edge = map.at<float>(std::min(r + h, rows - 1), c) - map.at<float>(std::max(r - h, 0), c);
    return network_weight * std::max(sign * edge, 0.0f);
  };
  auto um_rows = [&](double um) {
    return std::max(1, static_cast<int>(std::lround(um / spacing.row_pitch_um)));
  };
  const int vitreous_rows = um_rows(options.vitreous_window_um);
  const int tissue_rows = um_rows(options.tissue_window_um);
  const int rpe_rows = um_rows(options.rpe_window_um);
  // The tissue below an ILM is looked for past the first 10 um: a thin specular line (a needle's top
  // surface, with its shadow below) is no tissue.
  const int skip_rows = std::max(2, um_rows(10.0));
  const int max_step = std::max(
      1, static_cast<int>(std::ceil(options.max_slope * spacing.column_pitch_um / spacing.row_pitch_um)));
  const float column_weight = static_cast<float>(spacing.column_pitch_um / 10.0);
  const float step_cost = static_cast<float>(options.smoothness * spacing.row_pitch_um / 10.0);
  const int confidence_half =
      static_cast<int>(std::lround(options.confidence_window_um / spacing.column_pitch_um));
  const int max_gap_columns = static_cast<int>(std::floor(options.max_gap_um / spacing.column_pitch_um));
  const auto max_bridge_rows_per_column =
      static_cast<float>(options.max_bridge_slope * spacing.column_pitch_um / spacing.row_pitch_um);
  auto confidence_of = [&](float z) {
    return static_cast<float>(std::clamp(
        (z - options.confidence_low_sigma) / (options.confidence_high_sigma - options.confidence_low_sigma),
        0.0, 1.0));
  };
  w.benefit.create(rows, columns, CV_32F);
  std::vector<int> low(static_cast<std::size_t>(columns), 0);
  std::vector<int> high(static_cast<std::size_t>(columns), rows - 1);

  // 3. ILM: a rise with dark vitreous above and tissue below. (The network's needle class is not used as a
  // veto: the classical classifier marks retina as needle around an inserted needle, which hid the ILM in
  // the whole slice; a needle's top surface fails the tissue-below test by itself.)
  const float row_pitch = static_cast<float>(spacing.row_pitch_um);
  const float tissue_above_unit = static_cast<float>(options.tissue_above_um);
  for (int r = 0; r < rows; ++r) {
    const float* g = w.gradient.ptr<float>(r);
    float* b = w.benefit.ptr<float>(r);
    // Window means as differences of prefix rows: below [r + skip, r + skip + tissue), above [r - vitreous,
    // r - 1).
    const int b0 = std::min(r + skip_rows, rows), b1 = std::min(r + skip_rows + tissue_rows, rows);
    const int a0 = std::max(r - vitreous_rows, 0), a1 = std::max(r - 1, 0);
    const float* below0 = w.prefix.ptr<float>(b0);
    const float* below1 = w.prefix.ptr<float>(b1);
    const float* above0 = w.prefix.ptr<float>(a0);
    const float* above1 = w.prefix.ptr<float>(a1);
    const float* tissue = w.tissue_prefix.ptr<float>(std::clamp(r - gap, 0, rows));
    const float below_n = b1 > b0 ? 1.0f / static_cast<float>(b1 - b0) : 0.0f;
    const float above_n = a1 > a0 ? 1.0f / static_cast<float>(a1 - a0) : 0.0f;
    for (int c = 0; c < columns; ++c) {
      if (valid[static_cast<std::size_t>(c)] == 0) {
        b[c] = 0.0f;
        continue;
      }
      const float context = (below1[c] - below0[c]) * below_n - (above1[c] - above0[c]) * above_n;
      const float above = std::min(tissue[c] * row_pitch / tissue_above_unit, 2.0f);
      b[c] = strength(g[c] / noise) + context - above + network_edge(ilm_map, r, c, 1.0f);
    }
  }
  std::vector<int> ilm_path;
  BestPath(w.benefit, low, high, max_step, column_weight, step_cost, &w.accumulated, &w.backtrack, &ilm_path);
  std::vector<float> ilm_z(static_cast<std::size_t>(columns), 0.0f);
  std::vector<float> ilm_contrast(static_cast<std::size_t>(columns), 0.0f);
  for (int c = 0; c < columns; ++c) {
    const int r = ilm_path[static_cast<std::size_t>(c)];
    ilm_z[static_cast<std::size_t>(c)] = w.gradient.at<float>(r, c) / noise;
    ilm_contrast[static_cast<std::size_t>(c)] =
        WindowMean(w.prefix, c, r + skip_rows, r + skip_rows + tissue_rows) -
        WindowMean(w.prefix, c, r - vitreous_rows, r - 1);
  }

  // 4. BM: a fall under the bright RPE band, within the retina's thickness of the ILM path.
  const int min_retina_rows = um_rows(options.min_retina_um);
  const int max_retina_rows = um_rows(options.max_retina_um);
  for (int c = 0; c < columns; ++c) {
    const int r = ilm_path[static_cast<std::size_t>(c)];
    low[static_cast<std::size_t>(c)] = std::min(r + min_retina_rows, rows - 1);
    high[static_cast<std::size_t>(c)] = std::min(r + max_retina_rows, rows - 1);
  }
  // The BM is the retina's deepest such edge: a bonus for depth below the ILM up to a typical thickness.
  const float depth_weight = static_cast<float>(options.depth_weight);
  const float typical_rows = static_cast<float>(options.typical_retina_um / spacing.row_pitch_um);
  // (Only the rows each column's path may visit are filled.)
  for (int c = 0; c < columns; ++c) {
    const auto cc = static_cast<std::size_t>(c);
    for (int r = low[cc]; r <= high[cc]; ++r) {
      const float depth = std::clamp(static_cast<float>(r - ilm_path[cc]) / typical_rows, 0.0f, 1.0f);
      w.benefit.at<float>(r, c) = valid[cc] == 0
                                      ? 0.0f
                                      : strength(-w.gradient.at<float>(r, c) / noise) +
                                            WindowMean(w.prefix, c, r - rpe_rows, r) + depth_weight * depth +
                                            network_edge(rpe_map, r, c, -1.0f);
    }
  }
  std::vector<int> bm_path;
  BestPath(w.benefit, low, high, max_step, column_weight, step_cost, &w.accumulated, &w.backtrack, &bm_path);

  // 5. RPE inner edge: a rise within the RPE's thickness above the BM.
  const int min_rpe_rows = um_rows(options.min_rpe_um);
  const int max_rpe_rows = um_rows(options.max_rpe_um);
  for (int c = 0; c < columns; ++c) {
    const int r = bm_path[static_cast<std::size_t>(c)];
    low[static_cast<std::size_t>(c)] = std::max(r - max_rpe_rows, 0);
    high[static_cast<std::size_t>(c)] = std::max(r - min_rpe_rows, 0);
  }
  for (int c = 0; c < columns; ++c) {
    const auto cc = static_cast<std::size_t>(c);
    for (int r = low[cc]; r <= high[cc]; ++r) {
      // The rise nearest the BM: the ellipsoid zone's stronger rise lies a little higher.
      const float near = 1.0f - static_cast<float>(bm_path[cc] - r) / static_cast<float>(max_rpe_rows);
      w.benefit.at<float>(r, c) = valid[cc] == 0
                                      ? 0.0f
                                      : strength(w.gradient.at<float>(r, c) / noise) + depth_weight * near +
                                            network_edge(rpe_map, r, c, 1.0f);
    }
  }
  std::vector<int> inner_path;
  BestPath(w.benefit, low, high, max_step, column_weight, step_cost, &w.accumulated, &w.backtrack,
           &inner_path);

  // 6. Confidence per column, then keep, bridge or drop.
  std::vector<float> bm_z(static_cast<std::size_t>(columns), 0.0f);
  std::vector<float> bm_band(static_cast<std::size_t>(columns), 0.0f);
  // Below a BM lies the choroid; below a metal needle's top surface (bright, then a fall, like the RPE)
  // only the noise floor: the signal over 100 um below, against its 90th percentile over the columns. (As a
  // term of the path's benefit this made the path jump at vessel shadows on the real scans.)
  std::vector<float> bm_below(static_cast<std::size_t>(columns), 0.0f);
  const int below_rows = um_rows(100.0);
  for (int c = 0; c < columns; ++c) {
    const int r = bm_path[static_cast<std::size_t>(c)];
    bm_z[static_cast<std::size_t>(c)] = -w.gradient.at<float>(r, c) / noise;
    bm_band[static_cast<std::size_t>(c)] = WindowMean(w.prefix, c, r - rpe_rows, r);
    bm_below[static_cast<std::size_t>(c)] =
        WindowMean(w.prefix, c, r + skip_rows, r + skip_rows + below_rows);
  }
  sample.clear();
  for (int c = 0; c < columns; ++c) {
    if (valid[static_cast<std::size_t>(c)] != 0) sample.push_back(bm_below[static_cast<std::size_t>(c)]);
  }
  // (The 90th percentile: in a slice along an inserted needle most columns can lie in its shadow.)
  const float typical_below = std::max(Quantile(&sample, 0.9), 1e-3f);
  const std::vector<float> bm_below_mean = BoxMean(bm_below, confidence_half);
  const std::vector<float> ilm_z_mean = BoxMean(ilm_z, confidence_half);
  const std::vector<float> ilm_contrast_mean = BoxMean(ilm_contrast, confidence_half);
  const std::vector<float> bm_z_mean = BoxMean(bm_z, confidence_half);
  const std::vector<float> bm_band_mean = BoxMean(bm_band, confidence_half);
  std::vector<float> ilm_confidence(static_cast<std::size_t>(columns), 0.0f);
  std::vector<float> rpe_confidence(static_cast<std::size_t>(columns), 0.0f);
  std::vector<float> ilm_px(static_cast<std::size_t>(columns)), bm_px(ilm_px), inner_px(ilm_px);
  const int span = 2 * h + 1;
  for (std::size_t c = 0; c < static_cast<std::size_t>(columns); ++c) {
    // Tissue below and dark vitreous above make an ILM; a bright band above makes a BM.
    const float ilm_context = std::clamp(ilm_contrast_mean[c] / 0.15f, 0.0f, 1.0f);
    const float bm_context = std::clamp(bm_band_mean[c] / 0.3f, 0.0f, 1.0f) *
                             std::clamp((bm_below_mean[c] / typical_below - 0.25f) / 0.25f, 0.0f, 1.0f);
    ilm_confidence[c] = valid[c] != 0 ? confidence_of(ilm_z_mean[c]) * ilm_context : 0.0f;
    rpe_confidence[c] = valid[c] != 0 ? confidence_of(bm_z_mean[c]) * bm_context : 0.0f;
    // Edge positions: the gradient's extremum, to a fraction of a row, lies on the boundary (a step whose
    // first bright row is r0 peaks at r0 - 0.5, the band's upper edge).
    // Then the crossing of edge_level between the two sides (log display moves the steepest point of a
    // blurred edge towards its dark side).
    const int ci = static_cast<int>(c);
    const float level = static_cast<float>(options.edge_level);
    ilm_px[c] =
        LevelCrossing(w.smoothed, SubRowPeak(w.gradient, ilm_path[c], ci, 1.0f), ci, 1.0f, span, level);
    bm_px[c] =
        LevelCrossing(w.smoothed, SubRowPeak(w.gradient, bm_path[c], ci, -1.0f), ci, -1.0f, span, level);
    inner_px[c] =
        LevelCrossing(w.smoothed, SubRowPeak(w.gradient, inner_path[c], ci, 1.0f), ci, 1.0f, span, level);
  }
  const BridgeOptions bridge{options.min_confidence, options.interpolated_confidence};
  const GapResult ilm =
      KeepOrBridge(ilm_px, ilm_confidence, bridge, max_gap_columns, max_bridge_rows_per_column, &out->ilm_px,
                   &out->ilm_confidence, &out->ilm_interpolated);
  const GapResult rpe =
      KeepOrBridge(bm_px, rpe_confidence, bridge, max_gap_columns, max_bridge_rows_per_column,
                   &out->rpe_outer_px, &out->rpe_confidence, &out->rpe_interpolated);
  std::vector<float> unused_confidence(static_cast<std::size_t>(columns), 0.0f);
  std::vector<std::uint8_t> unused_flag(static_cast<std::size_t>(columns), 0);
  (void)KeepOrBridge(inner_px, rpe_confidence, bridge, max_gap_columns, max_bridge_rows_per_column,
                     &out->rpe_inner_px, &unused_confidence, &unused_flag);
  s.ilm_confident = ilm.confident;
  s.ilm_interpolated = ilm.interpolated;
  s.rpe_confident = rpe.confident;
  s.rpe_interpolated = rpe.interpolated;
  return finish(true, "");
}

}  // namespace ioct::host
