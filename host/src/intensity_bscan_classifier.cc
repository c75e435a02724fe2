#include "ioct/host/intensity_bscan_classifier.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <vector>

namespace ioct::host {

namespace {

class IntensityBScanClassifier final : public Segmenter {
 public:
  explicit IntensityBScanClassifier(const IntensityBScanOptions& options) : options_(options) {
    options_.Validate();
  }

  SegmentStatus Segment(const cv::Mat& image, SegmentationOutput* output) override {
    if (image.empty() || image.type() != CV_32F)
      return {false, "IntensityBScanClassifier: expected a CV_32F image"};
    const int rows = image.rows, cols = image.cols;
    output->probability.resize(4);
    for (auto& map : output->probability) {
      map.create(rows, cols, CV_32F);
      map.setTo(0.0f);
    }
    output->scale_x = 1.0;
    output->scale_y = 1.0;
    const auto rows_of = [&](double um) {
      return std::max(1, static_cast<int>(std::lround(um / options_.row_pitch_um)));
    };
    const int shadow_rows = rows_of(options_.shadow_depth_um);
    const int tissue_rows = rows_of(options_.tissue_depth_um);
    const int band_rows = rows_of(options_.band_thickness_um);
    const int search_rows = rows_of(options_.retina_search_um);
    const int max_needle_rows = rows_of(options_.max_needle_thickness_um);
    column_.resize(static_cast<std::size_t>(rows));
    prefix_.resize(static_cast<std::size_t>(rows) + 1);
    for (int c = 0; c < cols; ++c) {
      // Column, lightly smoothed over 3 rows, and its prefix sums for window means.
      for (int r = 0; r < rows; ++r) {
        const float above = image.at<float>(std::max(0, r - 1), c);
        const float below = image.at<float>(std::min(rows - 1, r + 1), c);
        column_[static_cast<std::size_t>(r)] = (above + image.at<float>(r, c) + below) / 3.0f;
      }
      prefix_[0] = 0.0;
      for (int r = 0; r < rows; ++r)
        prefix_[static_cast<std::size_t>(r) + 1] = prefix_[r] + column_[static_cast<std::size_t>(r)];
      const auto mean = [&](int from, int to) {  // rows [from, to)
        from = std::clamp(from, 0, rows);
        to = std::clamp(to, 0, rows);
        return to > from ? (prefix_[static_cast<std::size_t>(to)] - prefix_[static_cast<std::size_t>(from)]) /
                               (to - from)
                         : 0.0;
      };
      int search_from = 0;
      // Needle: saturated run followed by a shadow.
      for (int r = 0; r < rows; ++r) {
        if (image.at<float>(r, c) < options_.needle_level) continue;
        int end = r;
        while (end + 1 < rows && image.at<float>(end + 1, c) >= 0.5f * options_.needle_level) ++end;
        const int gap = band_rows;  // skip the surface's blur before testing the shadow
        if (end - r + 1 > max_needle_rows) {
          r = end;
          continue;
        }
        if (end + gap + shadow_rows <= rows &&
            mean(end + gap, end + gap + shadow_rows) < options_.shadow_level) {
          for (int k = r; k <= end; ++k) output->probability[1].at<float>(k, c) = 1.0f;
          search_from = end + gap + shadow_rows;  // tissue under a shadow is not visible
          break;
        }
        r = end;
      }
      // ILM: first sustained rise above the tissue level (below a needle, if any).
      int ilm = -1;
      for (int r = search_from; r + tissue_rows < rows; ++r) {
        if (column_[static_cast<std::size_t>(r)] >= options_.tissue_level &&
            mean(r, r + tissue_rows) >= 0.5 * options_.tissue_level &&
            output->probability[1].at<float>(r, c) == 0.0f) {
          ilm = r;
          break;
        }
      }
      if (ilm >= 0) {
        for (int k = ilm; k < std::min(rows, ilm + band_rows); ++k)
          output->probability[2].at<float>(k, c) = 1.0f;
        // RPE: deepest bright run in the search window below the ILM.
        const int from = ilm + band_rows, to = std::min(rows, ilm + search_rows);
        float brightest = 0.0f;
        for (int r = from; r < to; ++r) brightest = std::max(brightest, column_[static_cast<std::size_t>(r)]);
        const float level = options_.rpe_fraction * brightest;
        int bottom = -1;
        for (int r = to - 1; r >= from; --r) {
          if (column_[static_cast<std::size_t>(r)] >= level) {
            bottom = r;
            break;
          }
        }
        if (bottom >= 0 && brightest >= options_.tissue_level) {
          int top = bottom;
          while (top - 1 >= from && column_[static_cast<std::size_t>(top - 1)] >= level) --top;
          for (int k = top; k <= bottom; ++k) output->probability[3].at<float>(k, c) = 1.0f;
        }
      }
    }
    // Background: whatever no other class took.
    cv::Mat taken = output->probability[1] + output->probability[2] + output->probability[3];
    output->probability[0] = 1.0f - cv::min(taken, 1.0f);
    return {};
  }
  int class_count() const override { return 4; }
  cv::Size input_size() const override { return {0, 0}; }
  std::string description() const override { return "intensity-bscan-classifier/cpu"; }

 private:
  IntensityBScanOptions options_;
  std::vector<float> column_;
  std::vector<double> prefix_;
};

}  // namespace

void IntensityBScanOptions::Validate() const {
  auto check = [](const char* name, double value, double low, double high, bool high_open) {
    if (!std::isfinite(value) || value <= low || (high_open ? value >= high : value > high)) {
      std::ostringstream out;
      out << "IntensityBScanOptions::Validate: " << name << " = " << value << "; expected (" << low << ", "
          << high << (high_open ? ")" : "]");
      throw std::invalid_argument(out.str());
    }
  };
  check("row_pitch_um", row_pitch_um, 0.0, 100.0, false);
  check("needle_level", needle_level, 0.0, 1.0, false);
  check("shadow_level", shadow_level, 0.0, 1.0, true);
  check("shadow_depth_um", shadow_depth_um, 0.0, 2000.0, false);
  check("max_needle_thickness_um", max_needle_thickness_um, 0.0, 1000.0, false);
  check("tissue_level", tissue_level, 0.0, 1.0, true);
  check("tissue_depth_um", tissue_depth_um, 0.0, 1000.0, false);
  check("band_thickness_um", band_thickness_um, 0.0, 100.0, false);
  check("retina_search_um", retina_search_um, 0.0, 3000.0, false);
  check("rpe_fraction", rpe_fraction, 0.0, 1.0, true);
}

std::unique_ptr<Segmenter> MakeIntensityBScanClassifier(const IntensityBScanOptions& options) {
  return std::make_unique<IntensityBScanClassifier>(options);
}

std::unique_ptr<Segmenter> MakeBScanClasses(const SegmenterOptions& options) {
  if (options.model_path == kClassicalBScanModel) return MakeIntensityBScanClassifier();
  return MakeSegmenter(options);
}

}  // namespace ioct::host
