#pragma once
/// @file The service loop of ioct-hostd while it serves a replay (docs/host_service.md): the workflow
/// (idle -> acquire -> estimate -> wait_for_target, aborted on an operator abort), the latest volume, pose
/// and images, the selected target, and the answer to every operator command. Motion commands (approve,
/// calibrate, retract) are refused with the reason: no controller is driven (the NavigationSession takes
/// them over). The acquisition (replay -> pose -> images) runs elsewhere and hands each volume over as a
/// VolumeResult.
///
/// Frames and units: V = volume frame, um (optical depth); times on the host's steady clock, ns.

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "ioct/host/needle_pose.h"
#include "ioct/host/service/operator_images.h"
#include "ioct/host/service/volume_replay.h"
#include "ioct/host/volume.h"
#include "ioct/host/workflow.h"
#include "ioct/v1/operator.pb.h"

namespace ioct::host::service {

/// One processed volume, as the acquisition hands it to the service loop.
struct VolumeResult {
  ioct::v1::VolumeInfo volume;
  ioct::v1::PoseEstimate pose;
  std::shared_ptr<const ImageSnapshot> images;  ///< never null
  ioct::host::VolumeGeometry geometry;
};

/// The result of estimating `pose` on the replayed volume `served` (its id, file and time) with
/// `estimator`, which has just run on `volume`: metadata, pose message and image snapshot.
VolumeResult MakeReplayResult(const ReplayedVolume& served, const ioct::host::Volume& volume,
                              const ioct::host::NeedlePoseEstimator& estimator,
                              const ioct::host::NeedlePose& pose, double estimate_ms);

/// The operator API's VolumeInfo of `volume` (sizes, spacings, lost B-scans) with its id and source; the
/// times are the caller's to fill in.
ioct::v1::VolumeInfo VolumeInfoMessage(const ioct::host::Volume& volume, std::uint64_t volume_id,
                                       const std::string& source);

/// The operator API's form of a pose (operator.proto PoseEstimate).
ioct::v1::PoseEstimate PoseMessage(const ioct::host::NeedlePose& pose, std::uint64_t volume_id,
                                   double estimate_ms);

/// The service loop's state. Not thread-safe: driven by one thread (ioct-hostd's main loop).
class ReplayService {
 public:
  /// `replay_path` for the log; `controller_endpoint`: the configured controller, if any (not driven: the
  /// refusals say so). `log` (may be empty) gets one line per workflow transition and per command (image
  /// requests only when refused). Starts the workflow (idle -> acquire).
  ReplayService(const std::string& replay_path, std::optional<std::string> controller_endpoint,
                std::function<void(const std::string&)> log);

  /// Takes a processed volume: acquire -> estimate -> wait_for_target (pose ok) or back to acquire.
  void AddVolume(VolumeResult result);
  /// Records a fault of the service (the latest 16 are kept in the state).
  void AddFault(ioct::v1::ServiceFault fault);
  /// The source serves no more volumes (`why` is logged once).
  void SourceFinished(const std::string& why);

  /// Answers `command` from client `peer` (for the log). `changed`: set when the state changed.
  ioct::v1::CommandReply Handle(const ioct::v1::OperatorCommand& command, const std::string& peer,
                                bool* changed);

  /// The state to publish now (sequence incremented, workflow state and time filled in).
  const ioct::v1::ServiceState& NextState(std::int64_t host_ns);

  ioct::host::WorkflowState workflow_state() const { return workflow_.state(); }

 private:
  ioct::v1::CommandReply Image(std::uint64_t id, const ioct::v1::ImageRequest& request) const;
  ioct::v1::CommandReply SelectTarget(std::uint64_t id, const ioct::v1::SelectTarget& select, bool* changed);
  ioct::v1::CommandReply Abort(std::uint64_t id, const std::string& reason, bool* changed);
  std::string MotionRefusal() const;
  void Log(const std::string& line) const;

  std::optional<std::string> controller_endpoint_;
  std::function<void(const std::string&)> log_;
  ioct::host::WorkflowStateMachine workflow_;
  ioct::v1::ServiceState state_;
  std::shared_ptr<const ImageSnapshot> images_;
  ioct::host::VolumeGeometry geometry_;
};

}  // namespace ioct::host::service
