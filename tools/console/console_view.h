#pragma once
/// @file The operator console's picture (issue 7): the axial projection with the fitted needle line and
/// tip, the intelligent virtual B-scan through the needle with needle/ILM/RPE overlays, the second
/// virtual B-scan through the target with its ILM/RPE and t_B, the planned t_A/t_B on the projection,
/// and the workflow state, controller status and safety verdict as text.
///
/// Frames and units: V = volume frame, um, optical depth. Pixels of the canvas are display only.

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "ioct/host/layer_profile.h"
#include "ioct/host/needle_pose.h"
#include "ioct/host/virtual_bscan.h"

namespace ioct::console {

/// Everything drawn in one frame.
struct ConsoleModel {
  cv::Mat projection;  ///< CV_32F X x Y axial projection (rows = B-scans)
  ioct::host::VolumeGeometry geometry;
  const ioct::host::NeedlePose* pose = nullptr;                         ///< may be null (no estimate yet)
  const ioct::host::VirtualBScan* needle_bscan = nullptr;               ///< through the needle
  const ioct::host::SegmentationOutput* needle_segmentation = nullptr;  ///< its B-scan network output
  const ioct::host::VirtualBScan* target_bscan = nullptr;               ///< through the target
  const ioct::host::LayerProfile* target_layers = nullptr;              ///< its ILM/RPE
  std::optional<Eigen::Vector3d> p_VT;                                  ///< target, optical
  std::optional<Eigen::Vector3d> p_VJ;                                  ///< J, optical (plan)
  std::vector<std::string> status_lines;                                ///< state, controller, verdict, help
};

/// Screen regions, for mapping mouse clicks back to the volume.
struct ConsoleLayout {
  cv::Rect projection{10, 40, 560, 560};
  cv::Rect needle_bscan{590, 40, 800, 330};
  cv::Rect target_bscan{590, 400, 800, 330};
  cv::Size canvas{1400, 900};
};

/// Draws `model` into `canvas` (allocated to layout.canvas, CV_8UC3).
void DrawConsole(const ConsoleModel& model, const ConsoleLayout& layout, cv::Mat* canvas);

/// Lateral point (x, y) in V of a click inside the projection region; nullopt outside it.
std::optional<Eigen::Vector2d> ProjectionClickToV(const ConsoleLayout& layout,
                                                  const ioct::host::VolumeGeometry& geometry,
                                                  cv::Point click);

/// Point in V (optical) of a click inside the target B-scan region; nullopt outside it or without one.
std::optional<Eigen::Vector3d> TargetBScanClickToV(const ConsoleLayout& layout,
                                                   const ioct::host::VirtualBScan& bscan, cv::Point click);

}  // namespace ioct::console
