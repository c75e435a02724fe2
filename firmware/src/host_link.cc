#include "ioct/firmware/host_link.h"

#include <cstdio>
#include <thread>

#include "ioct/firmware/state_message.h"
#include "ioct/proto/motion_validation.h"
#include "ioct/proto/protocol_version.h"

namespace ioct::firmware {
namespace {

constexpr auto kReceiveSlice = std::chrono::milliseconds(2);
constexpr auto kAcceptSlice = std::chrono::milliseconds(20);
constexpr auto kSendTimeout = std::chrono::milliseconds(200);

void Log(const char* level, const std::string& text) {
  std::fprintf(stderr, "ioct-controller: %s: %s\n", level, text.c_str());
  std::fflush(stderr);
}

ioct::v1::ControllerToHost HelloMessage() {
  ioct::v1::ControllerToHost message;
  ioct::v1::Hello* hello = message.mutable_hello();
  hello->set_protocol_version(ioct::proto::kProtocolVersion);
  hello->set_role(ioct::v1::ROLE_CONTROLLER);
  hello->set_name("ioct-controller 0.1");
  return message;
}

}  // namespace

HostLink::HostLink(ioct::proto::Listener listener, const ControllerConfig& config,
                   ioct::proto::ApprovalKey key, ControllerChannels& channels)
    : listener_(std::move(listener)),
      config_(config),
      key_(std::move(key)),
      acceptor_(config, key_, ioct::proto::DrawNonce()),
      channels_(channels) {}

void HostLink::Run(const std::atomic<bool>& stop) {
  while (!stop.load()) {
    (void)Forward(nullptr);  // nobody connected: log events, drop states
    ioct::proto::LinkResult<ioct::proto::Connection> accepted = listener_.Accept(kAcceptSlice);
    if (!accepted.ok()) {
      if (accepted.status().code() != ioct::proto::LinkCode::kTimeout)
        Log("warning", accepted.status().ToString());
      continue;
    }
    ioct::proto::Connection& connection = accepted.value();
    Log("info", "host connected from " + connection.peer());
    Serve(connection, stop);
    connection.Close();
    if (hello_seen_) {
      // Must arrive (it stops a running plan): the cyclic thread empties the queue every period.
      bool queued = PushCommand(HostCommand::Kind::kSessionEnded);
      for (int attempt = 0; !queued && attempt < 1000 && !stop.load(); ++attempt) {
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
        queued = PushCommand(HostCommand::Kind::kSessionEnded);
      }
      if (!queued) Log("error", "command queue full for 1 s: session end not delivered");
    }
    Log("info", "host " + connection.peer() + " disconnected");
  }
}

bool HostLink::PushCommand(HostCommand::Kind kind) {
  command_.kind = kind;
  command_.aborts_before = channels_.aborts.load(std::memory_order_acquire);
  return channels_.commands.TryPush(command_);
}

void HostLink::SendReject(ioct::proto::Connection& connection, ioct::v1::RejectCode code,
                          const std::string& message, std::uint64_t plan_id) {
  ioct::v1::ControllerToHost out;
  out.mutable_reject()->set_code(code);
  out.mutable_reject()->set_message(message);
  out.mutable_reject()->set_plan_id(plan_id);
  Log("info", "reject " + ioct::v1::RejectCode_Name(code) + ": " + message);
  (void)connection.Send(out, kSendTimeout);
}

void HostLink::RefuseExtraHosts() {
  ioct::proto::LinkResult<ioct::proto::Connection> extra = listener_.Accept(std::chrono::milliseconds(0));
  if (!extra.ok()) return;
  ioct::proto::Connection& connection = extra.value();
  (void)connection.Send(HelloMessage(), kSendTimeout);
  SendReject(connection, ioct::v1::REJECT_CODE_BUSY, "another host is connected; one host at a time");
  connection.Close();
}

void HostLink::Serve(ioct::proto::Connection& connection, const std::atomic<bool>& stop) {
  hello_seen_ = false;
  heartbeats_ = ioct::proto::HeartbeatSequence();
  // Drop what piled up while nobody listened: the host gets the current state, not history.
  StateSnapshot stale;
  while (channels_.states.TryPop(&stale)) {
  }
  if (const ioct::proto::LinkStatus sent = connection.Send(HelloMessage(), kSendTimeout); !sent.ok()) {
    Log("warning", "sending Hello: " + sent.ToString());
    return;
  }
  ioct::v1::HostToController message;
  const auto hello_deadline = std::chrono::steady_clock::now() + kHelloDeadline;
  auto last_message = std::chrono::steady_clock::now();
  while (!stop.load()) {
    const auto now = std::chrono::steady_clock::now();
    if (!hello_seen_ && now > hello_deadline) {
      SendReject(connection, ioct::v1::REJECT_CODE_PROTOCOL,
                 "no Hello within " + std::to_string(kHelloDeadline.count()) + " ms of connecting");
      return;
    }
    if (hello_seen_ && now - last_message > config_.session_idle_timeout) {
      SendReject(connection, ioct::v1::REJECT_CODE_PROTOCOL,
                 "no message for " + std::to_string(config_.session_idle_timeout.count()) +
                     " ms (session_idle_timeout_ms): session closed");
      return;
    }
    const ioct::proto::LinkStatus received = connection.Receive(&message, kReceiveSlice);
    if (received.ok()) {
      last_message = std::chrono::steady_clock::now();
      if (!Handle(connection, message)) return;
    } else if (received.code() == ioct::proto::LinkCode::kClosed) {
      return;
    } else if (received.code() != ioct::proto::LinkCode::kTimeout) {
      SendReject(connection, ioct::v1::REJECT_CODE_BAD_FRAME, received.ToString());
      return;
    }
    if (!Forward(&connection)) return;
    RefuseExtraHosts();
  }
}

bool HostLink::Handle(ioct::proto::Connection& connection, const ioct::v1::HostToController& message) {
  if (!hello_seen_) {
    if (message.body_case() != ioct::v1::HostToController::kHello) {
      SendReject(connection, ioct::v1::REJECT_CODE_PROTOCOL, "the first message must be Hello");
      return false;
    }
    const ioct::proto::LinkStatus valid = ioct::proto::ValidateHello(message.hello(), ioct::v1::ROLE_HOST);
    if (!valid.ok()) {
      SendReject(connection,
                 valid.code() == ioct::proto::LinkCode::kVersion ? ioct::v1::REJECT_CODE_UNSUPPORTED_VERSION
                                                                 : ioct::v1::REJECT_CODE_PROTOCOL,
                 valid.message());
      return false;
    }
    hello_seen_ = true;
    Log("info", "session started with '" + message.hello().name() + "'");
    return PushCommand(HostCommand::Kind::kSessionStarted);
  }
  switch (message.body_case()) {
    case ioct::v1::HostToController::kHello:
      SendReject(connection, ioct::v1::REJECT_CODE_PROTOCOL, "Hello was already received on this connection");
      return false;
    case ioct::v1::HostToController::kHeartbeat: {
      const ioct::proto::LinkStatus valid = heartbeats_.Accept(message.heartbeat());
      if (!valid.ok()) {
        SendReject(connection, ioct::v1::REJECT_CODE_INVALID_MESSAGE, valid.message());
        return false;
      }
      if (!PushCommand(HostCommand::Kind::kHeartbeat))
        Log("warning", "command queue full: heartbeat dropped");
      return true;
    }
    case ioct::v1::HostToController::kAbort:
      HandleAbort(connection, message.abort());
      return true;
    case ioct::v1::HostToController::kFaultReset:
      HandleFaultReset(connection, message.fault_reset());
      return true;
    case ioct::v1::HostToController::kPlan: {
      const ioct::v1::Plan& plan = message.plan();
      const PlanVerdict verdict = acceptor_.Accept(plan, latest_state_time_, &command_.plan);
      if (!verdict.accepted()) {
        SendReject(connection, verdict.code, verdict.message, plan.plan_id());
        return true;
      }
      if (!PushCommand(HostCommand::Kind::kStartPlan)) {
        SendReject(connection, ioct::v1::REJECT_CODE_BUSY, "command queue full", plan.plan_id());
        return true;
      }
      ++plans_accepted_;
      Log("info", "plan " + std::to_string(plan.plan_id()) + " accepted (" +
                      std::to_string(plan.segments_size()) + " segments)");
      return true;
    }
    case ioct::v1::HostToController::BODY_NOT_SET:
      SendReject(connection, ioct::v1::REJECT_CODE_INVALID_MESSAGE, "HostToController without a body");
      return false;
  }
  return true;
}

void HostLink::HandleAbort(ioct::proto::Connection& connection, const ioct::v1::Abort& abort) {
  channels_.aborts.fetch_add(1, std::memory_order_acq_rel);
  Log("info", "abort requested: " + abort.reason());
  ioct::v1::ControllerToHost out;
  out.mutable_ack()->set_command(ioct::v1::ACKED_COMMAND_ABORT);
  out.mutable_ack()->set_message("abort registered: a running plan stops under control in the next cycle");
  (void)connection.Send(out, kSendTimeout);
}

void HostLink::HandleFaultReset(ioct::proto::Connection& connection, const ioct::v1::FaultReset& reset) {
  const ioct::proto::LinkStatus valid = ioct::proto::VerifyFaultReset(reset, challenges_.current(), key_);
  ioct::v1::ControllerToHost out;
  ioct::v1::Reject* reject = out.mutable_reject();
  reject->set_fault_reset_challenge(reset.challenge());
  if (!valid.ok()) {
    reject->set_code(valid.code() == ioct::proto::LinkCode::kProtocol ? ioct::v1::REJECT_CODE_REPLAY
                                                                      : ioct::v1::REJECT_CODE_NOT_APPROVED);
    reject->set_message("fault reset refused: " + valid.message());
  } else {
    challenges_.Next();  // a valid signature opens one reset only, delivered or not
    command_.fault_reset_challenge = reset.challenge();
    Log("info", "fault reset requested: " + reset.reason());
    if (PushCommand(HostCommand::Kind::kFaultReset)) return;  // the cyclic thread answers
    reject->set_code(ioct::v1::REJECT_CODE_BUSY);
    reject->set_message("fault reset refused: command queue full; sign the new challenge and retry");
  }
  Log("info", "reject " + ioct::v1::RejectCode_Name(reject->code()) + ": " + reject->message());
  (void)connection.Send(out, kSendTimeout);
}

bool HostLink::Forward(ioct::proto::Connection* connection) {
  ControllerEvent event;
  while (channels_.events.TryPop(&event)) {
    const bool fault = event.kind == ControllerEvent::Kind::kFaultRaised ||
                       event.kind == ControllerEvent::Kind::kFaultUpdated;
    Log(fault ? "warning" : "info", DescribeEvent(event));
    if (connection == nullptr) continue;
    if (event.kind == ControllerEvent::Kind::kPlanRejected) {
      ioct::v1::ControllerToHost out;
      *out.mutable_reject() = ToReject(event);
      if (!connection->Send(out, kSendTimeout).ok()) return false;
    } else if (event.kind == ControllerEvent::Kind::kFaultResetDone ||
               event.kind == ControllerEvent::Kind::kFaultResetRefused) {
      if (!connection->Send(FaultResetAnswer(event), kSendTimeout).ok()) return false;
    }
  }
  StateSnapshot snapshot;
  ioct::v1::ControllerToHost out;
  while (channels_.states.TryPop(&snapshot)) {
    latest_state_time_ = snapshot.time;
    if (!logged_any_state_ || snapshot.operating_state != last_logged_state_) {
      Log("info", std::string("operating state ") +
                      ioct::v1::OperatingState_Name(ToProtoOperatingState(snapshot.operating_state)));
      last_logged_state_ = snapshot.operating_state;
      logged_any_state_ = true;
    }
    if (connection == nullptr) continue;
    ToControllerState(snapshot, config_, out.mutable_state());
    out.mutable_state()->set_fault_reset_challenge(challenges_.current());
    out.mutable_state()->set_approval_nonce(acceptor_.nonce());
    const ioct::proto::LinkStatus sent = connection->Send(out, kSendTimeout);
    if (!sent.ok()) {
      Log("warning", "sending ControllerState: " + sent.ToString());
      return false;
    }
  }
  return true;
}

}  // namespace ioct::firmware
