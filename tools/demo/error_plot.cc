#include "error_plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace ioct::demo {

bool WriteErrorPlot(const std::vector<ErrorGroup>& groups, const std::string& title,
                    const std::string& path) {
  const int height = 520;
  const int left = 80, right = 30, top = 60, bottom = 90;
  int baseline = 0;  // the title must fit: with one experiment's two groups it was cut off at the right
  const int title_width = cv::getTextSize(title, cv::FONT_HERSHEY_SIMPLEX, 0.6, 1, &baseline).width;
  const int width = std::max({480, 170 * static_cast<int>(groups.size()) + 120, left + title_width + right});
  cv::Mat image(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  double max_um = 10.0;
  for (const auto& group : groups) {
    for (double e : group.errors_um) max_um = std::max(max_um, e);
    max_um = std::max(max_um, group.paper_mean_um);
  }
  max_um = std::ceil(max_um * 1.15 / 10.0) * 10.0;
  auto y_of = [&](double um) {
    return top + static_cast<int>((1.0 - um / max_um) * (height - top - bottom));
  };
  const cv::Scalar black(0, 0, 0), grey(200, 200, 200), blue(180, 90, 20), red(40, 40, 200);
  for (double tick = 0.0; tick <= max_um + 1e-9; tick += max_um / 5.0) {
    const int y = y_of(tick);
    cv::line(image, {left, y}, {width - right, y}, grey, 1);
    char text[32];
    std::snprintf(text, sizeof(text), "%.0f", tick);
    cv::putText(image, text, {left - 45, y + 5}, cv::FONT_HERSHEY_SIMPLEX, 0.45, black, 1, cv::LINE_AA);
  }
  cv::putText(image, "tip-to-target error (um)", {8, top - 20}, cv::FONT_HERSHEY_SIMPLEX, 0.5, black, 1,
              cv::LINE_AA);
  cv::putText(image, title, {left, 25}, cv::FONT_HERSHEY_SIMPLEX, 0.6, black, 1, cv::LINE_AA);
  const double column_width =
      static_cast<double>(width - left - right) / std::max<std::size_t>(1, groups.size());
  for (std::size_t g = 0; g < groups.size(); ++g) {
    const auto& group = groups[g];
    const int x = left + static_cast<int>((g + 0.5) * column_width);
    for (std::size_t n = 0; n < group.errors_um.size(); ++n) {
      // Deterministic jitter so points do not hide each other.
      const int jitter = static_cast<int>((static_cast<double>((n * 37) % 21) - 10.0) * 2.0);
      cv::circle(image, {x + jitter, y_of(group.errors_um[n])}, 4, blue, cv::FILLED, cv::LINE_AA);
    }
    if (!group.errors_um.empty()) {
      const double count = static_cast<double>(group.errors_um.size());
      const double mean = std::accumulate(group.errors_um.begin(), group.errors_um.end(), 0.0) / count;
      double variance = 0.0;
      for (double e : group.errors_um) variance += (e - mean) * (e - mean);
      const double sd = count > 1 ? std::sqrt(variance / (count - 1)) : 0.0;
      cv::line(image, {x - 35, y_of(mean)}, {x + 35, y_of(mean)}, black, 2);
      cv::line(image, {x, y_of(mean + sd)}, {x, y_of(std::max(0.0, mean - sd))}, black, 1);
      char text[48];
      std::snprintf(text, sizeof(text), "%.1f +- %.1f", mean, sd);
      cv::putText(image, text, {x - 50, height - bottom + 45}, cv::FONT_HERSHEY_SIMPLEX, 0.45, black, 1,
                  cv::LINE_AA);
    }
    if (group.paper_mean_um >= 0.0) {
      const int y = y_of(group.paper_mean_um);
      cv::line(image, {x - 40, y}, {x + 40, y}, red, 1, cv::LINE_AA);
      cv::putText(image, "paper", {x + 42, y + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.4, red, 1, cv::LINE_AA);
    }
    cv::putText(image, group.label, {x - 60, height - bottom + 22}, cv::FONT_HERSHEY_SIMPLEX, 0.45, black, 1,
                cv::LINE_AA);
  }
  return cv::imwrite(path, image);
}

}  // namespace ioct::demo
