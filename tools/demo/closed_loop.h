#pragma once
/// @file One closed-loop navigation of the demo: the host service's NavigationSession
/// (host/service/navigation_session.h) on a Bench (bench.h: the microscope and robot processes, or
/// in-process stand-ins), with the demo's scripted surgeon and its scoring. The session's steps:
/// acquire (a volume imaged after the last motion) -> estimate
/// (the host's 5-DoF pipeline with its networks) -> wait for target (scripted operator) -> plan (online
/// registration, second virtual B-scan through the target, refraction, t_A/t_B, safety) -> wait for
/// approval (token bound to the plan id) -> execute -> verify (-> one corrective step). With staged
/// execution, execute runs t_A only, then replan (volumes at J, the tip estimated there, t_B planned
/// again and approved) -> execute the approach -> replan before contact (the insertion planned again)
/// -> execute -> verify.
/// The host side sees only volumes, its own estimates and the robot's measured position; the scoring
/// uses the simulator's truth.
///
/// Frames and units: V = simulator volume frame; "true" points are geometric depth, the host's points
/// optical (V) or geometric by its own refraction model (G). um, ms.

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "bench.h"
#include "ioct/host/layer_probe.h"
#include "ioct/host/needle_pose.h"
#include "ioct/host/service/approval.h"
#include "ioct/host/service/igtl_navigation_publisher.h"
#include "ioct/host/service/navigation_options.h"
#include "ioct/host/service/navigation_record.h"
#include "ioct/host/service/navigation_session.h"
#include "ioct/host/service/operator_link.h"
#include "ioct/host/service/plan_stages.h"
#include "ioct/proto/approval_token.h"
#include "ioct/sim/scene_parameters.h"

namespace ioct::demo {

/// Milliseconds per workflow step of one trial (host/service/navigation_record.h).
using StepTiming = ioct::host::service::NavigationTiming;

/// One navigation's record (the --json contract: scene, error_um, error_after_correction_um, timing_ms):
/// what the host service knew (NavigationRecord: ok, failure, the verification's decision, re-plans,
/// retract points, workflow log, timing) plus the trial and the scoring's truth.
struct TrialRecord : ioct::host::service::NavigationRecord {
  std::string experiment;
  std::string scene;
  int trial = 0;
  int attempt = 0;       ///< 0 first; the demo runs a navigation again after a controller fault
  bool retried = false;  ///< this attempt was stopped by a controller fault and run again (next attempt)
  std::uint64_t seed = 0;
  // Scoring only (the simulator's truth, never used in the loop), geometric um:
  double error_um = -1.0;                   ///< true tip-to-target error after the plan
  double error_after_correction_um = -1.0;  ///< the same after the corrective step (= error_um without one)
  /// At verification, the estimated tip's distance from the true tip, and the planned target's from the
  /// true target.
  double verify_tip_error_um = -1.0;
  double target_error_um = -1.0;
  Eigen::Vector3d target_true_V_um = Eigen::Vector3d::Zero();
  Eigen::Vector3d tip_true_V_um = Eigen::Vector3d::Zero();
};

/// Options of the loop: the host service's navigation options (host/service/navigation_options.h).
using ClosedLoopOptions = ioct::host::service::NavigationOptions;

/// Result of the needle-tip offset calibration.
struct TipOffsetCalibration {
  Eigen::Vector3d mean_N_um = Eigen::Vector3d::Zero();  ///< mean offset in N
  Eigen::Vector3d sd_N_um = Eigen::Vector3d::Zero();    ///< per-axis standard deviation
  int volumes_used = 0;
  int volumes_rejected = 0;  ///< no pose, or an offset beyond 3 median absolute deviations
};

/// The demo's side of a navigation: the host service's NavigationSession (host/service/navigation_session.h)
/// on a Bench, with the scripted surgeon and the scoring's truth added. Not thread-safe.
class ClosedLoop {
 public:
  /// `key`: the approval key of the run, held by the loop's Approver only. Throws std::invalid_argument
  /// when `options` are invalid.
  ClosedLoop(std::unique_ptr<ioct::host::NeedlePoseEstimator> estimator,
             std::unique_ptr<ioct::host::LayerProbe> probe, const ioct::proto::ApprovalKey& key,
             const ClosedLoopOptions& options);

  /// Acquires a volume from `bench` into the session's volume, then estimates
  /// (NavigationSession::AcquireAndEstimate). Returns false (pose->message says why) when no volume or no
  /// pose came out.
  bool AcquireAndEstimate(Bench* bench, ioct::host::NeedlePose* pose, StepTiming* timing) {
    return session_.AcquireAndEstimate(*bench, pose, timing);
  }

  /// Navigates to the true target `target_true_V_um` (geometric) of `scene` (the scene the bench shows):
  /// the scripted operator (ScriptedOperatorLink) clicks it in the optical volume and approves every
  /// accepted plan; the session navigates; the record adds the scoring's truth (the bench's true tip after
  /// the plan's motion and after the corrective step) to what the session knows. With
  /// `target_above_rpe_um` the operator clicks the target's (x, y) only and asks for that geometric height
  /// above the RPE the service finds there (TargetView::layers_through): the target's depth then comes
  /// from the service's layers, not from the simulator, and its error against the true target is scored.
  TrialRecord Navigate(const ioct::sim::SceneParameters& scene, Bench* bench,
                       const Eigen::Vector3d& target_true_V_um,
                       std::optional<double> target_above_rpe_um = std::nullopt);

  /// Moves `bench` through `waypoints_R_um` from where it is with a straight plan (StraightPlan, 1 mm/s,
  /// 5 mm/s^2) of `phase` that the scripted operator approves as `stage` (a jog, the retraction) through
  /// the loop's Approver. Ok with nothing done when there is nothing to move.
  ExecutionResult Move(Bench* bench, ioct::v1::Phase phase,
                       const std::vector<Eigen::Vector3d>& waypoints_R_um,
                       ioct::host::service::PlanStage stage);

  /// Next plan id of this loop (ids are never reused: the controller refuses replays).
  std::uint64_t NewPlanId() { return session_.NewPlanId(); }
  /// Plan ids continue from `id` (a second loop on the same controller session).
  void set_next_plan_id(std::uint64_t id) { session_.set_next_plan_id(id); }
  std::uint64_t next_plan_id() const { return session_.next_plan_id(); }

  /// One-time bench calibration of the needle type: renders `volumes` air scenes (seeds from `seed`,
  /// separate from the trials) with known tips, estimates each, and returns the mean offset from the
  /// estimated to the true tip in the needle frame (outliers beyond 3 MAD rejected). In air the optical
  /// and geometric depths agree, so the offset is geometric. (Simulator truth: a later part of issue 13
  /// moves the calibration into the service, with real robot moves.)
  TipOffsetCalibration CalibrateTipOffset(int volumes, std::uint64_t seed);
  void set_tip_offset_N_um(const Eigen::Vector3d& offset) { session_.set_tip_offset_N_um(offset); }

  /// Shows every navigation in 3D Slicer (ioct-demo --igtl): Navigate() passes the session the bench's
  /// microscope and the surgeon through `publisher`'s decorators (igtl_navigation_publisher.h), and tells it
  /// the end. Never the scoring's truth. nullptr: off. `publisher` must outlive the navigations.
  void set_igtl(ioct::host::service::igtl::IgtlNavigationPublisher* publisher) { igtl_ = publisher; }

  const ioct::host::Volume& volume() const { return session_.volume(); }
  const ioct::host::NeedlePoseEstimator& estimator() const { return session_.estimator(); }

 private:
  ioct::host::service::NavigationSession session_;
  ioct::host::service::Approver approver_;
  ioct::host::service::igtl::IgtlNavigationPublisher* igtl_ = nullptr;
};

/// A straight plan for the operator to approve (host/service/plan_stages.h).
using ioct::host::service::StraightPlan;

/// Optical depth (as the volume shows it) of a geometric point of `scene` (simulator's model).
double OpticalDepthOf(const ioct::sim::SceneParameters& scene, const Eigen::Vector3d& p_true_V_um);

}  // namespace ioct::demo
