#pragma once
/// @file A Bench in the calling process: the simulator renders the scene with the needle at the
/// SimulatedRobot's true pose, and the robot executes plans at once (simulated motion time). For the
/// interactive console, where a click must answer within a second.

#include "bench.h"
#include "ioct/sim/scene_parameters.h"
#include "simulated_robot.h"

namespace ioct::demo {

/// Not thread-safe.
class InProcessBench : public Bench {
 public:
  InProcessBench(const ioct::sim::SceneParameters& scene, SimulatedRobot* robot)
      : scene_(scene), robot_(robot) {}

  bool Acquire(ioct::host::Volume* volume, ioct::host::AxialProjection* projection,
               std::string* why) override;
  Eigen::Vector3d MeasuredTip_R() override { return robot_->measured_cp_R(); }
  ioct::proto::ApprovalScope ApprovalScopeFor(std::chrono::nanoseconds validity) override {
    return robot_->ApprovalScopeFor(validity);
  }
  ExecutionResult Execute(const ioct::v1::Plan& plan) override { return robot_->Execute(plan); }
  ioct::host::service::AbortStatus Abort(const std::string& reason) override { return robot_->Abort(reason); }
  Eigen::Vector3d TrueTip_R() override { return robot_->X_VR().inverse() * robot_->TrueTip_V(); }
  Eigen::Vector3d TrueTip_V() override { return robot_->TrueTip_V(); }

  const ioct::sim::SceneParameters& scene() const { return scene_; }
  double last_render_ms() const { return render_ms_; }

 private:
  ioct::sim::SceneParameters scene_;
  SimulatedRobot* robot_;
  std::uint64_t render_counter_ = 0;
  double render_ms_ = 0.0;
};

}  // namespace ioct::demo
