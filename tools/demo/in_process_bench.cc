#include "in_process_bench.h"

#include <chrono>

#include "ioct/sim/renderer.h"
#include "ioct/sim/robot_microscope.h"

namespace ioct::demo {

bool InProcessBench::Acquire(ioct::host::Volume* volume, ioct::host::AxialProjection* projection,
                             std::string* /*why*/) {
  ioct::sim::NeedleMount mount;
  mount.X_VR = robot_->X_VR();
  mount.needle_direction_R = robot_->X_VR().linear().transpose() * robot_->TrueDirection_V();
  ioct::sim::SceneParameters scene = scene_;
  ioct::sim::PlaceNeedle(mount, robot_->X_VR().inverse() * robot_->TrueTip_V(), &scene);
  // A new speckle realisation per acquisition, as a real scanner gives.
  scene.seed = scene_.seed * 1000003ULL + ++render_counter_;
  const auto start = std::chrono::steady_clock::now();
  ioct::sim::RenderVolume(scene, volume, nullptr);
  render_ms_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  *projection = ioct::host::AxialProjection();  // none: the estimator computes it
  return true;
}

}  // namespace ioct::demo
