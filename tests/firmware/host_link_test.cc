#include "ioct/firmware/host_link.h"

#include <doctest/doctest.h>
#include <unistd.h>

#include <memory>
#include <thread>

#include "ioct/firmware/mock_joint_bus.h"
#include "ioct/firmware/motion_controller.h"
#include "ioct/proto/fault_reset.h"
#include "ioct/proto/frame_codec.h"
#include "ioct/proto/protocol_version.h"

using namespace ioct::firmware;
using std::chrono::milliseconds;

namespace {

const ioct::proto::ApprovalKey& Key() {
  static const ioct::proto::ApprovalKey key = ioct::proto::ApprovalKey::FromHex(std::string(64, 'c'));
  return key;
}

// A HostLink serving on a free loopback port in its own thread; the test is the host.
struct LinkRig {
  std::unique_ptr<ControllerChannels> channels = std::make_unique<ControllerChannels>();
  std::atomic<bool> stop{false};
  std::unique_ptr<HostLink> link;
  std::thread thread;

  explicit LinkRig(const ControllerConfig& config = DefaultControllerConfig()) {
    auto endpoint = ioct::proto::Endpoint::Parse("tcp:127.0.0.1:0");
    auto listener = ioct::proto::Listener::Listen(endpoint.value(), ioct::proto::kMaxMotionMessageBytes);
    REQUIRE(listener.ok());
    link = std::make_unique<HostLink>(std::move(listener.value()), config, Key(), *channels);
    thread = std::thread([this] { link->Run(stop); });
  }
  ~LinkRig() {
    stop = true;
    thread.join();
  }
  ioct::proto::Connection Connect() {
    auto connection = ioct::proto::Connection::Connect(link->endpoint(), ioct::proto::kMaxMotionMessageBytes,
                                                       milliseconds(2000));
    REQUIRE(connection.ok());
    ioct::v1::ControllerToHost hello;
    REQUIRE(connection.value().Receive(&hello, milliseconds(2000)).ok());
    CHECK(hello.has_hello());
    CHECK(hello.hello().role() == ioct::v1::ROLE_CONTROLLER);
    return std::move(connection.value());
  }
  static void SendHello(ioct::proto::Connection& connection) {
    ioct::v1::HostToController hello;
    hello.mutable_hello()->set_protocol_version(ioct::proto::kProtocolVersion);
    hello.mutable_hello()->set_role(ioct::v1::ROLE_HOST);
    REQUIRE(connection.Send(hello).ok());
  }
  // Connects, says Hello and takes the session's kSessionStarted from the queue.
  ioct::proto::Connection StartSession() {
    ioct::proto::Connection connection = Connect();
    SendHello(connection);
    HostCommand command;
    REQUIRE(NextCommand(&command));
    CHECK(command.kind == HostCommand::Kind::kSessionStarted);
    return connection;
  }
  // Waits until the command queue holds `count` commands (the cyclic thread is not taking them).
  bool WaitForQueued(std::size_t count) {
    for (int i = 0; i < 400; ++i) {
      if (channels->commands.size_approx() >= count) return true;
      std::this_thread::sleep_for(milliseconds(5));
    }
    return false;
  }
  // Receives until a message satisfies `predicate`; false after `timeout`.
  template <typename Predicate>
  static bool ReceiveUntil(ioct::proto::Connection& connection, Predicate predicate,
                           ioct::v1::ControllerToHost* out, milliseconds timeout = milliseconds(2000)) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < deadline) {
      if (connection.Receive(out, milliseconds(50)).ok() && predicate(*out)) return true;
    }
    return false;
  }
  // Receives until a ControllerState arrives: the scope of an approval given now (its nonce, valid 10 s
  // from its time).
  static ioct::proto::ApprovalScope ScopeFromNextState(ioct::proto::Connection& connection) {
    ioct::v1::ControllerToHost state;
    REQUIRE(ReceiveUntil(connection, [](const ioct::v1::ControllerToHost& m) { return m.has_state(); }, &state));
    CHECK(state.state().approval_nonce() != 0);
    return ioct::proto::ScopeFromState(state.state(), std::chrono::seconds(10));
  }
  // Waits for the next command the link queues for the cyclic thread.
  bool NextCommand(HostCommand* command) {
    for (int i = 0; i < 200; ++i) {
      if (channels->commands.TryPop(command)) return true;
      std::this_thread::sleep_for(milliseconds(5));
    }
    return false;
  }
};

// A signed one-segment plan from the origin along +x: 100 um at 100 um/s (about a second).
ioct::v1::HostToController SignedPlan(std::uint64_t plan_id, const ioct::proto::ApprovalScope& scope) {
  ioct::v1::HostToController message;
  ioct::v1::Plan* plan = message.mutable_plan();
  plan->set_plan_id(plan_id);
  ioct::v1::TrajectorySegment* segment = plan->add_segments();
  segment->set_sequence_number(1);
  segment->set_phase(ioct::v1::PHASE_FREE_SPACE);
  segment->mutable_start_r_um()->set_x_um(0);
  segment->mutable_end_r_um()->set_x_um(100);
  segment->set_max_speed_um_per_s(100);
  segment->set_max_accel_um_per_s2(1000);
  segment->set_contact_arc_length_um(-1);
  ioct::proto::SignPlan(plan, scope, Key());
  return message;
}

}  // namespace

TEST_CASE("HostLink rejects a host that sends anything before Hello and closes the connection") {
  LinkRig rig;
  ioct::proto::Connection connection = rig.Connect();
  ioct::v1::HostToController heartbeat;
  heartbeat.mutable_heartbeat()->set_counter(1);
  REQUIRE(connection.Send(heartbeat).ok());
  ioct::v1::ControllerToHost answer;
  REQUIRE(connection.Receive(&answer, milliseconds(2000)).ok());
  REQUIRE(answer.has_reject());
  CHECK(answer.reject().code() == ioct::v1::REJECT_CODE_PROTOCOL);
  CHECK(connection.Receive(&answer, milliseconds(2000)).code() == ioct::proto::LinkCode::kClosed);
}

TEST_CASE("HostLink rejects another protocol version") {
  LinkRig rig;
  ioct::proto::Connection connection = rig.Connect();
  ioct::v1::HostToController hello;
  hello.mutable_hello()->set_protocol_version(ioct::proto::kProtocolVersion + 1);
  hello.mutable_hello()->set_role(ioct::v1::ROLE_HOST);
  REQUIRE(connection.Send(hello).ok());
  ioct::v1::ControllerToHost answer;
  REQUIRE(connection.Receive(&answer, milliseconds(2000)).ok());
  CHECK(answer.reject().code() == ioct::v1::REJECT_CODE_UNSUPPORTED_VERSION);
}

TEST_CASE("HostLink starts a session, forwards heartbeats and accepted plans, and rejects unapproved ones") {
  LinkRig rig;
  ioct::proto::Connection connection = rig.Connect();
  LinkRig::SendHello(connection);
  HostCommand command;
  REQUIRE(rig.NextCommand(&command));
  CHECK(command.kind == HostCommand::Kind::kSessionStarted);

  ioct::v1::HostToController message;
  message.mutable_heartbeat()->set_counter(1);
  REQUIRE(connection.Send(message).ok());
  REQUIRE(rig.NextCommand(&command));
  CHECK(command.kind == HostCommand::Kind::kHeartbeat);

  StateSnapshot snapshot;
  snapshot.time = TimePoint{} + std::chrono::seconds(5);
  REQUIRE(rig.channels->states.TryPush(snapshot));
  const ioct::proto::ApprovalScope scope = LinkRig::ScopeFromNextState(connection);
  CHECK(scope.expires_controller_ns == 15'000'000'000);
  message = SignedPlan(77, scope);
  ioct::v1::Plan* plan = message.mutable_plan();
  const std::string token = plan->approval_token();
  plan->set_approval_token(std::string(32, 'z'));
  REQUIRE(connection.Send(message).ok());
  ioct::v1::ControllerToHost answer;
  REQUIRE(connection.Receive(&answer, milliseconds(2000)).ok());
  REQUIRE(answer.has_reject());
  CHECK(answer.reject().code() == ioct::v1::REJECT_CODE_NOT_APPROVED);
  CHECK(answer.reject().plan_id() == 77);

  plan->set_approval_token(token);
  REQUIRE(connection.Send(message).ok());
  REQUIRE(rig.NextCommand(&command));
  CHECK(command.kind == HostCommand::Kind::kStartPlan);
  CHECK(command.plan.plan_id == 77);
  CHECK(command.plan.segments[0].end_R_um.x() == 100.0);
}

TEST_CASE("HostLink refuses a plan approved for another controller start, and one whose approval expired") {
  LinkRig rig;
  ioct::proto::Connection connection = rig.StartSession();
  StateSnapshot snapshot;
  snapshot.time = TimePoint{} + std::chrono::seconds(5);
  REQUIRE(rig.channels->states.TryPush(snapshot));
  const ioct::proto::ApprovalScope scope = LinkRig::ScopeFromNextState(connection);
  ioct::v1::ControllerToHost answer;
  auto reject_of = [&](std::uint64_t plan_id) {
    return [plan_id](const ioct::v1::ControllerToHost& m) { return m.has_reject() && m.reject().plan_id() == plan_id; };
  };
  // Signed for another start: what a plan recorded before a restart carries.
  REQUIRE(connection.Send(SignedPlan(90, {scope.nonce + 1, scope.expires_controller_ns})).ok());
  REQUIRE(LinkRig::ReceiveUntil(connection, reject_of(90), &answer));
  CHECK(answer.reject().code() == ioct::v1::REJECT_CODE_REPLAY);
  // Expired by the time it arrives: the controller's clock has moved on 11 s.
  snapshot.time += std::chrono::seconds(11);
  REQUIRE(rig.channels->states.TryPush(snapshot));
  (void)LinkRig::ScopeFromNextState(connection);
  REQUIRE(connection.Send(SignedPlan(91, scope)).ok());
  REQUIRE(LinkRig::ReceiveUntil(connection, reject_of(91), &answer));
  CHECK(answer.reject().code() == ioct::v1::REJECT_CODE_NOT_APPROVED);
  CHECK(answer.reject().message().find("expired") != std::string::npos);
  HostCommand command;
  CHECK_FALSE(rig.channels->commands.TryPop(&command));
}

TEST_CASE("HostLink sends the cyclic thread's snapshots as ControllerState and its refusals as Reject") {
  LinkRig rig;
  ioct::proto::Connection connection = rig.StartSession();
  StateSnapshot snapshot;
  snapshot.operating_state = OperatingState::kFault;
  snapshot.joint_count = 3;
  snapshot.fault_count = 1;
  snapshot.faults[0] = FaultRecord{FaultCode::kFollowingError, 2, 120.5, 100.0, 0};
  REQUIRE(rig.channels->states.TryPush(snapshot));
  ControllerEvent event;
  event.kind = ControllerEvent::Kind::kPlanRejected;
  event.reason = ControllerEvent::Reason::kStartMismatch;
  event.plan_id = 5;
  event.value = 42.0;
  event.limit = 10.0;
  REQUIRE(rig.channels->events.TryPush(event));
  bool saw_state = false, saw_reject = false;
  ioct::v1::ControllerToHost answer;
  for (int i = 0; i < 10 && !(saw_state && saw_reject); ++i) {
    if (!connection.Receive(&answer, milliseconds(500)).ok()) continue;
    if (answer.has_state()) {
      saw_state = true;
      CHECK(answer.state().operating_state() == ioct::v1::OPERATING_STATE_FAULT);
      REQUIRE(answer.state().faults_size() == 1);
      CHECK(answer.state().faults(0).code() == "FOLLOWING_ERROR");
      CHECK(answer.state().faults(0).node_id() == 2);
      CHECK(answer.state().faults(0).message().find("120.5 um exceeds the limit of 100 um") !=
            std::string::npos);
    }
    if (answer.has_reject()) {
      saw_reject = true;
      CHECK(answer.reject().code() == ioct::v1::REJECT_CODE_OUT_OF_LIMITS);
      CHECK(answer.reject().message().find("42 um from the current setpoint") != std::string::npos);
    }
  }
  CHECK(saw_state);
  CHECK(saw_reject);
}

TEST_CASE("HostLink never drops an Abort: with the command queue full the running plan still stops") {
  LinkRig rig;
  const ControllerConfig config = DefaultControllerConfig();
  MockJointBus bus(3);
  MotionController controller(config, bus, *rig.channels, SafetyIoSource::kSimulated);
  TimePoint now = TimePoint{} + std::chrono::seconds(1);
  auto tick = [&](int count) {
    for (int i = 0; i < count; ++i) {
      now += config.period;
      controller.Tick(now);
    }
  };
  tick(3);
  REQUIRE(controller.operating_state() == OperatingState::kEnabled);
  ioct::proto::Connection connection = rig.Connect();
  LinkRig::SendHello(connection);
  REQUIRE(rig.WaitForQueued(1));  // the session's start
  tick(10);                       // takes it; one state period: a ControllerState with the nonce to sign for
  const ioct::proto::ApprovalScope scope = LinkRig::ScopeFromNextState(connection);
  REQUIRE(connection.Send(SignedPlan(81, scope)).ok());
  REQUIRE(rig.WaitForQueued(1));
  tick(10);
  REQUIRE(controller.busy());
  // The cyclic thread stalls; the host keeps sending heartbeats until the queue is full, then aborts.
  ioct::v1::HostToController message;
  for (std::uint64_t counter = 1; counter <= rig.channels->commands.capacity() + 4; ++counter) {
    message.mutable_heartbeat()->set_counter(counter);
    REQUIRE(connection.Send(message).ok());
  }
  REQUIRE(rig.WaitForQueued(rig.channels->commands.capacity()));
  message.mutable_abort()->set_reason("surgeon pressed abort");
  REQUIRE(connection.Send(message).ok());
  ioct::v1::ControllerToHost answer;
  CHECK(LinkRig::ReceiveUntil(
      connection,
      [](const ioct::v1::ControllerToHost& m) {
        return m.has_ack() && m.ack().command() == ioct::v1::ACKED_COMMAND_ABORT;
      },
      &answer));
  tick(30);  // 60 ms: the queued heartbeats keep the watchdog fed; the stop ramp takes 10 ms
  CHECK_FALSE(controller.busy());
  CHECK(controller.operating_state() == OperatingState::kEnabled);
  CHECK(controller.snapshot().fault_count == 0);
}

TEST_CASE("HostLink refuses a fault reset with a bad signature or a used challenge and queues a valid one") {
  LinkRig rig;
  ioct::proto::Connection connection = rig.StartSession();
  HostCommand command;
  StateSnapshot snapshot;
  REQUIRE(rig.channels->states.TryPush(snapshot));
  ioct::v1::ControllerToHost answer;
  REQUIRE(LinkRig::ReceiveUntil(
      connection, [](const auto& m) { return m.has_state(); }, &answer));
  const std::uint64_t challenge = answer.state().fault_reset_challenge();
  CHECK(challenge != 0);

  const auto reject_of = [](const ioct::v1::ControllerToHost& m) { return m.has_reject(); };
  ioct::v1::HostToController message;
  const ioct::proto::ApprovalKey other_key = ioct::proto::ApprovalKey::FromHex(std::string(64, 'd'));
  *message.mutable_fault_reset() = ioct::proto::SignFaultReset(challenge, other_key, "no key");
  REQUIRE(connection.Send(message).ok());
  REQUIRE(LinkRig::ReceiveUntil(connection, reject_of, &answer));
  CHECK(answer.reject().code() == ioct::v1::REJECT_CODE_NOT_APPROVED);
  CHECK(answer.reject().fault_reset_challenge() == challenge);
  CHECK(answer.reject().message().find("signature does not match") != std::string::npos);

  *message.mutable_fault_reset() = ioct::proto::SignFaultReset(challenge, Key(), "operator");
  REQUIRE(connection.Send(message).ok());
  REQUIRE(rig.NextCommand(&command));
  CHECK(command.kind == HostCommand::Kind::kFaultReset);
  CHECK(command.fault_reset_challenge == challenge);

  REQUIRE(connection.Send(message).ok());  // the same signed reset again
  REQUIRE(LinkRig::ReceiveUntil(connection, reject_of, &answer));
  CHECK(answer.reject().code() == ioct::v1::REJECT_CODE_REPLAY);
  CHECK(answer.reject().message().find("stale or replayed") != std::string::npos);
  CHECK_FALSE(rig.channels->commands.TryPop(&command));

  // The cyclic thread's answer goes back to the host; the next state carries a new challenge.
  ControllerEvent event;
  event.kind = ControllerEvent::Kind::kFaultResetDone;
  event.fault_reset_challenge = challenge;
  REQUIRE(rig.channels->events.TryPush(event));
  REQUIRE(rig.channels->states.TryPush(snapshot));
  REQUIRE(LinkRig::ReceiveUntil(
      connection, [](const auto& m) { return m.has_ack(); }, &answer));
  CHECK(answer.ack().command() == ioct::v1::ACKED_COMMAND_FAULT_RESET);
  CHECK(answer.ack().fault_reset_challenge() == challenge);
  REQUIRE(LinkRig::ReceiveUntil(
      connection, [](const auto& m) { return m.has_state(); }, &answer));
  CHECK(answer.state().fault_reset_challenge() != challenge);
}

TEST_CASE("HostLink closes a connection that completes no Hello within a second, and serves the next host") {
  LinkRig rig;
  ioct::proto::Connection silent = rig.Connect();
  const auto connected = std::chrono::steady_clock::now();
  ioct::v1::ControllerToHost answer;
  REQUIRE(LinkRig::ReceiveUntil(
      silent, [](const auto& m) { return m.has_reject(); }, &answer, milliseconds(3000)));
  CHECK(answer.reject().code() == ioct::v1::REJECT_CODE_PROTOCOL);
  CHECK(std::chrono::steady_clock::now() - connected < milliseconds(1500));
  // One that sends 3 bytes of a frame (a size prefix of 100 bytes and two of them), then nothing.
  ioct::proto::Connection partial = rig.Connect();
  const auto partial_since = std::chrono::steady_clock::now();
  const unsigned char three_bytes[3] = {100, 0x0a, 0x02};
  REQUIRE(::write(partial.fd(), three_bytes, sizeof three_bytes) == 3);
  REQUIRE(LinkRig::ReceiveUntil(
      partial, [](const auto& m) { return m.has_reject(); }, &answer, milliseconds(3000)));
  CHECK(answer.reject().code() == ioct::v1::REJECT_CODE_PROTOCOL);
  CHECK(std::chrono::steady_clock::now() - partial_since < milliseconds(1500));
  const ioct::proto::Connection host = rig.StartSession();  // the real host's session starts
}

TEST_CASE("HostLink closes a session that goes silent after its Hello, ends it, and serves the next host") {
  ControllerConfig config = DefaultControllerConfig();
  config.session_idle_timeout = milliseconds(300);
  config.Validate();
  LinkRig rig(config);
  ioct::proto::Connection quiet = rig.StartSession();
  const auto started = std::chrono::steady_clock::now();
  ioct::v1::ControllerToHost answer;
  // It keeps the one host slot while it talks (heartbeats for 0.5 s)...
  ioct::v1::HostToController heartbeat;
  for (std::uint64_t counter = 1; counter <= 10; ++counter) {
    heartbeat.mutable_heartbeat()->set_counter(counter);
    REQUIRE(quiet.Send(heartbeat).ok());
    std::this_thread::sleep_for(milliseconds(50));
  }
  HostCommand command;
  while (rig.channels->commands.TryPop(&command)) CHECK(command.kind == HostCommand::Kind::kHeartbeat);
  // ... and loses it 300 ms after its last message.
  REQUIRE(LinkRig::ReceiveUntil(
      quiet, [](const auto& m) { return m.has_reject(); }, &answer, milliseconds(3000)));
  CHECK(answer.reject().code() == ioct::v1::REJECT_CODE_PROTOCOL);
  CHECK(answer.reject().message().find("session_idle_timeout_ms") != std::string::npos);
  CHECK(std::chrono::steady_clock::now() - started >= milliseconds(750));
  REQUIRE(rig.NextCommand(&command));
  CHECK(command.kind == HostCommand::Kind::kSessionEnded);  // a running plan would stop
  const ioct::proto::Connection next = rig.StartSession();
}
