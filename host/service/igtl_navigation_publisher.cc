#include "ioct/host/service/igtl_navigation_publisher.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "ioct/host/layer_profile.h"
#include "ioct/host/refraction.h"
#include "ioct/host/service/replay_service.h"

namespace ioct::host::service::igtl {
namespace {

std::int64_t UnixNsNow() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

}  // namespace

std::vector<Eigen::Vector3d> PlanPathInVolume(const ioct::v1::Plan& plan, const PlanBasis& basis) {
  const ioct::host::LayerMap no_layers;
  const ioct::host::RefractionCorrection correction(
      basis.request.layers != nullptr ? *basis.request.layers : no_layers, basis.refraction);
  const Eigen::Affine3d T_GR = basis.request.T_RG.inverse();
  std::vector<Eigen::Vector3d> path_V;
  auto add = [&](const Eigen::Vector3d& p_G) {
    const Eigen::Vector3d p_V = correction.OpticalFromGeometric(p_G);
    if (path_V.empty() || (path_V.back() - p_V).norm() > 1e-9) path_V.push_back(p_V);
  };
  for (const ioct::v1::TrajectorySegment& segment : plan.segments()) {
    const Eigen::Vector3d start_G = T_GR * ioct::host::FromPoint3Um(segment.start_r_um());
    const Eigen::Vector3d end_G = T_GR * ioct::host::FromPoint3Um(segment.end_r_um());
    const int steps = std::max(1, static_cast<int>(std::ceil((end_G - start_G).norm() / kPlanPathStepUm)));
    for (int n = 0; n <= steps; ++n) add(start_G + (end_G - start_G) * (static_cast<double>(n) / steps));
  }
  return path_V;
}

IgtlNavigationPublisher::IgtlNavigationPublisher(IgtlBridge* bridge) : bridge_(bridge) {
  state_.set_workflow_state(ioct::host::WorkflowStateName(ioct::host::WorkflowState::kIdle));
}

void IgtlNavigationPublisher::PublishVolume(const ioct::host::Volume& volume) {
  const auto start = std::chrono::steady_clock::now();
  // The bridge keeps a copy until its IMAGE is sent, and the latest for clients that connect later: one it
  // still holds is not overwritten. A copy into a buffer of the pool that it let go reuses that memory
  // (a fresh 100 MB buffer costs its page faults on every volume).
  auto free =
      std::find_if(pool_.begin(), pool_.end(), [](const auto& buffer) { return buffer.use_count() == 1; });
  if (free == pool_.end()) {
    if (pool_.size() >= kPoolBuffers) pool_.erase(pool_.begin());  // the oldest: the bridge keeps it alive
    pool_.push_back(std::make_shared<ioct::host::Volume>());
    free = pool_.end() - 1;
  }
  **free = volume;
  const std::shared_ptr<const ioct::host::Volume> copy = *free;
  volume_copy_ms_.push_back(
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
  ++volume_id_;
  ++volumes_published_;
  bridge_->PublishVolume(copy, volume_id_, UnixNsNow());
}

void IgtlNavigationPublisher::Start() {
  PublishTarget(std::nullopt);
  bridge_->PublishPlan({});
}

void IgtlNavigationPublisher::PublishWorkflowState(ioct::host::WorkflowState state) {
  state_.set_workflow_state(ioct::host::WorkflowStateName(state));
  bridge_->PublishState(state_);
  RefuseCommands();
}

void IgtlNavigationPublisher::PublishPose(const ioct::host::NeedlePose& pose) {
  *state_.mutable_pose() = PoseMessage(pose, volume_id_, pose.timing.total_ms);
  bridge_->PublishState(state_);
}

void IgtlNavigationPublisher::PublishTarget(const std::optional<Eigen::Vector3d>& p_VT_um) {
  state_.set_has_target(p_VT_um.has_value());
  if (p_VT_um) {
    *state_.mutable_target_v_um() = ioct::host::ToPoint3Um(*p_VT_um);
  } else {
    state_.clear_target_v_um();
  }
  bridge_->PublishState(state_);
}

void IgtlNavigationPublisher::PublishPlan(const PlanPreview& preview) {
  const std::string name =
      "plan " + std::to_string(preview.plan.plan_id()) + " (" + PlanStageName(preview.stage) + ")";
  if (preview.basis != nullptr) {
    bridge_->PublishPlan(PlanPathInVolume(preview.plan, *preview.basis));
    bridge_->PublishRobotToVolume(Eigen::Isometry3d(preview.basis->request.T_RG.inverse().matrix()));
  }
  bridge_->PublishSafetyVerdict(name + ": " + preview.verdict.Summary());
  RefuseCommands();
}

void IgtlNavigationPublisher::Finish(const NavigationRecord& record) {
  const ioct::host::WorkflowState end =
      record.ok ? ioct::host::WorkflowState::kDone : ioct::host::WorkflowState::kAborted;
  state_.set_workflow_state(ioct::host::WorkflowStateName(end));
  bridge_->PublishState(state_);
  std::string result = record.ok ? "done" : "aborted: " + record.failure;
  if (record.ok && record.verified) {
    result += ": estimated error " + std::to_string(record.estimated_error_um) + " um (" +
              record.correction_verdict + (record.corrected ? ", corrected" : "") + ")";
  }
  bridge_->PublishNavigationResult(result);
  RefuseCommands();
}

void IgtlNavigationPublisher::RefuseCommands() {
  std::vector<IgtlCommand> commands;
  bridge_->TakeCommands(&commands);
  for (const IgtlCommand& command : commands) {
    ioct::v1::CommandReply reply;
    reply.set_command_id(command.command.command_id());
    reply.set_outcome(ioct::v1::COMMAND_OUTCOME_REFUSED);
    reply.set_message(
        "this navigation's operator is not on OpenIGTLink: commands from 3D Slicer are not taken");
    bridge_->Answer(command, reply);
  }
}

bool IgtlPublishingMicroscope::Acquire(ioct::host::Volume* volume, ioct::host::AxialProjection* projection,
                                       std::string* why) {
  const bool acquired = inner_.Acquire(volume, projection, why);
  if (acquired) publisher_.PublishVolume(*volume);
  return acquired;
}

TargetDecision IgtlPublishingOperatorLink::PickTarget(const TargetView& view) {
  publisher_.PublishPose(view.pose);
  TargetDecision decision = inner_.PickTarget(view);
  if (decision.kind == TargetDecision::Kind::kTarget && decision.p_VT_um.allFinite())
    publisher_.PublishTarget(decision.p_VT_um);
  return decision;
}

OperatorDecision IgtlPublishingOperatorLink::Decide(const PlanPreview& preview) {
  publisher_.PublishPlan(preview);
  return inner_.Decide(preview);
}

std::optional<std::string> IgtlPublishingOperatorLink::AbortRequested(ioct::host::WorkflowState state) {
  if (state == ioct::host::WorkflowState::kIdle) publisher_.Start();
  publisher_.PublishWorkflowState(state);
  return inner_.AbortRequested(state);
}

}  // namespace ioct::host::service::igtl
