#pragma once
/// @file One closed-loop navigation of the demo, run through the host's workflow state machine on a
/// Bench (bench.h: the microscope and robot processes, or in-process stand-ins):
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
#include <string>
#include <vector>

#include "bench.h"
#include "ioct/host/correction_decision.h"
#include "ioct/host/layer_probe.h"
#include "ioct/host/needle_pose.h"
#include "ioct/host/plan_safety.h"
#include "ioct/host/trajectory_planner.h"
#include "ioct/host/workflow.h"
#include "ioct/proto/approval_token.h"
#include "ioct/sim/scene_parameters.h"

namespace ioct::demo {

/// Milliseconds per workflow step of one trial (first pass; the correction adds to verify).
struct StepTiming {
  double acquire_ms = 0.0;    ///< waiting for a volume imaged after the motion (not a host step)
  double pose_ms = 0.0;       ///< host: 5-DoF pose of the first volume
  double planning_ms = 0.0;   ///< host: second virtual B-scan, registration, plan, safety
  double execution_ms = 0.0;  ///< robot: from sending the plan to the end of its motion
  double verify_ms = 0.0;     ///< host: pose of the re-acquired volume (and correction planning)
  double replan_ms = 0.0;     ///< staged execution, at each stop: re-acquire, pose, re-plan
  /// The first pose's stages (projection, networks, fits; needle_pose.h).
  ioct::host::PoseTiming pose_stages;
  /// Planning's parts: the layers through the target (second virtual B-scan and its neighbours, the
  /// surfaces), the trajectory (registration, refraction, the two-part plan) and the safety checks.
  double planning_layers_ms = 0.0;
  double planning_plan_ms = 0.0;
  double planning_safety_ms = 0.0;
};

/// One navigation's record (the --json contract: scene, error_um, error_after_correction_um, timing_ms).
struct TrialRecord {
  std::string experiment;
  std::string scene;
  int trial = 0;
  int attempt = 0;       ///< 0 first; the demo runs a navigation again after a controller fault
  bool retried = false;  ///< this attempt was stopped by a controller fault and run again (next attempt)
  std::uint64_t seed = 0;
  bool ok = false;
  std::string failure;     ///< why the trial did not complete
  double error_um = -1.0;  ///< true tip-to-target error after the plan, geometric
  double error_after_correction_um = -1.0;
  double estimated_error_um = -1.0;  ///< what the host measured before deciding on the correction
  std::string correction_verdict;    ///< CorrectionVerdictName of that decision ("" before verification)
  double correction_significance_chi2 = -1.0;  ///< CorrectionDecision::significance_chi2
  double correction_measurement_chi2 = -1.0;   ///< CorrectionDecision::measurement_significance_chi2
  bool verify_tip_inserted = false;            ///< the verified tip lay inside the retina
  double correction_consistency_chi2 = -1.0;   ///< verification vs carried estimate; < 0: not tested
  /// Scoring only (the simulator's truth, never used in the loop): at verification, the estimated tip's
  /// distance from the true tip, and the planned target's from the true target, geometric um.
  double verify_tip_error_um = -1.0;
  double target_error_um = -1.0;
  /// Largest standard deviation (sqrt of the covariance's largest eigenvalue) of the tip at verification,
  /// after any fusion, um: what the host believed about its own measurement.
  double verify_tip_sigma_um = -1.0;
  bool corrected = false;
  bool replanned = false;  ///< staged execution: t_B was planned again at J (false: the first plan's t_B)
  bool replanned_before_contact = false;  ///< staged: the insertion was planned again before contact
  Eigen::Vector3d target_true_V_um = Eigen::Vector3d::Zero();
  Eigen::Vector3d tip_true_V_um = Eigen::Vector3d::Zero();
  /// Robot positions (measured, R) to retract through, last first: the start and the end of t_A.
  std::vector<Eigen::Vector3d> retract_R_um;
  std::vector<std::string> log;  ///< workflow transitions
  StepTiming timing;
};

/// Options of the loop.
struct ClosedLoopOptions {
  ioct::host::PlannerOptions planner;
  ioct::host::PlanSafetyOptions safety;
  /// When a corrective step is taken (tolerance, significance, consistency with the robot's motion).
  ioct::host::CorrectionOptions correction;
  int max_corrections = 1;
  int pose_retries = 2;  ///< extra volumes when the pose fails
  /// Staged execution: stop after the free-space part t_A, re-acquire at J (the needle above the
  /// tissue, near the target, more of it in view), and plan t_B again from the tip measured there.
  /// false: the paper's single two-part plan.
  bool staged = true;
  /// Staged execution also stops at the end of the approach, just before the needle meets the ILM (the
  /// contact margin before it), measures the tip there and plans the insertion as a straight step to the
  /// target (PlanCorrection) through the safety checks.
  bool stop_before_contact = true;
  /// Volumes whose estimates are fused (AcquireAndEstimateAtRest) where the next motion depends on the
  /// tip: at each stop and at verification; [1, 9]. The first estimate, before t_A, uses one.
  int volumes_at_rest = 3;
  /// Staged execution: the verification's tip fuses its own estimate and the last stop's estimate carried
  /// forward by the robot's measured motion (the stop's registration), weighted by their covariances
  /// (host/pose_fusion.h FuseByCovariance).
  bool fuse_odometry = true;
  /// Standard deviation of the robot's motion per axis, um (the paper's robot: 5 +- 2 um), added to the
  /// carried estimate's covariance in that fusion. Finite, >= 0.
  double robot_motion_sigma_um = 5.0;
  /// Physical tip relative to the tip the pose pipeline reports, in the needle frame N (x_N along the
  /// needle), um: p_VN += R_VN * tip_offset_N_um after every estimate (see CalibrateTipOffset).
  Eigen::Vector3d tip_offset_N_um = Eigen::Vector3d::Zero();
};

/// Result of the needle-tip offset calibration.
struct TipOffsetCalibration {
  Eigen::Vector3d mean_N_um = Eigen::Vector3d::Zero();  ///< mean offset in N
  Eigen::Vector3d sd_N_um = Eigen::Vector3d::Zero();    ///< per-axis standard deviation
  int volumes_used = 0;
  int volumes_rejected = 0;  ///< no pose, or an offset beyond 3 median absolute deviations
};

/// Not thread-safe.
class ClosedLoop {
 public:
  ClosedLoop(std::unique_ptr<ioct::host::NeedlePoseEstimator> estimator,
             std::unique_ptr<ioct::host::LayerProbe> probe, const ioct::proto::ApprovalKey& key,
             const ClosedLoopOptions& options);

  /// Acquires a volume from `bench` into the loop's volume, then estimates. Returns false
  /// (pose->message says why) when no volume or no pose came out.
  bool AcquireAndEstimate(Bench* bench, ioct::host::NeedlePose* pose, StepTiming* timing);

  /// The needle at rest, seen in `volumes` successive volumes (each imaged after the last motion): the
  /// tip is the per-axis median of the estimates, the rest of the pose (direction, layers) that of the
  /// estimate nearest to it. The tip's position along the needle varies from volume to volume by about
  /// 15 um (speckle on the thin tip), and the median of 3 halves that. False (pose->message says why)
  /// when no volume gave a pose.
  bool AcquireAndEstimateAtRest(Bench* bench, int volumes, ioct::host::NeedlePose* pose, StepTiming* timing);

  /// Navigates to the true target `target_true_V_um` (geometric) of `scene` (the scene the bench shows);
  /// the scripted operator clicks it in the optical volume and approves every accepted plan.
  TrialRecord Navigate(const ioct::sim::SceneParameters& scene, Bench* bench,
                       const Eigen::Vector3d& target_true_V_um);

  /// Next plan id of this loop (ids are never reused: the controller refuses replays).
  std::uint64_t NewPlanId() { return next_plan_id_++; }
  /// Plan ids continue from `id` (a second loop on the same controller session).
  void set_next_plan_id(std::uint64_t id) { next_plan_id_ = id; }
  std::uint64_t next_plan_id() const { return next_plan_id_; }

  /// One-time bench calibration of the needle type: renders `volumes` air scenes (seeds from `seed`,
  /// separate from the trials) with known tips, estimates each, and returns the mean offset from the
  /// estimated to the true tip in the needle frame (outliers beyond 3 MAD rejected). In air the optical
  /// and geometric depths agree, so the offset is geometric.
  TipOffsetCalibration CalibrateTipOffset(int volumes, std::uint64_t seed);
  void set_tip_offset_N_um(const Eigen::Vector3d& offset) { options_.tip_offset_N_um = offset; }

  const ioct::host::Volume& volume() const { return volume_; }
  const ioct::host::NeedlePoseEstimator& estimator() const { return *estimator_; }

 private:
  std::unique_ptr<ioct::host::NeedlePoseEstimator> estimator_;
  std::unique_ptr<ioct::host::LayerProbe> probe_;
  ioct::proto::ApprovalKey key_;
  ClosedLoopOptions options_;
  ioct::host::Volume volume_;
  ioct::host::AxialProjection projection_;
  std::uint64_t next_plan_id_ = 1;
};

/// A plan through `waypoints_R_um` from `start_R_um`, one segment per waypoint, all of `phase` (FREE_SPACE
/// or RETRACT: no contact), at `speed` and `accel`. Unsigned (the operator approves it).
ioct::v1::Plan StraightPlan(std::uint64_t plan_id, ioct::v1::Phase phase, const Eigen::Vector3d& start_R_um,
                            const std::vector<Eigen::Vector3d>& waypoints_R_um, double speed_um_per_s,
                            double accel_um_per_s2);

/// Optical depth (as the volume shows it) of a geometric point of `scene` (simulator's model).
double OpticalDepthOf(const ioct::sim::SceneParameters& scene, const Eigen::Vector3d& p_true_V_um);

}  // namespace ioct::demo
