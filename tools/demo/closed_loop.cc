#include "closed_loop.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
#include <random>
#include <sstream>
#include <stdexcept>

#include "ioct/host/operator_script.h"
#include "ioct/host/pose_fusion.h"
#include "ioct/host/registration.h"
#include "ioct/sim/renderer.h"
#include "ioct/sim/tissue_model.h"

namespace ioct::demo {

namespace {

using Clock = std::chrono::steady_clock;
using ioct::host::WorkflowEvent;

double MsSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

std::string Format(const Eigen::Vector3d& p) {
  std::ostringstream out;
  out.precision(1);
  out << std::fixed << "(" << p.x() << ", " << p.y() << ", " << p.z() << ") um";
  return out.str();
}

// Confidence of a pose in [0, 1]: the smaller inlier fraction of its two line fits.
double PoseQuality(const ioct::host::NeedlePose& pose) {
  auto fraction = [](const ioct::host::LineFitSummary& fit) {
    return fit.point_count > 0 ? static_cast<double>(fit.inlier_count) / fit.point_count : 0.0;
  };
  return std::min(fraction(pose.summary.projection_fit), fraction(pose.summary.bscan_fit));
}

// What the planner needs from one volume: layers near the target and the anchored registration.
struct PlanningContext {
  ioct::host::LayerMap layers{15.0};
  ioct::host::PlanningRequest request;
};

}  // namespace

double OpticalDepthOf(const ioct::sim::SceneParameters& scene, const Eigen::Vector3d& p_true_V_um) {
  const ioct::sim::TissueModel model(scene);
  ioct::sim::AScanAnatomy anatomy;
  model.Evaluate(p_true_V_um.x(), p_true_V_um.y(), 0.0, &anatomy);
  return anatomy.OpticalFromGeometric(p_true_V_um.z(), scene.refractive_index);
}

ClosedLoop::ClosedLoop(std::unique_ptr<ioct::host::NeedlePoseEstimator> estimator,
                       std::unique_ptr<ioct::host::LayerProbe> probe, const ioct::proto::ApprovalKey& key,
                       const ClosedLoopOptions& options)
    : estimator_(std::move(estimator)), probe_(std::move(probe)), key_(key), options_(options) {
  options_.planner.Validate();
  options_.safety.Validate();
  if (!std::isfinite(options_.robot_motion_sigma_um) || options_.robot_motion_sigma_um < 0.0) {
    throw std::invalid_argument(
        "ClosedLoop: robot_motion_sigma_um = " + std::to_string(options_.robot_motion_sigma_um) +
        "; expected a finite value >= 0 um");
  }
  if (options_.volumes_at_rest < 1 || options_.volumes_at_rest > 9) {
    throw std::invalid_argument("ClosedLoopOptions::volumes_at_rest = " +
                                std::to_string(options_.volumes_at_rest) + "; expected 1..9");
  }
}

bool ClosedLoop::AcquireAndEstimate(Bench* bench, ioct::host::NeedlePose* pose, StepTiming* timing) {
  const auto start = Clock::now();
  std::string why;
  const bool acquired = bench->Acquire(&volume_, &projection_, &why);
  timing->acquire_ms += MsSince(start);
  if (!acquired) {
    pose->code = ioct::host::PoseCode::kNeedleNotFound;
    pose->message = "no volume: " + why;
    return false;
  }
  estimator_->Estimate(volume_, projection_.image().empty() ? nullptr : &projection_, pose);
  if (pose->ok()) pose->p_VN_um += pose->R_VN * options_.tip_offset_N_um;
  return pose->ok();
}

bool ClosedLoop::AcquireAndEstimateAtRest(Bench* bench, int volumes, ioct::host::NeedlePose* pose,
                                          StepTiming* timing) {
  std::vector<ioct::host::NeedlePose> estimates(static_cast<std::size_t>(std::max(volumes, 1)));
  for (ioct::host::NeedlePose& estimate : estimates) {
    const bool ok = AcquireAndEstimate(bench, &estimate, timing);
    if (!ok && estimate.message.rfind("no volume", 0) == 0) break;  // the microscope stopped
  }
  if (ioct::host::FuseRestingPoses(estimates, pose) == 0) {
    for (const auto& estimate : estimates) {  // the last failure says why
      if (!estimate.message.empty()) *pose = estimate;
    }
    return false;
  }
  return true;
}

ioct::v1::Plan StraightPlan(std::uint64_t plan_id, ioct::v1::Phase phase, const Eigen::Vector3d& start_R_um,
                            const std::vector<Eigen::Vector3d>& waypoints_R_um, double speed_um_per_s,
                            double accel_um_per_s2) {
  ioct::v1::Plan plan;
  plan.set_plan_id(plan_id);
  Eigen::Vector3d from = start_R_um;
  std::uint32_t sequence = 1;
  for (const Eigen::Vector3d& to : waypoints_R_um) {
    if ((to - from).norm() < 0.5) continue;  // nothing to move
    ioct::v1::TrajectorySegment* segment = plan.add_segments();
    segment->set_sequence_number(sequence++);
    segment->set_phase(phase);
    *segment->mutable_start_r_um() = ioct::host::ToPoint3Um(from);
    *segment->mutable_end_r_um() = ioct::host::ToPoint3Um(to);
    segment->set_max_speed_um_per_s(speed_um_per_s);
    segment->set_max_accel_um_per_s2(accel_um_per_s2);
    segment->set_contact_arc_length_um(-1.0);  // no contact expected
    from = to;
  }
  *plan.mutable_target_r_um() = ioct::host::ToPoint3Um(from);
  return plan;
}

TipOffsetCalibration ClosedLoop::CalibrateTipOffset(int volumes, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<Eigen::Vector3d> offsets;
  TipOffsetCalibration result;
  for (int n = 0; n < volumes; ++n) {
    ioct::sim::SceneParameters scene;
    scene.kind = ioct::sim::SceneKind::kAir;
    scene.seed = seed + static_cast<std::uint64_t>(n);
    const ioct::sim::TissueModel model(scene);
    const double x = 900.0 + 700.0 * unit(rng), y = 700.0 + 1300.0 * unit(rng);
    scene.needle.p_VN_um = {x, y, model.UndeformedIlmUm(x, y) - 100.0 - 300.0 * unit(rng)};
    scene.needle.theta_z_rad = 0.5 * unit(rng) - 0.25;
    scene.needle.theta_y_rad = 0.3 + 0.2 * unit(rng);
    ioct::sim::GroundTruth truth;
    ioct::sim::RenderVolume(scene, &volume_, &truth);
    ioct::host::NeedlePose pose;
    estimator_->Estimate(volume_, nullptr, &pose);
    if (!pose.ok()) {
      ++result.volumes_rejected;
      continue;
    }
    const Eigen::Vector3d true_V(truth.p_VN_um.x(), truth.p_VN_um.y(), truth.tip_optical_depth_um);
    offsets.push_back(pose.R_VN.transpose() * (true_V - pose.p_VN_um));
  }
  if (offsets.empty()) return result;
  // Robust centre: per-axis median, then reject offsets beyond 3 median absolute deviations (3 um floor).
  Eigen::Vector3d median;
  Eigen::Vector3d mad;
  for (int axis = 0; axis < 3; ++axis) {
    std::vector<double> values;
    for (const auto& o : offsets) values.push_back(o[axis]);
    std::sort(values.begin(), values.end());
    median[axis] = values[values.size() / 2];
    for (auto& v : values) v = std::abs(v - median[axis]);
    std::sort(values.begin(), values.end());
    mad[axis] = std::max(3.0, values[values.size() / 2]);
  }
  std::vector<Eigen::Vector3d> kept;
  for (const auto& o : offsets) {
    if (((o - median).cwiseAbs().array() <= 3.0 * mad.array()).all()) kept.push_back(o);
  }
  result.volumes_rejected += static_cast<int>(offsets.size() - kept.size());
  result.volumes_used = static_cast<int>(kept.size());
  for (const auto& o : kept) result.mean_N_um += o;
  result.mean_N_um /= static_cast<double>(kept.size());
  for (const auto& o : kept) result.sd_N_um += (o - result.mean_N_um).cwiseAbs2();
  if (kept.size() > 1) result.sd_N_um = (result.sd_N_um / static_cast<double>(kept.size() - 1)).cwiseSqrt();
  return result;
}

TrialRecord ClosedLoop::Navigate(const ioct::sim::SceneParameters& scene, Bench* bench,
                                 const Eigen::Vector3d& target_true_V_um) {
  using ioct::host::NeedlePose;
  TrialRecord record;
  record.scene = ioct::sim::SceneKindName(scene.kind);
  record.seed = scene.seed;
  record.target_true_V_um = target_true_V_um;
  ioct::host::WorkflowStateMachine machine([&](const std::string& line) { record.log.push_back(line); },
                                           options_.max_corrections);
  auto handle = [&](WorkflowEvent event, std::uint64_t plan_id, const std::string& detail) {
    const ioct::host::WorkflowStatus status = machine.Handle(event, plan_id, detail);
    if (!status.ok) record.log.push_back("error: " + status.message);
  };
  auto fail = [&](const std::string& why) {
    handle(WorkflowEvent::kAbort, 0, why);
    record.failure = why;
    record.tip_true_V_um = bench->TrueTip_V();
    return record;
  };
  // acquire -> estimate, retrying on a failed pose.
  // In verify the re-acquisition belongs to the verify state: no acquire/estimate events then.
  // At rest before a motion that depends on the tip (at J, at verification), `volumes` estimates are fused.
  auto acquire = [&](NeedlePose* pose, StepTiming* timing, bool emit_events, int volumes = 1) {
    for (int attempt = 0; attempt <= options_.pose_retries; ++attempt) {
      if (emit_events) handle(WorkflowEvent::kVolumeAcquired, 0, "");
      if (AcquireAndEstimateAtRest(bench, volumes, pose, timing)) return true;
      if (emit_events) handle(WorkflowEvent::kPoseFailed, 0, pose->message);
    }
    return false;
  };
  // Layers through the target along the needle...
  auto layers_for = [&](const NeedlePose& pose, const Eigen::Vector3d& p_VT, PlanningContext* context) {
    ioct::host::LayerProfile profile;
    const ioct::host::LayerProbeStatus probed =
        probe_->Probe(volume_, p_VT.head<2>(), pose.direction_V.head<2>(), &profile);
    if (probed.ok) {
      // At J the needle lies in this slice (it points at the target): its reflection is no ILM.
      // (Below the axis only 30 um: the surfaces lie in the needle's shadow, not on it; the RPE under a
      // tip at the target is what the verification needs.)
      (void)ioct::host::DropLayerSamplesOnNeedle(pose.p_VN_um, pose.direction_V,
                                                 estimator_->options().needle_layer_exclusion_um, &profile, 30.0);
      context->layers.Add(profile);
      const auto& seen = probe_->summary();
      record.log.push_back("layers through the target: ILM seen in " + std::to_string(seen.ilm_confident) +
                           ", RPE in " + std::to_string(seen.rpe_confident) + " of " +
                           std::to_string(profile.column_count()) + " columns, " +
                           std::to_string(probe_->columns_from_neighbours()) + " filled from the neighbouring slices");
    } else {
      record.log.push_back("layers through the target: " + probed.message);
    }
    if (pose.layers.column_count() > 0) context->layers.Add(pose.layers);
  };
  // ... and the request with the registration anchored at the estimated tip.
  auto request_for = [&](const NeedlePose& pose, const Eigen::Vector3d& p_VT, std::uint64_t plan_id,
                         PlanningContext* context) {
    const ioct::host::RefractionCorrection correction(context->layers, options_.planner.refraction);
    const Eigen::Vector3d p_GN = correction.GeometricFromOptical(pose.p_VN_um);
    const double theta_z = ioct::host::ThetaZFromNeedleDirection(pose.direction_V);
    const Eigen::Isometry3d X_RG = ioct::host::OnlineRegistration_RG(theta_z, p_GN, bench->MeasuredTip_R());
    auto& request = context->request;
    request.plan_id = plan_id;
    request.needle = {pose.p_VN_um, pose.direction_V, PoseQuality(pose), pose.tip_covariance_um2};
    request.p_VT = p_VT;
    request.layers = &context->layers;
    request.T_RG = Eigen::Affine3d(X_RG.matrix());
  };
  auto context_for = [&](const NeedlePose& pose, const Eigen::Vector3d& p_VT, std::uint64_t plan_id,
                         PlanningContext* context) {
    layers_for(pose, p_VT, context);
    request_for(pose, p_VT, plan_id, context);
  };
  // Approve (token bound to the plan id) and execute.
  auto approve_and_execute = [&](ioct::host::ScriptedOperator* player, ioct::v1::Plan plan,
                                 WorkflowEvent done = WorkflowEvent::kExecutionDone) {
    const auto decision = player->Next();
    if (!decision || decision->kind != ioct::host::OperatorAction::Kind::kApprove) {
      handle(WorkflowEvent::kRejected, 0, "operator did not approve");
      return false;
    }
    ioct::proto::SignPlan(&plan, bench->ApprovalScopeFor(kApprovalValidity), key_);
    handle(WorkflowEvent::kApproved, plan.plan_id(),
           "approval token bound to plan " + std::to_string(plan.plan_id()));
    const ExecutionResult executed = bench->Execute(plan);
    if (!executed.ok) {
      handle(WorkflowEvent::kExecutionFailed, 0, executed.message);
      return false;
    }
    record.timing.execution_ms += 1000.0 * executed.motion_time_s;
    handle(done, 0, "motion " + std::to_string(executed.motion_time_s) + " s");
    return true;
  };

  handle(WorkflowEvent::kStart, 0, "scene " + record.scene);
  record.retract_R_um.push_back(bench->MeasuredTip_R());
  NeedlePose pose;
  if (!acquire(&pose, &record.timing, true)) return fail("pose: " + pose.message);
  record.timing.pose_ms = pose.timing.total_ms;
  record.timing.pose_stages = pose.timing;
  handle(WorkflowEvent::kPoseEstimated, 0, "tip " + Format(pose.p_VN_um) + " optical");

  // The scripted operator clicks the target where the volume shows it and approves up to four plans
  // (the plan, or its t_A, the t_B planned again at J and the insertion planned before contact; and the
  // corrective step).
  const double z_optical = OpticalDepthOf(scene, target_true_V_um);
  const nlohmann::json script = {
      {"actions",
       {{{"target", {{"x_um", target_true_V_um.x()}, {"y_um", target_true_V_um.y()}, {"z_um", z_optical}}}},
        {{"approve", true}},
        {{"approve", true}},
        {{"approve", true}},
        {{"approve", true}}}}};
  ioct::host::ScriptedOperator player(ioct::host::ParseOperatorScript(script));
  const auto pick = player.Next();
  const Eigen::Vector3d p_VT =
      *ioct::host::ResolveTarget(*pick, ioct::host::LayerMap(), options_.planner.refraction);
  const std::uint64_t plan_id = next_plan_id_++;
  handle(WorkflowEvent::kTargetPicked, plan_id, "target " + Format(p_VT) + " optical");

  const auto planning_start = Clock::now();
  PlanningContext context;
  context_for(pose, p_VT, plan_id, &context);
  record.timing.planning_layers_ms = MsSince(planning_start);
  const auto plan_start = Clock::now();
  const ioct::host::PlanningResult planned = ioct::host::PlanTrajectory(context.request, options_.planner);
  record.timing.planning_plan_ms = MsSince(plan_start);
  const auto safety_start = Clock::now();
  const ioct::host::SafetyVerdict verdict =
      ioct::host::CheckPlanSafety(context.request, planned, options_.planner, options_.safety);
  record.timing.planning_safety_ms = MsSince(safety_start);
  record.timing.planning_ms = MsSince(planning_start);
  if (!verdict.accepted()) {
    handle(WorkflowEvent::kPlanRefused, 0, verdict.Summary());
    return fail("plan refused: " + verdict.Summary());
  }
  handle(WorkflowEvent::kPlanAccepted, plan_id, std::to_string(planned.plan.segments_size()) + " segments");
  record.retract_R_um.push_back(ioct::host::FromPoint3Um(planned.plan.segments(0).end_r_um()));
  // Staged execution: the plan runs up to a stop (J after t_A; the end of the approach, before contact),
  // the needle is measured there at rest, and the rest is planned again from that tip (t_B from J by the
  // planner; the insertion from before contact as a straight step). A refused re-plan, or no pose, keeps
  // the current plan's remainder (it passed the safety checks), started from where the robot is.
  // stop_of: the index of the first segment after `plan`'s next stop, or 0 where it has none. Each stop
  // is made once: J (after the first FREE_SPACE segment), then the end of the free-space and approach
  // segments that precede the INSERTION (the re-plan at J may start with a small t_A).
  bool stopped_at_j = false, stopped_before_contact = false;
  auto stop_of = [&](const ioct::v1::Plan& plan) -> int {
    if (!options_.staged || plan.segments_size() < 2) return 0;
    if (!stopped_at_j && plan.segments(0).phase() == ioct::v1::PHASE_FREE_SPACE) return 1;
    if (stopped_before_contact || !options_.stop_before_contact) return 0;
    int before_contact = 0;
    while (before_contact < plan.segments_size() &&
           (plan.segments(before_contact).phase() == ioct::v1::PHASE_FREE_SPACE ||
            plan.segments(before_contact).phase() == ioct::v1::PHASE_APPROACH)) {
      ++before_contact;
    }
    const bool contact_follows = before_contact > 0 && before_contact < plan.segments_size() &&
                                 plan.segments(before_contact).phase() == ioct::v1::PHASE_INSERTION;
    return contact_follows ? before_contact : 0;
  };
  // Segments [from, to) of `plan` as plan `id`, renumbered from 1, with the target at their end.
  auto segments_of = [](const ioct::v1::Plan& plan, int from, int to, std::uint64_t id) {
    ioct::v1::Plan part = plan;
    part.set_plan_id(id);
    part.mutable_segments()->DeleteSubrange(to, plan.segments_size() - to);
    part.mutable_segments()->DeleteSubrange(0, from);
    for (int i = 0; i < part.segments_size(); ++i) part.mutable_segments(i)->set_sequence_number(i + 1);
    *part.mutable_target_r_um() = part.segments(part.segments_size() - 1).end_r_um();
    return part;
  };
  // The registration of the last stop, anchored at the tip measured there: with the robot's measured
  // position it predicts where the tip is after the next part (the robot moves to ~5 um).
  std::optional<Eigen::Affine3d> last_stop_T_RG;
  Eigen::Matrix3d last_stop_covariance_um2 = Eigen::Matrix3d::Identity();
  ioct::v1::Plan current = planned.plan;
  for (int stop = stop_of(current); stop > 0; stop = stop_of(current)) {
    const bool at_j = !stopped_at_j && current.segments(0).phase() == ioct::v1::PHASE_FREE_SPACE;
    (at_j ? stopped_at_j : stopped_before_contact) = true;
    const ioct::v1::Plan part = segments_of(current, 0, stop, current.plan_id());
    if (!approve_and_execute(&player, part, WorkflowEvent::kStageDone)) {
      return fail("execution: " + record.log.back());
    }
    const auto replan_start = Clock::now();
    StepTiming stop_timing;
    NeedlePose stop_pose;
    const std::uint64_t replan_id = next_plan_id_++;
    const char* where = at_j ? "at J" : "before contact";
    std::string outcome;
    bool replanned = false;
    ioct::v1::Plan next;
    if (acquire(&stop_pose, &stop_timing, false, options_.volumes_at_rest)) {
      PlanningContext stop_context;
      context_for(stop_pose, p_VT, replan_id, &stop_context);
      last_stop_T_RG = stop_context.request.T_RG;
      last_stop_covariance_um2 = stop_pose.tip_covariance_um2;
      const ioct::host::PlanningResult again =
          at_j ? ioct::host::PlanTrajectory(stop_context.request, options_.planner)
               : ioct::host::PlanCorrection(stop_context.request, options_.planner);
      const ioct::host::SafetyVerdict stop_verdict =
          ioct::host::CheckPlanSafety(stop_context.request, again, options_.planner, options_.safety);
      if (stop_verdict.accepted()) {
        next = again.plan;
        replanned = true;
        outcome = std::string(at_j ? "t_B" : "the insertion") + " planned again from the tip " + where + " " +
                  Format(stop_pose.p_VN_um) + " optical";
      } else {
        outcome = std::string("re-plan ") + where + " refused: " + stop_verdict.Summary();
      }
    } else {
      outcome = std::string("no pose ") + where + ": " + stop_pose.message;
    }
    if (!replanned) {
      next = segments_of(current, stop, current.segments_size(), replan_id);
      *next.mutable_segments(0)->mutable_start_r_um() = ioct::host::ToPoint3Um(bench->MeasuredTip_R());
      outcome += "; the rest of plan " + std::to_string(current.plan_id());
    }
    (at_j ? record.replanned : record.replanned_before_contact) = replanned;
    record.timing.replan_ms += MsSince(replan_start);
    handle(WorkflowEvent::kPlanAccepted, replan_id, outcome);
    if (at_j) record.retract_R_um.back() = ioct::host::FromPoint3Um(next.segments(0).start_r_um());
    current = next;
  }
  if (!approve_and_execute(&player, current)) return fail("execution: " + record.log.back());

  // verify (-> correct)
  const auto verify_start = Clock::now();
  StepTiming verify_timing;
  if (!acquire(&pose, &verify_timing, false, options_.volumes_at_rest))
    return fail("verify pose: " + pose.message);
  record.error_um = (bench->TrueTip_V() - target_true_V_um).norm();
  const std::uint64_t correction_id = next_plan_id_++;
  PlanningContext verify_context;
  layers_for(pose, p_VT, &verify_context);
  const ioct::host::RefractionCorrection correction(verify_context.layers, options_.planner.refraction);
  double consistency_chi2 = -1.0;  // no carried estimate: no consistency test
  const ioct::host::VerificationMeasurement measurement{.p_N = correction.GeometricFromOptical(pose.p_VN_um),
                                                        .covariance_um2 = pose.tip_covariance_um2,
                                                        .inside_retina = pose.summary.tip_inserted};
  if (options_.fuse_odometry && last_stop_T_RG) {
    // Two independent measurements of the same tip: the verification's estimate, and the last stop's
    // estimate carried here by the robot's measured motion (its covariance plus the robot's own error),
    // weighted by their covariances, in geometric G (the optical covariances are used for G: they
    // overstate the depth part below the ILM by up to the refractive index). Fused only when they agree:
    // when they do not, one of them is wrong and their weighted mean is no better than either.
    const Eigen::Vector3d predicted_G = last_stop_T_RG->inverse() * bench->MeasuredTip_R();
    const Eigen::Matrix3d carried_um2 = last_stop_covariance_um2 + options_.robot_motion_sigma_um *
                                                                       options_.robot_motion_sigma_um *
                                                                       Eigen::Matrix3d::Identity();
    consistency_chi2 = ioct::host::InnovationChi2(measurement.p_N, measurement.covariance_um2, predicted_G,
                                                  carried_um2);
    Eigen::Vector3d fused_G;
    Eigen::Matrix3d fused_um2;
    if (consistency_chi2 <= options_.correction.consistency_chi2 &&
        ioct::host::FuseByCovariance(predicted_G, carried_um2, measurement.p_N, measurement.covariance_um2, &fused_G,
                                     &fused_um2)) {
      pose.p_VN_um = correction.OpticalFromGeometric(fused_G);
      pose.tip_covariance_um2 = fused_um2;
    }
  }
  request_for(pose, p_VT, correction_id, &verify_context);
  const Eigen::Vector3d verified_G = correction.GeometricFromOptical(pose.p_VN_um);  // after any fusion
  const ioct::host::CorrectionDecision decision = ioct::host::DecideCorrection(
      verified_G, pose.tip_covariance_um2, planned.p_GT, consistency_chi2, options_.correction, &measurement);
  record.estimated_error_um = decision.estimated_error_um;
  record.correction_verdict = ioct::host::CorrectionVerdictName(decision.verdict);
  record.correction_significance_chi2 = decision.significance_chi2;
  record.correction_consistency_chi2 = consistency_chi2;
  record.correction_measurement_chi2 = decision.measurement_significance_chi2;
  record.verify_tip_inserted = measurement.inside_retina;

  record.error_after_correction_um = record.error_um;
  record.verify_tip_error_um = (verified_G - bench->TrueTip_V()).norm();
  record.target_error_um = (planned.p_GT - target_true_V_um).norm();
  record.verify_tip_sigma_um =
      std::sqrt(std::max(Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(pose.tip_covariance_um2).eigenvalues().maxCoeff(), 0.0));
  if (decision.verdict == ioct::host::CorrectionVerdict::kWithinTolerance ||
      decision.verdict == ioct::host::CorrectionVerdict::kNotSignificant) {
    handle(WorkflowEvent::kWithinTolerance, 0, decision.message);
  } else {
    handle(WorkflowEvent::kCorrectionNeeded, correction_id, decision.message);
    if (decision.verdict == ioct::host::CorrectionVerdict::kInconsistent) {
      if (machine.state() == ioct::host::WorkflowState::kCorrect)
        handle(WorkflowEvent::kPlanRefused, 0, "verification inconsistent with the robot's motion");
    } else if (machine.state() == ioct::host::WorkflowState::kCorrect) {
      const ioct::host::PlanningResult step =
          ioct::host::PlanCorrection(verify_context.request, options_.planner);
      const ioct::host::SafetyVerdict step_verdict =
          ioct::host::CheckPlanSafety(verify_context.request, step, options_.planner, options_.safety);
      if (!step_verdict.accepted()) {
        handle(WorkflowEvent::kPlanRefused, 0, step_verdict.Summary());
      } else {
        handle(WorkflowEvent::kPlanAccepted, correction_id, "corrective step");
        if (approve_and_execute(&player, step.plan)) {
          record.corrected = true;
          record.error_after_correction_um = (bench->TrueTip_V() - target_true_V_um).norm();
          NeedlePose final_pose;
          StepTiming final_timing;
          if (acquire(&final_pose, &final_timing, false)) {
            handle(WorkflowEvent::kWithinTolerance, 0, "after the corrective step");
          } else {
            handle(WorkflowEvent::kAbort, 0, "final pose failed: " + final_pose.message);
          }
        }
      }
    }
  }
  record.timing.verify_ms = MsSince(verify_start);
  record.tip_true_V_um = bench->TrueTip_V();
  record.ok = true;
  return record;
}

}  // namespace ioct::demo
