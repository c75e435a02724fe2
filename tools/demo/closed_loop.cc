#include "closed_loop.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <random>

#include "ioct/host/operator_script.h"
#include "ioct/sim/renderer.h"
#include "ioct/sim/tissue_model.h"

namespace ioct::demo {

namespace {

using ioct::host::service::NavigationMotion;

// The scoring's view of a navigation: where the needle really is when the robot has come to rest after
// the plan and after the corrective step (the simulator's truth; the session never sees it).
class TruthScoring final : public ioct::host::service::NavigationObserver {
 public:
  explicit TruthScoring(Bench* bench) : bench_(bench) {}
  void OnMotionDone(NavigationMotion motion) override {
    (motion == NavigationMotion::kPlan ? after_plan_V_ : after_correction_V_) = bench_->TrueTip_V();
  }
  const std::optional<Eigen::Vector3d>& after_plan_V() const { return after_plan_V_; }
  const std::optional<Eigen::Vector3d>& after_correction_V() const { return after_correction_V_; }

 private:
  Bench* bench_;
  std::optional<Eigen::Vector3d> after_plan_V_, after_correction_V_;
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
    : session_(std::move(estimator), std::move(probe), options), approver_(key, kApprovalValidity) {}

ExecutionResult ClosedLoop::Move(Bench* bench, ioct::v1::Phase phase,
                                 const std::vector<Eigen::Vector3d>& waypoints_R_um,
                                 ioct::host::service::PlanStage stage) {
  ioct::v1::Plan plan =
      StraightPlan(session_.NewPlanId(), phase, bench->MeasuredTip_R(), waypoints_R_um, 1000.0, 5000.0);
  ExecutionResult result;
  if (plan.segments_size() == 0) {
    result.ok = true;  // nothing to move
    return result;
  }
  ioct::host::service::ScriptedOperatorLink surgeon({ioct::host::OperatorAction{}},  // one approval
                                                    session_.options().planner.refraction);
  // A straight move in free space or back out along the way in: no safety checks apply (none refused).
  const ioct::host::service::ApprovalResult approval =
      approver_.Seek(surgeon, *bench, stage, ioct::host::SafetyVerdict{}, &plan);
  if (!approval.approved()) {
    result.message = "not approved: " + approval.reason;
    return result;
  }
  result = bench->Execute(plan);
  if (!result.ok && result.may_be_moving) {
    const ioct::host::service::AbortStatus aborted =
        bench->Abort("plan " + std::to_string(plan.plan_id()) + " (" +
                     ioct::host::service::PlanStageName(stage) + ") failed: " + result.message);
    if (!aborted.sent) result.message += "; the abort could not be sent: " + aborted.message;
  }
  return result;
}

TipOffsetCalibration ClosedLoop::CalibrateTipOffset(int volumes, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<Eigen::Vector3d> offsets;
  TipOffsetCalibration result;
  ioct::host::Volume volume;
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
    ioct::sim::RenderVolume(scene, &volume, &truth);
    ioct::host::NeedlePose pose;
    session_.estimator().Estimate(volume, nullptr, &pose);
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
                                 const Eigen::Vector3d& target_true_V_um,
                                 std::optional<double> target_above_rpe_um) {
  // The scripted operator clicks the target where the volume shows it (or its (x, y) and a height above
  // the RPE the service finds there) and approves up to four plans (the plan, or its t_A, the t_B planned
  // again at J and the insertion planned before contact; and the corrective step).
  nlohmann::json target = {{"x_um", target_true_V_um.x()}, {"y_um", target_true_V_um.y()}};
  if (target_above_rpe_um)
    target["above_rpe_um"] = *target_above_rpe_um;
  else
    target["z_um"] = OpticalDepthOf(scene, target_true_V_um);
  const nlohmann::json script = {{"actions",
                                  {{{"target", target}},
                                   {{"approve", true}},
                                   {{"approve", true}},
                                   {{"approve", true}},
                                   {{"approve", true}}}}};
  ioct::host::service::ScriptedOperatorLink surgeon(ioct::host::ParseOperatorScript(script),
                                                    session_.options().planner.refraction);
  TruthScoring scoring(bench);
  TrialRecord record;
  record.scene = ioct::sim::SceneKindName(scene.kind);
  record.seed = scene.seed;
  record.target_true_V_um = target_true_V_um;
  std::optional<ioct::host::service::igtl::IgtlPublishingMicroscope> shown_microscope;
  std::optional<ioct::host::service::igtl::IgtlPublishingOperatorLink> shown_surgeon;
  if (igtl_ != nullptr) {
    shown_microscope.emplace(*bench, *igtl_);
    shown_surgeon.emplace(surgeon, *igtl_);
  }
  ioct::host::service::MicroscopeSource& microscope =
      shown_microscope ? static_cast<ioct::host::service::MicroscopeSource&>(*shown_microscope) : *bench;
  ioct::host::service::OperatorLink& operator_link =
      shown_surgeon ? static_cast<ioct::host::service::OperatorLink&>(*shown_surgeon) : surgeon;
  static_cast<ioct::host::service::NavigationRecord&>(record) =
      session_.Navigate({.microscope = microscope,
                         .robot = *bench,
                         .operator_link = operator_link,
                         .approver = approver_,
                         .observer = &scoring},
                        "scene " + record.scene);
  if (igtl_ != nullptr) igtl_->Finish(record);  // reads what the session knew only, never the truth
  if (record.verified && scoring.after_plan_V()) {
    const Eigen::Vector3d& tip_after_plan = *scoring.after_plan_V();
    record.error_um = (tip_after_plan - target_true_V_um).norm();
    record.error_after_correction_um = record.error_um;
    record.verify_tip_error_um = (record.verified_tip_G_um - tip_after_plan).norm();
    record.target_error_um = (record.planned_target_G_um - target_true_V_um).norm();
  }
  if (record.corrected && scoring.after_correction_V()) {
    record.error_after_correction_um = (*scoring.after_correction_V() - target_true_V_um).norm();
  }
  record.tip_true_V_um = bench->TrueTip_V();
  return record;
}

}  // namespace ioct::demo
