#pragma once
/// @file A navigation (navigation_session.h) shown in 3D Slicer over OpenIGTLink (docs/slicer.md): decorators
/// over the session's device interfaces that pass every call on unchanged and publish what the service
/// shows through an IgtlBridge (igtl_bridge.h). The session needs no change to be watched, and cannot tell:
///   IgtlPublishingMicroscope (MicroscopeSource): each volume acquired -> IMAGE `Volume` (a copy: the
///     session's volume buffer is reused by the next acquisition);
///   IgtlPublishingOperatorLink (OperatorLink): AbortRequested(state), called on entering every workflow
///     state but done and aborted -> STRING `WorkflowState` (at idle, a navigation's start, the last
///     target and plan are cleared first); PickTarget(view) -> the pose of the last volume
///     (TRANSFORM `NeedleTipToVolume` when ok, STATUS `NeedlePose`), then the target picked (POINT
///     `Target`); Decide(preview) -> POLYDATA `Plan` (the plan shown, in V through its registration and
///     refraction: PlanBasis), TRANSFORM `RobotToVolume` (that registration) and STRING `SafetyVerdict`.
/// IgtlNavigationPublisher::Finish(record), called by the owner after Navigate(), sends the end: STRING
/// `WorkflowState` (done or aborted) and `NavigationResult`.
/// What these interfaces do not show is not sent: the poses estimated at the stops and at verification
/// (the session keeps them), and the verdict of a plan the safety checks refused (never shown for approval:
/// it ends the navigation, and NavigationResult says why). Only what the service has crosses: no ground
/// truth (a demo's scoring reads that elsewhere). Commands a Slicer sends are answered REFUSED (the
/// decorated operator decides; the Target a Slicer picks is for ioct-hostd's operator API, igtl_bridge.h).
///
/// Threads: one, the session's (each call returns without waiting for a socket; the IMAGE is made on the
/// bridge's thread).
///
/// Frames and units: V = volume frame (optical depth), G = geometric (refraction.h), R = robot base; um.
/// On the wire S (RAS, mm): igtl_volume_image.h.

#include <Eigen/Core>
#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "ioct/host/service/devices.h"
#include "ioct/host/service/igtl_bridge.h"
#include "ioct/host/service/navigation_record.h"
#include "ioct/host/service/operator_link.h"
#include "ioct/host/volume.h"
#include "ioct/host/workflow.h"
#include "ioct/v1/operator.pb.h"

namespace ioct::host::service::igtl {

/// Lateral and depth step (um, in G) at which a plan's straight segments are sampled before they are mapped
/// to V: a segment that crosses the ILM bends there in optical depth.
inline constexpr double kPlanPathStepUm = 20.0;

/// The path of `plan` (R, um) in V (optical depth): each segment's start and end, and points every
/// kPlanPathStepUm along it, mapped to G by the inverse of basis.request.T_RG and to V by the refraction
/// correction of basis.request.layers (none: V = G) and basis.refraction. Consecutive equal points (a
/// HOLD) are dropped. Empty for a plan without segments.
std::vector<Eigen::Vector3d> PlanPathInVolume(const ioct::v1::Plan& plan, const PlanBasis& basis);

/// What the decorators publish, and the navigation's end. Not thread-safe: the session's thread.
class IgtlNavigationPublisher {
 public:
  /// `bridge` must outlive the publisher.
  explicit IgtlNavigationPublisher(IgtlBridge* bridge);

  /// A volume acquired (copied; its IMAGE is made on the bridge's thread). Numbers volumes 1, 2, ...
  void PublishVolume(const ioct::host::Volume& volume);
  /// A navigation starts: no target, no plan (an empty `Plan`).
  void Start();
  /// The workflow state `state` was entered.
  void PublishWorkflowState(ioct::host::WorkflowState state);
  /// The pose the operator is shown, estimated on the last volume published.
  void PublishPose(const ioct::host::NeedlePose& pose);
  /// The target picked (V, um), or none.
  void PublishTarget(const std::optional<Eigen::Vector3d>& p_VT_um);
  /// A plan shown for approval: its path, its registration (when preview.basis) and its verdict.
  void PublishPlan(const PlanPreview& preview);
  /// The navigation ended with `record` (NavigationRecord::ok: done; otherwise aborted, with its failure).
  void Finish(const NavigationRecord& record);

  /// Answers every command received over OpenIGTLink with REFUSED: the decorated operator decides.
  void RefuseCommands();

  /// Volumes published, and the time their copies took (the publisher's cost on the session's thread).
  std::uint64_t volumes_published() const { return volumes_published_; }
  const std::vector<double>& volume_copy_ms() const { return volume_copy_ms_; }

 private:
  IgtlBridge* bridge_;
  ioct::v1::ServiceState state_;                  // what the bridge sends from: workflow state, pose, target
  static constexpr std::size_t kPoolBuffers = 3;  // the latest (kept for new clients), one sending, one free
  std::vector<std::shared_ptr<ioct::host::Volume>> pool_;
  std::uint64_t volume_id_ = 0;
  std::uint64_t volumes_published_ = 0;
  std::vector<double> volume_copy_ms_;
};

/// A MicroscopeSource that publishes each volume it passes on. `inner` and `publisher` must outlive it.
class IgtlPublishingMicroscope final : public MicroscopeSource {
 public:
  IgtlPublishingMicroscope(MicroscopeSource& inner, IgtlNavigationPublisher& publisher)
      : inner_(inner), publisher_(publisher) {}
  bool Acquire(ioct::host::Volume* volume, ioct::host::AxialProjection* projection,
               std::string* why) override;

 private:
  MicroscopeSource& inner_;
  IgtlNavigationPublisher& publisher_;
};

/// An OperatorLink that publishes what the operator is shown and picks, and passes every call on.
/// `inner` and `publisher` must outlive it.
class IgtlPublishingOperatorLink final : public OperatorLink {
 public:
  IgtlPublishingOperatorLink(OperatorLink& inner, IgtlNavigationPublisher& publisher)
      : inner_(inner), publisher_(publisher) {}
  TargetDecision PickTarget(const TargetView& view) override;
  OperatorDecision Decide(const PlanPreview& preview) override;
  std::optional<std::string> AbortRequested(ioct::host::WorkflowState state) override;

 private:
  OperatorLink& inner_;
  IgtlNavigationPublisher& publisher_;
};

}  // namespace ioct::host::service::igtl
