#include "ioct/host/layer_boundaries.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace ioct::host {

void LayerBoundaryOptions::Validate() const {
  if (!(min_probability > 0.0f && min_probability <= 1.0f)) {
    throw std::invalid_argument("LayerBoundaryOptions::Validate: min_probability = " +
                                std::to_string(min_probability) + "; expected (0, 1]");
  }
  if (min_band_pixels < 1) {
    throw std::invalid_argument("LayerBoundaryOptions::Validate: min_band_pixels = " +
                                std::to_string(min_band_pixels) + "; expected >= 1");
  }
}

void LayerBoundaries::Reset(std::size_t columns) {
  constexpr float kNan = std::numeric_limits<float>::quiet_NaN();
  ilm_px.assign(columns, kNan);
  rpe_inner_px.assign(columns, kNan);
  rpe_outer_px.assign(columns, kNan);
  ilm_confidence.assign(columns, 0.0f);
  rpe_confidence.assign(columns, 0.0f);
  ilm_interpolated.assign(columns, 0);
  rpe_interpolated.assign(columns, 0);
}

bool ExtractLayerBoundaries(const SegmentationOutput& output, int input_columns, int input_rows,
                            const LayerBoundaryOptions& options, LayerBoundaries* out) {
  options.Validate();
  out->Reset(static_cast<std::size_t>(std::max(input_columns, 0)));
  if (output.probability.size() < 4 || input_rows < 1) return false;
  const cv::Mat& ilm = output.probability[kBScanClassIlm];
  const cv::Mat& rpe = output.probability[kBScanClassRpe];
  if (ilm.empty() || rpe.empty() || ilm.size() != rpe.size() || ilm.type() != CV_32F ||
      rpe.type() != CV_32F) {
    return false;
  }
  const int net_rows = ilm.rows;
  const int net_cols = ilm.cols;
  // Upper edge of network row v in input pixel coordinates (pixel centres at integers).
  auto top_edge = [&](int v) { return static_cast<float>(v * output.scale_y - 0.5); };
  for (int c = 0; c < input_columns; ++c) {
    const int u =
        std::clamp(static_cast<int>(std::lround((c + 0.5) / output.scale_x - 0.5)), 0, net_cols - 1);
    int ilm_row = -1;
    for (int v = 0, run = 0; v < net_rows; ++v) {
      run = ilm.at<float>(v, u) >= options.min_probability ? run + 1 : 0;
      if (run == options.min_band_pixels) {
        ilm_row = v - run + 1;
        break;
      }
    }
    int rpe_first = -1, rpe_last = -1;
    for (int v = std::max(ilm_row, 0), run = 0, start = 0; v < net_rows; ++v) {
      if (rpe.at<float>(v, u) >= options.min_probability) {
        if (run == 0) start = v;
        ++run;
        if (run >= options.min_band_pixels) {
          if (rpe_first < 0 || start > rpe_last + 1) rpe_first = start;  // a new run replaces an older one
          rpe_last = v;
        }
      } else {
        run = 0;
      }
    }
    if (ilm_row >= 0) {
      out->ilm_px[static_cast<std::size_t>(c)] = top_edge(ilm_row);
      out->ilm_confidence[static_cast<std::size_t>(c)] = 1.0f;
    }
    if (rpe_first >= 0) {
      out->rpe_confidence[static_cast<std::size_t>(c)] = 1.0f;
      out->rpe_inner_px[static_cast<std::size_t>(c)] = top_edge(rpe_first);
      out->rpe_outer_px[static_cast<std::size_t>(c)] = top_edge(rpe_last + 1);
    }
  }
  return true;
}

}  // namespace ioct::host
