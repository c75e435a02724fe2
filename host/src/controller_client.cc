#include "ioct/host/controller_client.h"

#include <stdexcept>

#include "ioct/proto/fault_reset.h"
#include "ioct/proto/frame_codec.h"
#include "ioct/proto/motion_validation.h"
#include "ioct/proto/protocol_version.h"

namespace ioct::host {

namespace {

using proto::LinkCode;
using proto::LinkStatus;
using Clock = std::chrono::steady_clock;

}  // namespace

void ControllerClientOptions::Validate() const {
  if (heartbeat_period.count() < 1 || heartbeat_period.count() > 10000) {
    throw std::invalid_argument("ControllerClientOptions::Validate: heartbeat_period = " +
                                std::to_string(heartbeat_period.count()) + " ms; expected [1, 10000] ms");
  }
  if (connect_timeout.count() < 1 || connect_timeout.count() > 60000) {
    throw std::invalid_argument("ControllerClientOptions::Validate: connect_timeout = " +
                                std::to_string(connect_timeout.count()) + " ms; expected [1, 60000] ms");
  }
}

proto::LinkResult<std::unique_ptr<ControllerClient>> ControllerClient::Connect(
    const ControllerClientOptions& options) {
  options.Validate();
  auto endpoint = proto::Endpoint::Parse(options.endpoint);
  if (!endpoint.ok()) return endpoint.status();
  auto connection =
      proto::Connection::Connect(endpoint.value(), proto::kMaxMotionMessageBytes, options.connect_timeout);
  if (!connection.ok()) return connection.status();
  ioct::v1::HostToController hello;
  hello.mutable_hello()->set_protocol_version(proto::kProtocolVersion);
  hello.mutable_hello()->set_role(ioct::v1::ROLE_HOST);
  hello.mutable_hello()->set_name(options.name);
  if (LinkStatus sent = connection.value().Send(hello, options.connect_timeout); !sent.ok()) return sent;
  ioct::v1::ControllerToHost reply;
  if (LinkStatus got = connection.value().Receive(&reply, options.connect_timeout); !got.ok()) return got;
  if (reply.has_reject()) {
    return LinkStatus(LinkCode::kProtocol, "controller rejected the Hello: " + reply.reject().message());
  }
  if (!reply.has_hello())
    return LinkStatus(LinkCode::kProtocol, "controller sent something other than Hello first");
  if (LinkStatus valid = proto::ValidateHello(reply.hello(), ioct::v1::ROLE_CONTROLLER); !valid.ok())
    return valid;
  return std::unique_ptr<ControllerClient>(
      new ControllerClient(std::move(connection.value()), options, reply.hello().name()));
}

ControllerClient::ControllerClient(proto::Connection connection, const ControllerClientOptions& options,
                                   std::string name)
    : connection_(std::move(connection)), options_(options), controller_name_(std::move(name)) {
  thread_ = std::thread([this] { Run(); });
}

ControllerClient::~ControllerClient() {
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  if (thread_.joinable()) thread_.join();
}

LinkStatus ControllerClient::SendLocked(const ioct::v1::HostToController& message) {
  if (!link_status_.ok()) return link_status_;
  LinkStatus sent = connection_.Send(message, std::chrono::milliseconds(500));
  if (!sent.ok()) {
    link_status_ = sent;
    changed_.notify_all();
  }
  return sent;
}

LinkStatus ControllerClient::SendPlan(const ioct::v1::Plan& plan) {
  ioct::v1::HostToController message;
  *message.mutable_plan() = plan;
  std::lock_guard lock(mutex_);
  return SendLocked(message);
}

LinkStatus ControllerClient::SendAbort(const std::string& reason) {
  ioct::v1::HostToController message;
  message.mutable_abort()->set_reason(reason);
  std::lock_guard lock(mutex_);
  return SendLocked(message);
}

LinkStatus ControllerClient::ResetFaults(const proto::ApprovalKey& key, const std::string& reason,
                                         std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  std::unique_lock lock(mutex_);
  if (!state_) {
    return LinkStatus(LinkCode::kProtocol,
                      "no ControllerState received yet: no fault reset challenge to answer");
  }
  const std::uint64_t challenge = state_->fault_reset_challenge();
  ioct::v1::HostToController message;
  *message.mutable_fault_reset() = proto::SignFaultReset(challenge, key, reason);
  const std::size_t acks_before = acks_.size();
  const std::size_t rejects_before = rejects_.size();
  if (LinkStatus sent = SendLocked(message); !sent.ok()) return sent;
  for (;;) {
    for (std::size_t i = acks_before; i < acks_.size(); ++i) {
      if (acks_[i].command() == ioct::v1::ACKED_COMMAND_FAULT_RESET &&
          acks_[i].fault_reset_challenge() == challenge)
        return LinkStatus::Ok();
    }
    for (std::size_t i = rejects_before; i < rejects_.size(); ++i) {
      if (rejects_[i].fault_reset_challenge() == challenge) {
        return LinkStatus(LinkCode::kInvalid, "controller refused the fault reset (" +
                                                  ioct::v1::RejectCode_Name(rejects_[i].code()) +
                                                  "): " + rejects_[i].message());
      }
    }
    if (!link_status_.ok()) return link_status_;
    if (changed_.wait_until(lock, deadline) == std::cv_status::timeout) {
      return LinkStatus(LinkCode::kTimeout,
                        "no answer to the fault reset within " + std::to_string(timeout.count()) + " ms");
    }
  }
}

void ControllerClient::Run() {
  proto::HeartbeatSender heartbeats(options_.heartbeat_period);
  ioct::v1::ControllerToHost incoming;
  for (;;) {
    {
      std::lock_guard lock(mutex_);
      if (stop_ || !link_status_.ok()) return;
      ioct::v1::HostToController beat;
      if (heartbeats.Due(Clock::now(), beat.mutable_heartbeat())) {
        if (!SendLocked(beat).ok()) return;
      }
    }
    // Receive for a fraction of the period so heartbeats stay on time. Only this thread receives.
    const auto wait = std::max(std::chrono::milliseconds(1), options_.heartbeat_period / 4);
    LinkStatus got = connection_.Receive(&incoming, wait);
    std::lock_guard lock(mutex_);
    if (got.code() == LinkCode::kTimeout) continue;
    if (!got.ok()) {
      link_status_ = got;
      changed_.notify_all();
      return;
    }
    if (incoming.has_state()) {
      state_ = incoming.state();
      ++states_received_;
    } else if (incoming.has_reject()) {
      rejects_.push_back(incoming.reject());
    } else if (incoming.has_ack()) {
      acks_.push_back(incoming.ack());
    }
    changed_.notify_all();
  }
}

std::optional<ioct::v1::ControllerState> ControllerClient::latest_state() const {
  std::lock_guard lock(mutex_);
  return state_;
}

std::uint64_t ControllerClient::states_received() const {
  std::lock_guard lock(mutex_);
  return states_received_;
}

std::vector<ioct::v1::Reject> ControllerClient::rejects() const {
  std::lock_guard lock(mutex_);
  return rejects_;
}

std::vector<ioct::v1::Ack> ControllerClient::acks() const {
  std::lock_guard lock(mutex_);
  return acks_;
}

LinkStatus ControllerClient::link_status() const {
  std::lock_guard lock(mutex_);
  return link_status_;
}

LinkStatus ControllerClient::WaitForState(
    const std::function<bool(const ioct::v1::ControllerState&)>& predicate, std::uint64_t plan_id,
    std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  std::unique_lock lock(mutex_);
  const std::uint64_t states_before = states_received_;
  for (;;) {
    // Every reject for this plan id counts, also one that arrived before this call (between SendPlan and
    // here): plan ids are unique per plan, so an earlier reject cannot belong to another plan. A refused
    // fault reset (plan id 0) is ResetFaults' answer, not a plan's.
    for (std::size_t i = 0; i < rejects_.size(); ++i) {
      if (rejects_[i].plan_id() == plan_id && rejects_[i].fault_reset_challenge() == 0) {
        return LinkStatus(LinkCode::kInvalid, "controller rejected plan " + std::to_string(plan_id) + ": " +
                                                  rejects_[i].message());
      }
    }
    if (!link_status_.ok()) return link_status_;
    if (state_ && states_received_ > states_before && predicate(*state_)) return LinkStatus::Ok();
    if (changed_.wait_until(lock, deadline) == std::cv_status::timeout) {
      return LinkStatus(LinkCode::kTimeout,
                        "no matching controller state within " + std::to_string(timeout.count()) + " ms");
    }
  }
}

}  // namespace ioct::host
