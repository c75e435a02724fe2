#pragma once
/// @file The host service's navigation (issue 13): one navigation of the needle to a target the surgeon
/// picks, driven by the workflow state machine (ioct/host/workflow.h) with one handler per state:
///   acquire (a volume imaged after the last motion) -> estimate (the 5-DoF pose; a failed pose tries the
///   next volume, pose_retries times) -> wait for target (OperatorLink::PickTarget) -> plan (the second
///   virtual B-scan through the target, online registration, refraction, t_A / t_B, safety checks) ->
///   wait for approval (Approver: the operator's decision, the token bound to the plan id) -> execute.
/// Staged execution (NavigationOptions::staged) runs t_A only, then replan (volumes at rest at J fused, the
/// tip estimated there, t_B planned again and approved) -> execute the approach -> replan before contact
/// (the insertion planned again as a straight step) -> execute; a refused re-plan or no pose keeps the
/// rest of the plan in force (it passed the safety checks), started from where the robot is.
/// Then verify (volumes at rest fused, and with the stop's estimate carried by the robot's measured motion,
/// host/pose_fusion.h) -> DecideCorrection (correction_decision.h) -> done, or correct (one corrective
/// step, approved and executed; a final pose after it).
/// A refusal ends the navigation (no volume, no pose after the retries, plan refused by the safety checks,
/// the operator's reject, an execution that failed) with the reason in NavigationRecord::failure.
/// Abort: the operator's abort (asked on entering every state, and answered at the target pick and at
/// each approval) aborts the workflow and sends RobotLink::Abort; so does an execution that failed while
/// the robot may still be moving (ExecutionResult::may_be_moving).
/// The session sees only volumes, its own estimates and the robot's measured position; a demo scores it
/// through NavigationObserver, which is told when the robot has come to rest after the plan and after the
/// corrective step.
///
/// Frames and units: V = volume frame (optical depth); G = geometric (the host's refraction model); R =
/// robot base; N = needle frame. um, ms.

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "ioct/host/axial_projection.h"
#include "ioct/host/layer_probe.h"
#include "ioct/host/needle_pose.h"
#include "ioct/host/service/approval.h"
#include "ioct/host/service/devices.h"
#include "ioct/host/service/navigation_options.h"
#include "ioct/host/service/navigation_record.h"
#include "ioct/host/service/operator_link.h"
#include "ioct/host/volume.h"

namespace ioct::host::service {

/// The motions after which the robot has come to rest and the session goes on to measure.
enum class NavigationMotion {
  kPlan,            ///< the plan's last part (the target reached as planned; before any correction)
  kCorrectiveStep,  ///< the corrective step
};

/// Told where a navigation stands, for a demo's scoring (it reads its simulator's truth there) or a log.
/// It cannot change the navigation. Called from the session's thread.
class NavigationObserver {
 public:
  virtual ~NavigationObserver() = default;
  /// The motion `motion` ended without a fault and the robot is at rest, before the session measures.
  virtual void OnMotionDone(NavigationMotion motion) = 0;
};

/// What one navigation acts on. References must outlive Navigate().
struct NavigationDevices {
  MicroscopeSource& microscope;
  RobotLink& robot;
  OperatorLink& operator_link;
  Approver& approver;                      ///< signs plans for `robot` on `operator_link`'s approval
  NavigationObserver* observer = nullptr;  ///< optional
};

/// The host's navigation service: the pose pipeline, the layer probe, the options, the volume buffers and
/// the plan ids, over any number of navigations. Not thread-safe: one thread drives it.
class NavigationSession {
 public:
  /// Throws std::invalid_argument when `options` are invalid (NavigationOptions::Validate) or a component
  /// is missing.
  NavigationSession(std::unique_ptr<ioct::host::NeedlePoseEstimator> estimator,
                    std::unique_ptr<ioct::host::LayerProbe> probe, const NavigationOptions& options);

  /// One navigation on `devices` (see the file comment). `start_detail` is logged with the start (e.g.
  /// "scene air"). Plan ids continue from next_plan_id().
  NavigationRecord Navigate(const NavigationDevices& devices, const std::string& start_detail = "");

  /// Acquires a volume from `microscope` into the session's volume, then estimates its pose (the tip moved
  /// by the options' tip offset). Returns false (pose->message says why: "no volume: ..." when none came)
  /// when no volume or no pose came out. Adds the wait to timing->acquire_ms.
  bool AcquireAndEstimate(MicroscopeSource& microscope, ioct::host::NeedlePose* pose,
                          NavigationTiming* timing);

  /// The needle at rest, seen in `volumes` successive volumes (each imaged after the last motion): the
  /// tip is the per-axis median of the estimates, the rest of the pose (direction, layers) that of the
  /// estimate nearest to it (FuseRestingPoses). The tip's position along the needle varies from volume to
  /// volume by about 15 um (speckle on the thin tip), and the median of 3 halves that. False (pose->message
  /// says why) when no volume gave a pose; stops early when the microscope delivers no volume.
  bool AcquireAndEstimateAtRest(MicroscopeSource& microscope, int volumes, ioct::host::NeedlePose* pose,
                                NavigationTiming* timing);

  /// Next plan id (ids are never reused: the controller refuses replays).
  std::uint64_t NewPlanId() { return next_plan_id_++; }
  /// Plan ids continue from `id` (e.g. a second session on the same controller start).
  void set_next_plan_id(std::uint64_t id) { next_plan_id_ = id; }
  std::uint64_t next_plan_id() const { return next_plan_id_; }

  /// The physical tip's offset from the pipeline's in the needle frame, um (a bench calibration). Finite.
  void set_tip_offset_N_um(const Eigen::Vector3d& offset);
  /// Called with every line the session adds to a record's log, as it happens (e.g. ioct-hostd's log);
  /// may be empty.
  void set_log_sink(std::function<void(const std::string&)> sink) { log_sink_ = std::move(sink); }

  const NavigationOptions& options() const { return options_; }
  const ioct::host::Volume& volume() const { return volume_; }
  const ioct::host::NeedlePoseEstimator& estimator() const { return *estimator_; }
  ioct::host::NeedlePoseEstimator& estimator() { return *estimator_; }

 private:
  class Navigation;  // one navigation's state and its handlers (navigation_session.cc)

  bool AcquireVolume(MicroscopeSource& microscope, NavigationTiming* timing, std::string* why);
  void EstimatePose(ioct::host::NeedlePose* pose);

  std::unique_ptr<ioct::host::NeedlePoseEstimator> estimator_;
  std::unique_ptr<ioct::host::LayerProbe> probe_;
  NavigationOptions options_;
  ioct::host::Volume volume_;
  ioct::host::AxialProjection projection_;
  std::uint64_t next_plan_id_ = 1;
  std::function<void(const std::string&)> log_sink_;
};

}  // namespace ioct::host::service
