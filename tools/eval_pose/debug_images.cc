#include "debug_images.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace ioct::eval {
namespace {

// Nearest-pixel value of a CV_32F map at a continuous position (pixel centres at integers); 0 outside.
float At(const cv::Mat& map, double x, double y) {
  const int u = static_cast<int>(std::lround(x));
  const int v = static_cast<int>(std::lround(y));
  if (map.empty() || u < 0 || v < 0 || u >= map.cols || v >= map.rows) return 0.0f;
  return map.at<float>(v, u);
}

// Network map value at an input pixel position (inverse of SegmentationOutput::InputFromNetwork).
float NetworkAt(const host::SegmentationOutput& output, int map_index, double x, double y) {
  if (static_cast<int>(output.probability.size()) <= map_index) return 0.0f;
  return At(output.probability[static_cast<std::size_t>(map_index)], (x + 0.5) / output.scale_x - 0.5,
            (y + 0.5) / output.scale_y - 0.5);
}

// Grey image scaled so that [low, high] of `image` spans 0..255, with `needle` probability added to red.
cv::Vec3b Shade(float grey01, float needle) {
  const double g = 255.0 * std::clamp(grey01, 0.0f, 1.0f);
  const double p = std::clamp(needle, 0.0f, 1.0f);
  return {static_cast<unsigned char>(g * (1.0 - 0.6 * p)), static_cast<unsigned char>(g * (1.0 - 0.6 * p)),
          static_cast<unsigned char>(std::min(255.0, g * (1.0 - 0.6 * p) + 255.0 * 0.6 * p))};
}

void MinMax(const cv::Mat& image, double* low, double* high) {
  cv::minMaxLoc(image, low, high);
  if (!(*high > *low)) *high = *low + 1.0;
}

bool Write(const std::string& path, const cv::Mat& image, std::string* error) {
  try {
    if (cv::imwrite(path, image)) return true;
  } catch (const cv::Exception& e) {
    *error = path + ": " + e.what();
    return false;
  }
  *error = path + ": cv::imwrite failed";
  return false;
}

}  // namespace

bool WritePoseDebugImages(const host::NeedlePoseEstimator& estimator, const host::VolumeGeometry& g,
                          const host::NeedlePose& pose, const std::string& prefix,
                          const DebugImageOptions& options, std::string* error) {
  const cv::Scalar kGreen(0, 255, 0), kBlue(255, 128, 0), kYellow(0, 255, 255);

  // The 3-D tip fit's footprint (needle_tip_fit.h): examined A-scans dark grey, footprint A-scans coloured
  // by their top surface's depth (blue shallow .. red deep over the footprint's range), the tips as above.
  const host::NeedleTipFitScratch& maps = estimator.tip_fit_maps();
  if (pose.summary.tip_fit != "off" && maps.box_ni > 0 && maps.box_nj > 0 &&
      maps.region.size() == static_cast<std::size_t>(maps.box_ni) * maps.box_nj) {
    const int scale_i = std::max(
        1, static_cast<int>(std::lround(4.0 * g.spacing_x_um / std::min(g.spacing_x_um, g.spacing_y_um))));
    const int scale_j = std::max(
        1, static_cast<int>(std::lround(4.0 * g.spacing_y_um / std::min(g.spacing_x_um, g.spacing_y_um))));
    const int cell_i = std::max(1, std::min(scale_i, 2400 / std::max(maps.box_ni, 1)));
    const int cell_j = std::max(1, std::min(scale_j, 2400 / std::max(maps.box_nj, 1)));
    float low = std::numeric_limits<float>::infinity(), high = -low;
    for (std::size_t c = 0; c < maps.region.size(); ++c) {
      if (!maps.region[c] || std::isnan(maps.top_um[c])) continue;
      low = std::min(low, maps.top_um[c]), high = std::max(high, maps.top_um[c]);
    }
    cv::Mat image(maps.box_nj * cell_j, maps.box_ni * cell_i, CV_8UC3, cv::Scalar(0, 0, 0));
    for (int j = 0; j < maps.box_nj; ++j) {
      for (int i = 0; i < maps.box_ni; ++i) {
        const std::size_t c = static_cast<std::size_t>(j) * maps.box_ni + i;
        cv::Scalar colour(0, 0, 0);
        if (maps.region[c] && !std::isnan(maps.top_um[c])) {
          const double f = high > low ? (maps.top_um[c] - low) / (high - low) : 0.5;
          colour = cv::Scalar(255 * (1 - f), 64, 255 * f);
        } else if (maps.amplitude[c] >= 0.0f) {
          colour = cv::Scalar(60, 60, 60);
        }
        cv::rectangle(image, cv::Rect(i * cell_i, j * cell_j, cell_i, cell_j), colour, cv::FILLED);
      }
    }
    auto to_cell = [&](const Eigen::Vector3d& p) {
      return cv::Point(static_cast<int>(std::lround((p.x() / g.spacing_x_um - maps.box_i0 + 0.5) * cell_i)),
                       static_cast<int>(std::lround((p.y() / g.spacing_y_um - maps.box_j0 + 0.5) * cell_j)));
    };
    if (pose.summary.bscan_ok) cv::circle(image, to_cell(pose.p_VN_um), 6, kBlue, 2);
    if (options.truth_p_VN_um) cv::circle(image, to_cell(*options.truth_p_VN_um), 6, kYellow, 2);
    if (!cv::imwrite(prefix + "_footprint.png", image)) {
      *error = "cannot write " + prefix + "_footprint.png";
      return false;
    }
  }
  // Projection: x to the right, y down, physical aspect.
  const cv::Mat& projection = estimator.projection_input();
  if (!projection.empty()) {
    const double extent_um = std::max(g.ascan_count * g.spacing_x_um, g.bscan_count * g.spacing_y_um);
    const double pixel = options.projection_pixel_um > 0.0
                             ? options.projection_pixel_um
                             : std::min({g.spacing_x_um, g.spacing_y_um, extent_um / 512.0});
    const int width = std::max(1, static_cast<int>(std::ceil(g.ascan_count * g.spacing_x_um / pixel)));
    const int height = std::max(1, static_cast<int>(std::ceil(g.bscan_count * g.spacing_y_um / pixel)));
    double low = 0.0, high = 1.0;
    MinMax(projection, &low, &high);
    cv::Mat image(height, width, CV_8UC3);
    for (int r = 0; r < height; ++r) {
      for (int c = 0; c < width; ++c) {
        const double x = (c + 0.5) * pixel / g.spacing_x_um - 0.5;
        const double y = (r + 0.5) * pixel / g.spacing_y_um - 0.5;
        const float grey = static_cast<float>((At(projection, x, y) - low) / (high - low));
        image.at<cv::Vec3b>(r, c) = Shade(grey, NetworkAt(estimator.projection_output(), 1, x, y));
      }
    }
    auto to_display = [&](const Eigen::Vector2d& p_um) {
      return cv::Point(static_cast<int>(std::lround(p_um.x() / pixel)),
                       static_cast<int>(std::lround(p_um.y() / pixel)));
    };
    const host::VirtualBScan& bscan = estimator.virtual_bscan();
    if (pose.summary.projection_ok && bscan.columns() > 1) {
      const Eigen::Vector2d end =
          bscan.start_xy_um + (bscan.columns() - 1) * bscan.column_pitch_um * bscan.direction_xy;
      cv::line(image, to_display(bscan.start_xy_um), to_display(end), kGreen, 1);
      cv::circle(image, to_display(bscan.start_xy_um), 3, kGreen, -1);  // column 0
    }
    if (pose.summary.bscan_ok) cv::circle(image, to_display(pose.p_VN_um.head<2>()), 5, kBlue, 2);
    if (options.truth_p_VN_um) cv::circle(image, to_display(options.truth_p_VN_um->head<2>()), 7, kYellow, 1);
    if (!Write(prefix + "_projection.png", image, error)) return false;
  }

  // Virtual B-scan: columns along the line to the right, depth down, physical aspect.
  const host::VirtualBScan& bscan = estimator.virtual_bscan();
  if (pose.summary.projection_ok && bscan.columns() > 0 && !bscan.image.empty()) {
    const double pixel = options.bscan_pixel_um > 0.0 ? options.bscan_pixel_um : bscan.row_pitch_um;
    const int width =
        std::max(1, static_cast<int>(std::ceil(bscan.columns() * bscan.column_pitch_um / pixel)));
    const int height = std::max(1, static_cast<int>(std::ceil(bscan.rows() * bscan.row_pitch_um / pixel)));
    double low = 0.0, high = 1.0;
    MinMax(bscan.image, &low, &high);
    cv::Mat image(height, width, CV_8UC3);
    for (int r = 0; r < height; ++r) {
      for (int c = 0; c < width; ++c) {
        const double x = (c + 0.5) * pixel / bscan.column_pitch_um - 0.5;
        const double y = (r + 0.5) * pixel / bscan.row_pitch_um - 0.5;
        const float grey = static_cast<float>((At(bscan.image, x, y) - low) / (high - low));
        image.at<cv::Vec3b>(r, c) =
            Shade(grey, NetworkAt(estimator.bscan_output(), host::kBScanClassNeedle, x, y));
      }
    }
    auto to_display = [&](const Eigen::Vector3d& p_V) {
      return cv::Point(static_cast<int>(std::lround(bscan.AlongLineUm(p_V) / pixel)),
                       static_cast<int>(std::lround(p_V.z() / pixel)));
    };
    if (pose.summary.bscan_ok) {
      const Eigen::Vector3d back = pose.p_VN_um - 600.0 * pose.direction_V;
      cv::line(image, to_display(pose.p_VN_um), to_display(back), kGreen, 1);
      cv::circle(image, to_display(pose.p_VN_um), 5, kBlue, 2);
    }
    if (options.truth_p_VN_um) cv::circle(image, to_display(*options.truth_p_VN_um), 7, kYellow, 1);
    if (!Write(prefix + "_bscan.png", image, error)) return false;

    // Close-up of the tip: 400 x 400 um around the estimate, 1 um per pixel, grey only, markers as ticks.
    if (pose.summary.bscan_ok) {
      constexpr int kHalfUm = 200;
      const double s0 = bscan.AlongLineUm(pose.p_VN_um), z0 = pose.p_VN_um.z();
      cv::Mat tip(2 * kHalfUm, 2 * kHalfUm, CV_8UC3);
      for (int r = 0; r < tip.rows; ++r) {
        for (int c = 0; c < tip.cols; ++c) {
          const double x = (s0 + c - kHalfUm) / bscan.column_pitch_um;
          const double y = (z0 + r - kHalfUm) / bscan.row_pitch_um;
          tip.at<cv::Vec3b>(r, c) =
              Shade(static_cast<float>((At(bscan.image, x, y) - low) / (high - low)), 0.0f);
        }
      }
      auto tick = [&](const Eigen::Vector3d& p_V, const cv::Scalar& colour) {
        const cv::Point p(static_cast<int>(std::lround(bscan.AlongLineUm(p_V) - s0 + kHalfUm)),
                          static_cast<int>(std::lround(p_V.z() - z0 + kHalfUm)));
        cv::line(tip, p - cv::Point(12, 0), p - cv::Point(4, 0), colour, 1);
        cv::line(tip, p + cv::Point(4, 0), p + cv::Point(12, 0), colour, 1);
        cv::line(tip, p - cv::Point(0, 12), p - cv::Point(0, 4), colour, 1);
        cv::line(tip, p + cv::Point(0, 4), p + cv::Point(0, 12), colour, 1);
      };
      tick(pose.p_VN_um, kBlue);
      if (options.truth_p_VN_um) tick(*options.truth_p_VN_um, kYellow);
      if (!Write(prefix + "_tip.png", tip, error)) return false;
    }
  }
  return true;
}

}  // namespace ioct::eval
