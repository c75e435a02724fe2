#include "ioct/host/service/live_service.h"

#include <chrono>
#include <stdexcept>
#include <utility>

#include "ioct/host/service/operator_images.h"
#include "ioct/host/service/operator_server.h"
#include "ioct/host/workflow.h"

namespace ioct::host::service {

LiveService::LiveService(const HostdConfig& config, std::function<void(const std::string&)> log,
                         std::function<void()> wake)
    : log_(std::move(log)), wake_(std::move(wake)) {
  if (!config.microscope || !config.controller)
    throw std::invalid_argument(
        "microscope.endpoint, controller.endpoint: the live service needs both (a replay needs neither)");
  const ioct::proto::ApprovalKey key = config.approval.LoadKey();
  controller_endpoint_ = config.controller->endpoint;

  ControllerRobotLinkOptions robot_options;
  robot_options.client.endpoint = config.controller->endpoint;
  robot_options.client.name = "ioct-hostd";
  robot_options.client.connect_timeout = config.controller->connect_timeout;
  robot_options.motion_timeout = config.controller->motion_timeout;
  robot_ = std::make_unique<ControllerRobotLink>(robot_options);

  ioct::host::MicroscopeReceiverOptions receiver_options;
  receiver_options.endpoint = config.microscope->endpoint;
  receiver_options.assembler.volume_timeout = config.microscope->assembly_timeout;
  auto listening = ioct::host::MicroscopeReceiver::Listen(receiver_options);
  if (!listening.ok())
    throw std::invalid_argument("microscope.endpoint: " + config.microscope->endpoint +
                                ": cannot listen: " + listening.status().ToString());
  microscope_endpoint_ = listening.value()->endpoint();
  // Volumes imaged while the robot moved are not those of where it stopped.
  microscope_ = std::make_unique<ReceiverMicroscopeSource>(std::move(listening.value()),
                                                           config.microscope->volume_timeout,
                                                           [this] { return robot_->last_motion_end(); });

  session_ =
      std::make_unique<NavigationSession>(config.models.MakePoseEstimator(), config.models.MakeLayerProbe(),
                                          config.navigation.Options(config.registration.tip_offset_N_um));
  // Plan ids are never reused on a controller start (it refuses replays), also over restarts of the service:
  // they start at the wall clock's microseconds.
  session_->set_next_plan_id(
      static_cast<std::uint64_t>(std::chrono::duration_cast<std::chrono::microseconds>(
                                     std::chrono::system_clock::now().time_since_epoch())
                                     .count()));
  session_->set_log_sink([this](const std::string& line) {
    Log("navigation: " + line);
    if (wake_) wake_();
  });
  OperatorApiLinkOptions link_options;
  link_options.target_timeout = config.operator_api.target_timeout;
  link_options.approval_timeout = config.operator_api.approval_timeout;
  link_options.source = "microscope:" + microscope_endpoint_;
  link_ = std::make_unique<OperatorApiLink>(
      link_options, session_->estimator(), [this] { return microscope_->last_info().volume_id; }, wake_);
  approver_ = std::make_unique<Approver>(key, config.approval.validity);

  state_.set_mode("live");
  ioct::v1::ClockOffset* offset = state_.mutable_clock_offset();
  offset->set_known(false);
  offset->set_method(
      "not estimated: acquisition times are compared with the host's steady clock as they are (the "
      "microscope on this machine, or a clock kept in step with it; docs/host_service.md)");
  if (const ioct::proto::LinkStatus connected = robot_->Connect(); connected.ok()) {
    Log("controller " + controller_endpoint_ + ": connected");
  } else {
    Log("controller " + controller_endpoint_ + ": not connected (" + connected.ToString() +
        "); tried again at start_navigation");
  }
  thread_ = std::thread([this] { NavigationThread(); });
}

LiveService::~LiveService() {
  Stop("ioct-hostd stopping");
  if (thread_.joinable()) thread_.join();
  robot_->Disconnect();
}

void LiveService::Log(const std::string& line) const {
  if (log_) log_(line);
}

bool LiveService::navigating() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  return running_ || start_detail_.has_value();
}

void LiveService::AbortMotion(const std::string& reason) {
  const AbortStatus status = robot_->Abort(reason);
  if (status.sent) {
    Log("abort sent to the controller (" + reason + ")");
  } else {
    Log("error: abort could not be sent to the controller (" + reason + "): " + status.message);
  }
}

void LiveService::NavigationThread() {
  for (;;) {
    std::string detail;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      start_.wait(lock, [this] { return stopping_ || start_detail_.has_value(); });
      if (stopping_) return;
      detail = std::move(*start_detail_);
      start_detail_.reset();
      running_ = true;
    }
    const NavigationRecord record =
        session_->Navigate({*microscope_, *robot_, *link_, *approver_, nullptr}, detail);
    link_->set_workflow_state(record.ok ? ioct::host::WorkflowState::kDone
                                        : ioct::host::WorkflowState::kAborted);
    const std::string result = record.ok ? "navigation done" : "navigation failed: " + record.failure;
    Log(result);
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      running_ = false;
      last_result_ = result;
    }
    if (wake_) wake_();
  }
}

ioct::v1::CommandReply LiveService::Handle(const ioct::v1::OperatorCommand& command, std::uint64_t client_id,
                                           const std::string& peer, bool* changed) {
  using Body = ioct::v1::OperatorCommand::BodyCase;
  const std::uint64_t id = command.command_id();
  ioct::v1::CommandReply reply;
  if (id == 0) {
    reply = MakeReply(id, ioct::v1::COMMAND_OUTCOME_INVALID, "command_id 0: accepted ids are > 0");
  } else if (command.body_case() == Body::kImage) {
    reply = ImageReply(id, link_->images().get(), command.image());
  } else if (command.body_case() == Body::kStartNavigation) {
    std::unique_lock<std::mutex> lock(mutex_);
    if (stopping_) {
      reply = MakeReply(id, ioct::v1::COMMAND_OUTCOME_REFUSED, "ioct-hostd is stopping");
    } else if (running_ || start_detail_) {
      reply = MakeReply(id, ioct::v1::COMMAND_OUTCOME_REFUSED,
                        std::string("a navigation runs (workflow state ") +
                            ioct::host::WorkflowStateName(link_->workflow_state()) + "); abort it first");
    } else {
      lock.unlock();
      ioct::proto::LinkStatus link = robot_->link_status();
      if (!link.ok()) {
        link = robot_->Connect();  // the controller restarted, or was not up at start-up
        Log("controller " + controller_endpoint_ + ": " +
            (link.ok() ? "connected" : "not connected: " + link.ToString()));
      }
      lock.lock();
      if (!link.ok()) {
        reply = MakeReply(id, ioct::v1::COMMAND_OUTCOME_REFUSED,
                          "controller " + controller_endpoint_ + " is not connected: " + link.ToString());
      } else {
        link_->Reset();
        start_detail_ = command.start_navigation().detail().empty() ? std::string("operator ") + peer
                                                                    : command.start_navigation().detail();
        starter_client_ = client_id;
        motion_client_ = 0;
        lost_abort_sent_ = false;
        reply = MakeReply(id, ioct::v1::COMMAND_OUTCOME_DONE, "navigation started (" + *start_detail_ + ")");
        start_.notify_all();
        *changed = true;
      }
    }
  } else if (command.body_case() == Body::kCalibrate || command.body_case() == Body::kRetract) {
    reply = MakeReply(id, ioct::v1::COMMAND_OUTCOME_REFUSED,
                      CommandName(command) +
                          " is not served by this ioct-hostd yet (a navigation's own "
                          "stages only)");
  } else if (std::optional<ioct::v1::CommandReply> answered = link_->Handle(command)) {
    reply = std::move(*answered);
    *changed = true;
    if (reply.ok() && command.has_approve_plan()) {
      const std::lock_guard<std::mutex> lock(mutex_);
      motion_client_ = client_id;
    }
    // The robot is stopped at once; the navigation aborts at its next state (and sends Abort too).
    if (command.has_abort() && robot_->executing())
      AbortMotion("operator abort: " +
                  (command.abort().reason().empty() ? std::string("operator") : command.abort().reason()));
  } else {
    reply = MakeReply(id, ioct::v1::COMMAND_OUTCOME_INVALID, "command without a body");
  }
  if (command.body_case() != Body::kImage || !reply.ok()) {
    Log("command " + std::to_string(id) + " from " + peer + " (" + CommandName(command) +
        "): " + (reply.ok() ? "done" : "not done") + ": " + reply.message());
  }
  return reply;
}

void LiveService::Watch(const std::function<bool(std::uint64_t)>& connected) {
  std::uint64_t client = 0;
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (!running_ || lost_abort_sent_ || !robot_->executing()) return;
    client = motion_client_ != 0 ? motion_client_ : starter_client_;
    if (connected(client)) return;
    lost_abort_sent_ = true;
  }
  const std::string why = "operator link lost during motion (client " + std::to_string(client) + ")";
  AbortMotion(why);
  link_->RequestAbort(why);
}

void LiveService::Stop(const std::string& why) {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (stopping_) return;
    stopping_ = true;
    start_detail_.reset();
  }
  start_.notify_all();
  if (robot_->executing()) AbortMotion(why);
  link_->RequestAbort(why);
}

const ioct::v1::ServiceState& LiveService::NextState(std::int64_t host_ns) {
  state_.set_sequence(state_.sequence() + 1);
  link_->FillState(&state_);
  state_.set_volumes_received(microscope_->receiver().volumes_assembled());
  ioct::v1::ControllerSummary* controller = state_.mutable_controller();
  controller->Clear();
  controller->set_configured(true);
  const ioct::proto::LinkStatus link = robot_->link_status();
  controller->set_connected(link.ok());
  const ioct::v1::ControllerState latest = robot_->LatestState();
  controller->set_operating_state(latest.operating_state());
  controller->set_is_homed(latest.is_homed());
  controller->set_is_busy(latest.is_busy());
  controller->set_active_plan_id(latest.active_plan_id());
  *controller->mutable_measured_cp_r_um() = latest.measured_cp_r_um();
  *controller->mutable_faults() = latest.faults();
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    controller->set_message(link.ok() ? "controller " + controller_endpoint_ +
                                            (last_result_.empty() ? "" : "; last: " + last_result_)
                                      : "controller " + controller_endpoint_ + ": " + link.ToString());
  }
  state_.set_host_ns(host_ns);
  return state_;
}

}  // namespace ioct::host::service
