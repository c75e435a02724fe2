#pragma once
// Helpers shared by the pose stages' files (needle_pose.cc: stages 2-3 and the pose; virtual_bscan_fit.cc:
// stage 5). Private to host/src.

#include <algorithm>
#include <chrono>
#include <string>

#include "ioct/host/needle_pose.h"

namespace ioct::host::pose_internal {

using Clock = std::chrono::steady_clock;

inline double MillisecondsSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

inline double FullScale(const Volume& volume) {
  return volume.sample_type() == SampleType::kUint8 ? 255.0 : 65535.0;
}

// Distance of an XY point from the nearest border of the volume's A-scan grid, um (negative outside).
inline double EdgeDistanceUm(const VolumeGeometry& g, const Eigen::Vector2d& p) {
  const Eigen::Vector4d e = VolumeExtentXyUm(g);
  return std::min({p.x() - e[0], e[2] - p.x(), p.y() - e[1], e[3] - p.y()});
}

inline void Fail(NeedlePose* pose, PoseCode code, std::string message) {
  pose->code = code;
  pose->message = std::move(message);
}

}  // namespace ioct::host::pose_internal
