#include "console_view.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

namespace ioct::console {

namespace {

const cv::Scalar kWhite(255, 255, 255), kGreen(80, 220, 80), kYellow(40, 220, 240), kRed(60, 60, 240),
    kCyan(240, 220, 40), kMagenta(230, 80, 230), kOrange(30, 150, 255);

void Paste(const cv::Mat& image_32f, double max_value, const cv::Rect& region, cv::Mat* canvas) {
  cv::Mat scaled;
  image_32f.convertTo(scaled, CV_8U, 255.0 / std::max(1e-6, max_value));
  cv::Mat resized;
  cv::resize(scaled, resized, region.size(), 0, 0, cv::INTER_AREA);
  cv::Mat colour;
  cv::cvtColor(resized, colour, cv::COLOR_GRAY2BGR);
  colour.copyTo((*canvas)(region));
  cv::rectangle(*canvas, region, cv::Scalar(120, 120, 120), 1);
}

cv::Point2d ProjectionPixel(const ConsoleLayout& layout, const ioct::host::VolumeGeometry& g,
                            const Eigen::Vector3d& p) {
  const double width_um = g.spacing_x_um * std::max(1, g.ascan_count - 1);
  const double height_um = g.spacing_y_um * std::max(1, g.bscan_count - 1);
  return {layout.projection.x + p.x() / width_um * layout.projection.width,
          layout.projection.y + p.y() / height_um * layout.projection.height};
}

cv::Point2d BScanPixel(const cv::Rect& region, const ioct::host::VirtualBScan& b,
                       const Eigen::Vector3d& p_V) {
  const double column = b.AlongLineUm(p_V) / b.column_pitch_um;
  const double row = p_V.z() / b.row_pitch_um;
  return {region.x + (column + 0.5) / b.columns() * region.width,
          region.y + (row + 0.5) / b.rows() * region.height};
}

void DrawLayers(const cv::Rect& region, const ioct::host::VirtualBScan& b,
                const ioct::host::LayerProfile& layers, cv::Mat* canvas) {
  for (int which = 0; which < 2; ++which) {
    const auto& depths = which == 0 ? layers.ilm_depth_um : layers.rpe_depth_um;
    std::vector<cv::Point> run;
    auto flush = [&]() {
      if (run.size() > 1) cv::polylines(*canvas, run, false, which == 0 ? kGreen : kYellow, 1, cv::LINE_AA);
      run.clear();
    };
    for (std::size_t c = 0; c < depths.size(); ++c) {
      if (!std::isfinite(depths[c])) {
        flush();
        continue;
      }
      const Eigen::Vector2d xy = layers.LateralPointOf(static_cast<double>(c));
      run.push_back(BScanPixel(region, b, {xy.x(), xy.y(), depths[c]}));
    }
    flush();
  }
}

void Cross(cv::Mat* canvas, cv::Point2d at, const cv::Scalar& colour) {
  cv::drawMarker(*canvas, at, colour, cv::MARKER_CROSS, 16, 2, cv::LINE_AA);
}

}  // namespace

void DrawConsole(const ConsoleModel& model, const ConsoleLayout& layout, cv::Mat* canvas) {
  canvas->create(layout.canvas, CV_8UC3);
  canvas->setTo(cv::Scalar(30, 30, 30));
  const auto label = [&](const std::string& text, cv::Point at) {
    cv::putText(*canvas, text, at, cv::FONT_HERSHEY_SIMPLEX, 0.55, kWhite, 1, cv::LINE_AA);
  };
  label("axial projection (click: target x, y)", {layout.projection.x, layout.projection.y - 10});
  label("virtual B-scan through the needle: needle (red), ILM (green), RPE (yellow)",
        {layout.needle_bscan.x, layout.needle_bscan.y - 10});
  label("virtual B-scan through the target along the needle (click: target depth), t_B (magenta)",
        {layout.target_bscan.x, layout.target_bscan.y - 10});
  if (!model.projection.empty()) {
    double low = 0.0, high = 1.0;
    cv::minMaxLoc(model.projection, &low, &high);
    Paste(model.projection, high, layout.projection, canvas);
  }
  const auto* pose = model.pose != nullptr && model.pose->ok() ? model.pose : nullptr;
  if (pose != nullptr) {
    const Eigen::Vector3d back = pose->p_VN_um - 3000.0 * pose->direction_V;
    cv::line(*canvas, ProjectionPixel(layout, model.geometry, back),
             ProjectionPixel(layout, model.geometry, pose->p_VN_um), kRed, 1, cv::LINE_AA);
    cv::circle(*canvas, ProjectionPixel(layout, model.geometry, pose->p_VN_um), 5, kRed, 2, cv::LINE_AA);
  }
  if (model.needle_bscan != nullptr && !model.needle_bscan->image.empty()) {
    const auto& b = *model.needle_bscan;
    Paste(b.image, 255.0, layout.needle_bscan, canvas);
    if (model.needle_segmentation != nullptr && model.needle_segmentation->probability.size() > 1) {
      cv::Mat needle;
      cv::resize(model.needle_segmentation->probability[1], needle, layout.needle_bscan.size());
      cv::Mat roi = (*canvas)(layout.needle_bscan);
      roi.setTo(cv::Scalar(40, 40, 230), needle > 0.5f);
    }
    if (pose != nullptr) {
      DrawLayers(layout.needle_bscan, b, pose->layers, canvas);
      cv::circle(*canvas, BScanPixel(layout.needle_bscan, b, pose->p_VN_um), 6, kOrange, 2, cv::LINE_AA);
    }
  }
  if (model.target_bscan != nullptr && !model.target_bscan->image.empty()) {
    const auto& b = *model.target_bscan;
    Paste(b.image, 255.0, layout.target_bscan, canvas);
    if (model.target_layers != nullptr) DrawLayers(layout.target_bscan, b, *model.target_layers, canvas);
    if (model.p_VJ && model.p_VT) {
      cv::line(*canvas, BScanPixel(layout.target_bscan, b, *model.p_VJ),
               BScanPixel(layout.target_bscan, b, *model.p_VT), kMagenta, 2, cv::LINE_AA);
    }
    if (model.p_VT) Cross(canvas, BScanPixel(layout.target_bscan, b, *model.p_VT), kCyan);
  }
  if (model.p_VT) Cross(canvas, ProjectionPixel(layout, model.geometry, *model.p_VT), kCyan);
  if (model.p_VJ && pose != nullptr) {
    cv::line(*canvas, ProjectionPixel(layout, model.geometry, pose->p_VN_um),
             ProjectionPixel(layout, model.geometry, *model.p_VJ), kCyan, 2, cv::LINE_AA);
    if (model.p_VT) {
      cv::line(*canvas, ProjectionPixel(layout, model.geometry, *model.p_VJ),
               ProjectionPixel(layout, model.geometry, *model.p_VT), kMagenta, 2, cv::LINE_AA);
    }
  }
  // Below every panel, so that long lines never run into the B-scans.
  int y = std::max({layout.projection.y + layout.projection.height,
                    layout.needle_bscan.y + layout.needle_bscan.height,
                    layout.target_bscan.y + layout.target_bscan.height}) +
          30;
  for (const auto& line : model.status_lines) {
    label(line, {10, y});
    y += 24;
  }
}

std::optional<Eigen::Vector2d> ProjectionClickToV(const ConsoleLayout& layout,
                                                  const ioct::host::VolumeGeometry& g, cv::Point click) {
  if (!layout.projection.contains(click)) return std::nullopt;
  const double u = static_cast<double>(click.x - layout.projection.x) / layout.projection.width;
  const double v = static_cast<double>(click.y - layout.projection.y) / layout.projection.height;
  return Eigen::Vector2d(u * g.spacing_x_um * (g.ascan_count - 1), v * g.spacing_y_um * (g.bscan_count - 1));
}

std::optional<Eigen::Vector3d> TargetBScanClickToV(const ConsoleLayout& layout,
                                                   const ioct::host::VirtualBScan& b, cv::Point click) {
  if (!layout.target_bscan.contains(click) || b.image.empty()) return std::nullopt;
  const double column =
      static_cast<double>(click.x - layout.target_bscan.x) / layout.target_bscan.width * b.columns() - 0.5;
  const double row =
      static_cast<double>(click.y - layout.target_bscan.y) / layout.target_bscan.height * b.rows() - 0.5;
  return b.PointFromPixel(column, row);
}

}  // namespace ioct::console
