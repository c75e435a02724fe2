#include "ioct/host/service/replay_service.h"

#include <chrono>
#include <sstream>
#include <utility>

#include "ioct/host/service/operator_server.h"

namespace ioct::host::service {
namespace {

constexpr int kMaxFaults = 16;

std::int64_t HostNs(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
}

void SetPoint(const Eigen::Vector3d& p, ioct::v1::Point3Um* point) {
  point->set_x_um(p.x());
  point->set_y_um(p.y());
  point->set_z_um(p.z());
}

}  // namespace

ioct::v1::PoseEstimate PoseMessage(const ioct::host::NeedlePose& pose, std::uint64_t volume_id,
                                   double estimate_ms) {
  ioct::v1::PoseEstimate out;
  out.set_volume_id(volume_id);
  out.set_code(ioct::host::PoseCodeName(pose.code));
  out.set_message(pose.message);
  out.set_estimate_ms(estimate_ms);
  if (!pose.ok()) return out;
  SetPoint(pose.p_VN_um, out.mutable_tip_v_um());
  SetPoint(pose.p_VN_geometric_um, out.mutable_tip_geometric_v_um());
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out.add_tip_covariance_v_um2(pose.tip_covariance_um2(r, c));
  out.set_theta_z_rad(pose.theta_z_rad);
  out.set_theta_y_rad(pose.theta_y_rad);
  out.set_theta_z_sigma_rad(pose.theta_z_sigma_rad);
  out.set_theta_y_sigma_rad(pose.theta_y_sigma_rad);
  SetPoint(pose.direction_V, out.mutable_direction_v());
  out.set_ilm_found_at_tip(pose.ilm_found_at_tip);
  out.set_ilm_depth_at_tip_um(pose.ilm_depth_at_tip_um);
  const ioct::host::LayerProfile& layers = pose.layers;
  ioct::v1::LayerProfile* depths = out.mutable_layers();
  SetPoint({layers.origin_V_um.x(), layers.origin_V_um.y(), 0.0}, depths->mutable_origin_v_um());
  SetPoint({layers.direction_V.x(), layers.direction_V.y(), 0.0}, depths->mutable_direction_v());
  depths->set_column_spacing_um(layers.column_spacing_um);
  depths->mutable_ilm_depth_um()->Add(layers.ilm_depth_um.begin(), layers.ilm_depth_um.end());
  depths->mutable_rpe_depth_um()->Add(layers.rpe_depth_um.begin(), layers.rpe_depth_um.end());
  return out;
}

ioct::v1::VolumeInfo VolumeInfoMessage(const ioct::host::Volume& volume, std::uint64_t volume_id,
                                       const std::string& source) {
  ioct::v1::VolumeInfo info;
  const ioct::host::VolumeGeometry& g = volume.geometry();
  info.set_volume_id(volume_id);
  info.set_source(source);
  info.set_ascan_count(static_cast<std::uint32_t>(g.ascan_count));
  info.set_bscan_count(static_cast<std::uint32_t>(g.bscan_count));
  info.set_samples_per_ascan(static_cast<std::uint32_t>(g.samples_per_ascan));
  info.set_spacing_x_um(g.spacing_x_um);
  info.set_spacing_y_um(g.spacing_y_um);
  info.set_spacing_z_um(g.spacing_z_um);
  for (int j : volume.LostBScans()) info.add_lost_bscans(static_cast<std::uint32_t>(j));
  return info;
}

VolumeResult MakeReplayResult(const ReplayedVolume& served, const ioct::host::Volume& volume,
                              const ioct::host::NeedlePoseEstimator& estimator,
                              const ioct::host::NeedlePose& pose, double estimate_ms) {
  VolumeResult result;
  result.volume = VolumeInfoMessage(volume, served.volume_id, "replay:" + served.file);
  result.volume.set_has_acquisition_time(false);  // recorded files carry none
  result.volume.set_received_host_ns(HostNs(served.served));
  const ioct::host::VolumeGeometry& g = volume.geometry();
  result.pose = PoseMessage(pose, served.volume_id, estimate_ms);
  result.images =
      std::make_shared<const ImageSnapshot>(SnapshotFromEstimate(estimator, volume, pose, served.volume_id));
  result.geometry = g;
  return result;
}

ReplayService::ReplayService(const std::string& replay_path, std::optional<std::string> controller_endpoint,
                             std::function<void(const std::string&)> log)
    : controller_endpoint_(std::move(controller_endpoint)),
      log_(std::move(log)),
      workflow_([this](const std::string& line) { Log(line); }) {
  state_.set_mode("replay");
  ioct::v1::ControllerSummary* controller = state_.mutable_controller();
  controller->set_configured(controller_endpoint_.has_value());
  controller->set_connected(false);
  controller->set_message(controller_endpoint_
                              ? "controller " + *controller_endpoint_ +
                                    " configured, but a replay drives no controller (the live mode "
                                    "does: microscope.endpoint): not connected"
                              : "no controller configured (replay)");
  ioct::v1::ClockOffset* offset = state_.mutable_clock_offset();
  offset->set_known(false);
  offset->set_method("none: replayed files carry no acquisition time (NRRD, .npz and .vol hold none)");
  (void)workflow_.Handle(ioct::host::WorkflowEvent::kStart, 0, "replay of " + replay_path);
}

void ReplayService::Log(const std::string& line) const {
  if (log_) log_(line);
}

void ReplayService::AddVolume(VolumeResult result) {
  using ioct::host::WorkflowEvent;
  using ioct::host::WorkflowState;
  const std::string volume = "volume " + std::to_string(result.volume.volume_id());
  if (workflow_.state() == WorkflowState::kAcquire)
    (void)workflow_.Handle(WorkflowEvent::kVolumeAcquired, 0, volume);
  if (workflow_.state() == WorkflowState::kEstimate) {
    const bool ok = result.pose.code() == "ok";
    (void)workflow_.Handle(ok ? WorkflowEvent::kPoseEstimated : WorkflowEvent::kPoseFailed, 0,
                           volume + ": " + result.pose.code());
  }
  *state_.mutable_volume() = std::move(result.volume);
  *state_.mutable_pose() = std::move(result.pose);
  state_.set_volumes_received(state_.volumes_received() + 1);
  images_ = std::move(result.images);
  geometry_ = result.geometry;
}

void ReplayService::AddFault(ioct::v1::ServiceFault fault) {
  *state_.add_faults() = std::move(fault);
  if (state_.faults_size() > kMaxFaults)
    state_.mutable_faults()->DeleteSubrange(0, state_.faults_size() - kMaxFaults);
}

void ReplayService::SourceFinished(const std::string& why) {
  if (state_.source_finished()) return;
  state_.set_source_finished(true);
  Log(why + "; the service goes on (operator API, last images)");
}

const ioct::v1::ServiceState& ReplayService::NextState(std::int64_t host_ns) {
  state_.set_sequence(state_.sequence() + 1);
  state_.set_workflow_state(ioct::host::WorkflowStateName(workflow_.state()));
  state_.set_host_ns(host_ns);
  return state_;
}

ioct::v1::CommandReply ReplayService::Handle(const ioct::v1::OperatorCommand& command,
                                             const std::string& peer, bool* changed) {
  const std::uint64_t id = command.command_id();
  using Body = ioct::v1::OperatorCommand::BodyCase;
  ioct::v1::CommandReply reply;
  if (id == 0) {
    reply = MakeReply(id, ioct::v1::COMMAND_OUTCOME_INVALID, "command_id 0: accepted ids are > 0");
  } else {
    switch (command.body_case()) {
      case Body::kImage:
        reply = Image(id, command.image());
        break;
      case Body::kSelectTarget:
        reply = SelectTarget(id, command.select_target(), changed);
        break;
      case Body::kAbort:
        reply = Abort(id, command.abort().reason(), changed);
        break;
      case Body::kApprovePlan:
      case Body::kCalibrate:
      case Body::kRetract:
      case Body::kStartNavigation:
        reply = MakeReply(id, ioct::v1::COMMAND_OUTCOME_REFUSED, MotionRefusal());
        break;
      case Body::kRejectPlan:
        reply = MakeReply(id, ioct::v1::COMMAND_OUTCOME_REFUSED,
                          "no plan " + std::to_string(command.reject_plan().plan_id()) +
                              " is waiting for approval (no plans without a controller)");
        break;
      default:
        reply = MakeReply(id, ioct::v1::COMMAND_OUTCOME_INVALID, "command without a body");
    }
  }
  if (command.body_case() != Body::kImage || !reply.ok()) {
    Log("command " + std::to_string(id) + " from " + peer + " (" + CommandName(command) +
        "): " + (reply.ok() ? "done" : "not done") + ": " + reply.message());
  }
  return reply;
}

std::string ReplayService::MotionRefusal() const {
  if (!controller_endpoint_)
    return "refused: no controller is configured (controller.endpoint), so nothing can move; ioct-hostd is "
           "serving a replay";
  return "refused: controller " + *controller_endpoint_ +
         " is configured, but a replay drives no controller (the live mode does: microscope.endpoint "
         "with controller.endpoint)";
}

ioct::v1::CommandReply ReplayService::Image(std::uint64_t id, const ioct::v1::ImageRequest& request) const {
  return ImageReply(id, images_.get(), request);
}

ioct::v1::CommandReply ReplayService::SelectTarget(std::uint64_t id, const ioct::v1::SelectTarget& select,
                                                   bool* changed) {
  if (workflow_.state() != ioct::host::WorkflowState::kWaitForTarget)
    return MakeReply(id, ioct::v1::COMMAND_OUTCOME_REFUSED,
                     std::string("no target can be picked in workflow state ") +
                         ioct::host::WorkflowStateName(workflow_.state()) + " (a needle pose comes first)");
  Eigen::Vector3d p_V_um;
  std::string why;
  if (!TargetFromSelection(select, geometry_, images_.get(), &p_V_um, &why))
    return MakeReply(id, ioct::v1::COMMAND_OUTCOME_INVALID, why);
  state_.set_has_target(true);
  SetPoint(p_V_um, state_.mutable_target_v_um());
  *changed = true;
  std::ostringstream out;
  out << "target (" << p_V_um.x() << ", " << p_V_um.y() << ", " << p_V_um.z()
      << ") um in V recorded; no plan: without a controller the volume is not registered to a robot";
  ioct::v1::CommandReply reply = MakeReply(id, ioct::v1::COMMAND_OUTCOME_DONE, out.str());
  SetPoint(p_V_um, reply.mutable_target_v_um());
  return reply;
}

ioct::v1::CommandReply ReplayService::Abort(std::uint64_t id, const std::string& reason, bool* changed) {
  if (workflow_.state() == ioct::host::WorkflowState::kAborted)
    return MakeReply(id, ioct::v1::COMMAND_OUTCOME_DONE, "already aborted");
  (void)workflow_.Handle(ioct::host::WorkflowEvent::kAbort, 0, "operator: " + reason);
  state_.set_has_target(false);
  state_.clear_target_v_um();
  *changed = true;
  return MakeReply(id, ioct::v1::COMMAND_OUTCOME_DONE,
                   "aborted (" + reason + "); no motion was in progress: no controller is driven");
}

}  // namespace ioct::host::service
