#pragma once
/// @file The surgeon on the operator API (operator.proto, docs/host_service.md): the OperatorLink
/// (operator_link.h) that ioct-hostd's navigation runs on. What the navigation shows goes into the state
/// stream (FillState: the pose and its images while it waits for a target, the plan preview with its
/// segments, safety verdict and stage while it waits for approval, the workflow state); the operator's
/// select_target, approve_plan, reject_plan and abort commands come back through Handle().
/// Threads: Handle, RequestAbort, FillState, images() and Reset are called from the service loop (the
/// thread that takes the operator server's commands); PickTarget, Decide and AbortRequested from the
/// navigation's thread. Accepted commands wait in a queue with a condition variable; every wait is
/// bounded (OperatorApiLinkOptions): no target in time aborts the navigation, no decision in time rejects
/// the plan.
/// A command the navigation is not waiting for is refused at once (a target outside wait_for_target, an
/// approval of another plan id than the one shown); an abort is always taken and answered by the
/// navigation at its next state (and by the caller's RobotLink::Abort while the robot moves).
///
/// Frames and units: V = volume frame (um, optical depth); R = robot base (um).

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "ioct/host/needle_pose.h"
#include "ioct/host/service/operator_images.h"
#include "ioct/host/service/operator_link.h"
#include "ioct/host/volume.h"
#include "ioct/host/workflow.h"
#include "ioct/v1/operator.pb.h"

namespace ioct::host::service {

/// Options of OperatorApiLink (ioct-hostd: operator.target_timeout_ms, operator.approval_timeout_ms).
struct OperatorApiLinkOptions {
  std::chrono::milliseconds target_timeout{600000};    ///< PickTarget waits at most this, >= 1 ms
  std::chrono::milliseconds approval_timeout{300000};  ///< Decide waits at most this, >= 1 ms
  std::string source = "microscope";                   ///< VolumeInfo.source of the volumes shown
  void Validate() const;                               ///< throws std::invalid_argument naming the field
};

class OperatorApiLink final : public OperatorLink {
 public:
  /// `estimator`: the navigation's pose estimator (its last estimate's images are shown with each target
  /// view); `volume_id` (navigation thread): the id of the volume just shown; `changed` (may be empty;
  /// called from either thread, without the link's lock): the state to stream changed.
  OperatorApiLink(const OperatorApiLinkOptions& options, const ioct::host::NeedlePoseEstimator& estimator,
                  std::function<std::uint64_t()> volume_id, std::function<void()> changed);

  // Service loop side.
  /// Answers select_target, approve_plan, reject_plan and abort; nullopt for any other command (the
  /// caller's). Command ids are checked by the caller.
  std::optional<ioct::v1::CommandReply> Handle(const ioct::v1::OperatorCommand& command);
  /// An abort, as if the operator had sent one (e.g. the operator's connection lost during motion).
  void RequestAbort(const std::string& reason);
  /// Before a navigation starts: forgets an old abort, target, pose and plan (a client never takes the last
  /// navigation's pose for this one's); the workflow state shown is idle.
  void Reset();
  /// Fills the workflow state, volume, pose, target and plan preview of `state` (volume and pose: those of
  /// the navigation's last target view, cleared at Reset).
  void FillState(ioct::v1::ServiceState* state) const;
  /// The images of the last target view (null before the first).
  std::shared_ptr<const ImageSnapshot> images() const;
  /// The workflow state the navigation last entered (kIdle before the first).
  ioct::host::WorkflowState workflow_state() const;
  /// Sets the workflow state shown (the end of a navigation: done or aborted, which it does not ask in).
  void set_workflow_state(ioct::host::WorkflowState state);

  // Navigation thread side (OperatorLink).
  TargetDecision PickTarget(const TargetView& view) override;
  OperatorDecision Decide(const PlanPreview& preview) override;
  std::optional<std::string> AbortRequested(ioct::host::WorkflowState state) override;

 private:
  enum class Waiting { kNothing, kTarget, kDecision };
  struct Answer {
    enum class Kind { kTarget, kApprove, kReject } kind = Kind::kTarget;
    Eigen::Vector3d p_V_um = Eigen::Vector3d::Zero();
    std::uint64_t plan_id = 0;
    std::string reason;
  };
  enum class Awaited { kAnswer, kAbort, kTimeout };
  /// Shows that `what` is asked for and waits up to `timeout` for an answer or an abort (taken: its
  /// reason in `abort_reason`). `lock` holds mutex_ on entry and on return.
  Awaited Await(std::unique_lock<std::mutex>& lock, Waiting what, std::chrono::milliseconds timeout,
                Answer* answer, std::string* abort_reason);
  void Changed() const;

  OperatorApiLinkOptions options_;
  const ioct::host::NeedlePoseEstimator& estimator_;
  std::function<std::uint64_t()> volume_id_;
  std::function<void()> changed_;

  mutable std::mutex mutex_;  // guards everything below
  std::condition_variable answered_;
  Waiting waiting_ = Waiting::kNothing;
  std::deque<Answer> answers_;
  std::optional<std::string> abort_;
  ioct::host::WorkflowState workflow_state_ = ioct::host::WorkflowState::kIdle;
  bool has_pose_ = false;
  ioct::v1::VolumeInfo volume_;
  ioct::v1::PoseEstimate pose_;
  ioct::host::VolumeGeometry geometry_;
  std::shared_ptr<const ImageSnapshot> images_;
  std::optional<Eigen::Vector3d> target_V_um_;
  std::optional<ioct::v1::PlanPreview> plan_;
};

}  // namespace ioct::host::service
