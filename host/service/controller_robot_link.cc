#include "ioct/host/service/controller_robot_link.h"

#include <stdexcept>
#include <thread>

#include "ioct/host/trajectory_planner.h"

namespace ioct::host::service {

using Clock = std::chrono::steady_clock;

std::string DescribeFaults(const ioct::v1::ControllerState& state) {
  std::string text;
  for (const auto& fault : state.faults()) {
    text += (text.empty() ? "" : "; ") + fault.code() + " (node " + std::to_string(fault.node_id()) +
            "): " + fault.message();
  }
  return text;
}

void ControllerRobotLinkOptions::Validate() const {
  client.Validate();
  if (motion_timeout.count() < 1 || motion_timeout.count() > 3600000)
    throw std::invalid_argument("ControllerRobotLinkOptions: motion_timeout = " +
                                std::to_string(motion_timeout.count()) + " ms; accepted: [1, 3600000]");
  if (settle.count() < 0 || settle.count() > 10000)
    throw std::invalid_argument("ControllerRobotLinkOptions: settle = " + std::to_string(settle.count()) +
                                " ms; accepted: [0, 10000]");
}

ControllerRobotLink::ControllerRobotLink(const ControllerRobotLinkOptions& options) : options_(options) {
  options_.Validate();
}

ioct::proto::LinkStatus ControllerRobotLink::Connect() {
  Disconnect();
  auto connected = ioct::host::ControllerClient::Connect(options_.client);
  if (!connected.ok()) return connected.status();
  const std::lock_guard<std::mutex> lock(mutex_);
  client_ = std::move(connected.value());
  return ioct::proto::LinkStatus();
}

void ControllerRobotLink::Disconnect() {
  std::shared_ptr<ioct::host::ControllerClient> old;
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    old.swap(client_);
  }
  old.reset();  // ends the session unless an Execute or Abort still holds it (then when it returns)
}

std::shared_ptr<ioct::host::ControllerClient> ControllerRobotLink::client() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  return client_;
}

ioct::proto::LinkStatus ControllerRobotLink::link_status() const {
  const auto current = client();
  if (!current)
    return ioct::proto::LinkStatus(ioct::proto::LinkCode::kClosed,
                                   "not connected to the controller " + options_.client.endpoint);
  return current->link_status();
}

ioct::v1::ControllerState ControllerRobotLink::LatestState() const {
  const auto current = client();
  if (!current) return ioct::v1::ControllerState();
  return current->latest_state().value_or(ioct::v1::ControllerState());
}

Clock::time_point ControllerRobotLink::last_motion_end() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  return last_motion_end_;
}

Eigen::Vector3d ControllerRobotLink::MeasuredTip_R() {
  return ioct::host::FromPoint3Um(LatestState().measured_cp_r_um());
}

ioct::proto::ApprovalScope ControllerRobotLink::ApprovalScopeFor(std::chrono::nanoseconds validity) {
  return ioct::proto::ScopeFromState(LatestState(), validity);
}

ExecutionResult ControllerRobotLink::Execute(const ioct::v1::Plan& plan) {
  ExecutionResult result;
  const auto current = client();
  if (!current) {
    result.message = "sending the plan: " + link_status().ToString();
    return result;
  }
  struct Executing {
    std::atomic<bool>& flag;
    explicit Executing(std::atomic<bool>& f) : flag(f) { flag = true; }
    ~Executing() { flag = false; }
  } executing(executing_);
  const std::uint64_t completed_before = LatestState().plans_completed();
  const std::uint64_t aborts_before = aborts_sent_.load();
  const auto start = Clock::now();
  if (const ioct::proto::LinkStatus sent = current->SendPlan(plan); !sent.ok()) {
    result.message = "sending the plan: " + sent.ToString();
    return result;
  }
  const ioct::proto::LinkStatus done = current->WaitForState(
      [&](const ioct::v1::ControllerState& s) {
        return (s.plans_completed() > completed_before && !s.is_busy()) ||
               s.operating_state() == ioct::v1::OPERATING_STATE_FAULT || s.faults_size() > 0 ||
               (aborts_sent_.load() != aborts_before && !s.is_busy());
      },
      plan.plan_id(), options_.motion_timeout);
  result.motion_time_s = std::chrono::duration<double>(Clock::now() - start).count();
  const ioct::v1::ControllerState state = current->latest_state().value_or(ioct::v1::ControllerState());
  if (!done.ok()) {
    result.message = "controller: " + done.ToString();
    // A Reject (kInvalid) means the plan never ran; a timeout or a lost link leaves it perhaps running.
    result.may_be_moving = done.code() != ioct::proto::LinkCode::kInvalid;
    return result;
  }
  if (state.faults_size() > 0 || state.plans_completed() <= completed_before) {
    if (state.faults_size() == 0 && aborts_sent_.load() != aborts_before) {
      const std::lock_guard<std::mutex> lock(mutex_);
      result.message = "aborted: " + abort_reason_;
    } else {
      result.message = "controller stopped the motion: " + DescribeFaults(state);
    }
    return result;
  }
  std::this_thread::sleep_for(options_.settle);
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    last_motion_end_ = Clock::now();
  }
  result.ok = true;
  return result;
}

AbortStatus ControllerRobotLink::Abort(const std::string& reason) {
  AbortStatus status;
  const auto current = client();
  if (!current) {
    status.message = "sending the Abort to the controller: " + link_status().ToString();
    return status;
  }
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    abort_reason_ = reason;
  }
  const ioct::proto::LinkStatus sent = current->SendAbort(reason);
  status.sent = sent.ok();
  if (sent.ok()) {
    ++aborts_sent_;
  } else {
    status.message = "sending the Abort to the controller: " + sent.ToString();
  }
  return status;
}

}  // namespace ioct::host::service
