#pragma once
/// @file The surgeon as the host service sees them (issue 13): the target they pick given what the service
/// shows (the needle's pose and the layers it found in the volume), their decision on each plan preview
/// (the plan, its safety verdict and the stage it belongs to) -> approve, reject or abort with a reason,
/// and an abort they may ask for at any time, which the session looks for at every state. Implementations:
/// ScriptedOperatorLink (the demo's and the tests' surgeon, playing ioct/host/operator_script.h actions)
/// and ioct-hostd's operator API.
/// Only an approve decision for a plan's id lets the Approver (approval.h) sign that plan.
///
/// Frames and units: V = volume frame, um, z optical (volume.h).

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "ioct/host/layer_profile.h"
#include "ioct/host/needle_pose.h"
#include "ioct/host/operator_script.h"
#include "ioct/host/plan_safety.h"
#include "ioct/host/refraction.h"
#include "ioct/host/trajectory_planner.h"
#include "ioct/host/volume.h"
#include "ioct/host/workflow.h"
#include "ioct/v1/motion.pb.h"

namespace ioct::host::service {

/// Which motion of a navigation a plan is (staged execution: workflow.h, navigation_session.h).
enum class PlanStage {
  kPlan,                    ///< the two-part plan t_A + t_B, executed whole (no staging)
  kTransfer,                ///< t_A: free space to J, above the tissue (staged)
  kApproachAtJ,             ///< t_B planned again at J (to the stop before contact, or whole)
  kInsertionBeforeContact,  ///< the insertion, planned again just before the needle meets the ILM
  kCorrectiveStep,          ///< a straight step to the target after verification
  kRetract,                 ///< back out the way the needle came
  kJog,                     ///< a straight move in free space, outside a navigation
};

/// Stable snake_case names: "plan", "t_A", "t_B_at_J", "insertion_before_contact", "corrective_step",
/// "retract", "jog".
const char* PlanStageName(PlanStage stage);

/// What the service shows when it asks for a target. References valid for the call only.
struct TargetView {
  const ioct::host::NeedlePose& pose;  ///< the estimated needle, with the layers found along it
  const ioct::host::Volume& volume;    ///< the volume it was estimated in
  /// The layers the service finds through a lateral point (x, y of V, um): its layer probe's slice
  /// through the point along the needle's direction, as the planner will see them (the needle's own
  /// reflection dropped), and the pose's own slice. What a surgeon sees in the B-scan through the point
  /// they click. Empty where the service offers none (then only the pose's layers count).
  std::function<ioct::host::LayerMap(const Eigen::Vector2d& xy_V_um)> layers_through = {};
};

/// The surgeon's answer to TargetView.
struct TargetDecision {
  enum class Kind { kTarget, kAbort };
  Kind kind = Kind::kAbort;
  Eigen::Vector3d p_VT_um = Eigen::Vector3d::Zero();  ///< kTarget: the target in V, optical depth
  std::string reason;                                 ///< kAbort
};

/// What a plan was made from, for showing it (e.g. in 3D Slicer, igtl_navigation_publisher.h) and for
/// logs: the planning request (its online registration T_RG, p_R = T_RG * p_G; the layers its refraction
/// correction used; the needle and the target) and the refraction options. References valid for the call
/// only.
struct PlanBasis {
  const ioct::host::PlanningRequest& request;
  const ioct::host::RefractionOptions& refraction;
};

/// What the service shows when it asks for approval. References valid for the call only.
struct PlanPreview {
  const ioct::v1::Plan& plan;  ///< unsigned; its plan_id is what an approval binds to
  const ioct::host::SafetyVerdict&
      verdict;  ///< the safety checks' verdict on it (or on the plan it is part of)
  PlanStage stage;
  /// What the plan (or the plan it is part of) was made from; nullptr where there is none (a jog, a
  /// retraction: straight moves in R).
  const PlanBasis* basis = nullptr;
};

/// The surgeon's answer to a PlanPreview.
struct OperatorDecision {
  enum class Kind { kApprove, kReject, kAbort };
  Kind kind = Kind::kReject;
  std::uint64_t plan_id = 0;  ///< kApprove: the plan approved (must be the preview's)
  std::string reason;         ///< kReject (optional) and kAbort
};

/// The operator. Called from the session's thread only.
class OperatorLink {
 public:
  virtual ~OperatorLink() = default;
  /// The target the surgeon picks in what the service shows, or an abort.
  virtual TargetDecision PickTarget(const TargetView& view) = 0;
  /// The surgeon's decision on `preview`.
  virtual OperatorDecision Decide(const PlanPreview& preview) = 0;
  /// An abort the surgeon asked for since the last call (its reason), nullopt when none; the session asks
  /// on entering every state of the workflow (`state`) and then aborts the navigation and the robot.
  virtual std::optional<std::string> AbortRequested(ioct::host::WorkflowState state) = 0;
};

/// Plays operator-script actions (operator_script.h) in order: a target action answers PickTarget
/// (for targets given above the RPE: resolved against the layers the service finds through the point,
/// TargetView::layers_through, or the pose's own slice where the view offers none), an approve action
/// approves the plan shown, approve false rejects it, an abort action aborts whichever call meets it
/// first (AbortRequested takes it when it is next). A call that meets the wrong kind of action, or an
/// exhausted script, is answered with a reject (Decide) or an abort (PickTarget), saying why.
/// Not thread-safe.
class ScriptedOperatorLink final : public OperatorLink {
 public:
  ScriptedOperatorLink(std::vector<ioct::host::OperatorAction> actions,
                       const ioct::host::RefractionOptions& refraction);

  TargetDecision PickTarget(const TargetView& view) override;
  OperatorDecision Decide(const PlanPreview& preview) override;
  std::optional<std::string> AbortRequested(ioct::host::WorkflowState state) override;

  /// Actions not played yet.
  std::size_t remaining() const { return actions_.size() - position_; }

 private:
  std::vector<ioct::host::OperatorAction> actions_;
  std::size_t position_ = 0;
  ioct::host::RefractionOptions refraction_;
};

}  // namespace ioct::host::service
