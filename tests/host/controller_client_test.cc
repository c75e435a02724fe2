#include "ioct/host/controller_client.h"

#include <doctest/doctest.h>

#include <atomic>
#include <optional>
#include <thread>

#include "controller_peer.h"
#include "ioct/proto/fault_reset.h"
#include "ioct/proto/frame_codec.h"
#include "ioct/proto/protocol_version.h"

namespace ioct::host {
namespace {

using namespace std::chrono_literals;

const proto::ApprovalKey& Key() {
  static const proto::ApprovalKey key = proto::ApprovalKey::FromHex(std::string(64, 'a'));
  return key;
}

// A minimal controller peer: Hello and a state with a fault reset challenge, then counts heartbeats,
// rejects unsigned plans, reports a signed one as completed, and checks fault resets as the controller
// does (ioct::proto::VerifyFaultReset against Key()): an Ack and a new challenge, or a Reject.
class FakeController {
 public:
  FakeController() {
    listener_ = testing::ListenForHost();
    thread_ = std::thread([this] { Run(); });
  }
  ~FakeController() {
    stop_ = true;
    thread_.join();
  }
  std::string endpoint() const { return listener_->endpoint().ToString(); }
  std::atomic<int> heartbeats{0};
  std::atomic<int> plans{0};
  std::atomic<int> aborts{0};

 private:
  void Run() {
    std::optional<proto::Connection> opened = testing::AcceptAsController(*listener_);
    if (!opened) return;
    proto::Connection& link = *opened;
    ioct::v1::HostToController in;
    std::uint64_t challenge = 1234;
    ioct::v1::ControllerToHost first_state;
    first_state.mutable_state()->set_fault_reset_challenge(challenge);
    if (!link.Send(first_state).ok()) return;
    while (!stop_) {
      const proto::LinkStatus got = link.Receive(&in, 20ms);
      if (got.code() == proto::LinkCode::kTimeout) continue;
      if (!got.ok()) return;
      ioct::v1::ControllerToHost out;
      if (in.has_heartbeat()) {
        ++heartbeats;
        continue;
      }
      if (in.has_abort()) {
        ++aborts;
        continue;
      }
      if (in.has_fault_reset()) {
        const proto::LinkStatus valid = proto::VerifyFaultReset(in.fault_reset(), challenge, Key());
        if (valid.ok()) {
          out.mutable_ack()->set_command(ioct::v1::ACKED_COMMAND_FAULT_RESET);
          out.mutable_ack()->set_fault_reset_challenge(challenge);
          if (!link.Send(out).ok()) return;
          out.mutable_state()->set_fault_reset_challenge(++challenge);
        } else {
          out.mutable_reject()->set_code(ioct::v1::REJECT_CODE_NOT_APPROVED);
          out.mutable_reject()->set_message(valid.message());
          out.mutable_reject()->set_fault_reset_challenge(in.fault_reset().challenge());
        }
        if (!link.Send(out).ok()) return;
        continue;
      }
      if (!in.has_plan()) continue;
      ++plans;
      if (in.plan().approval_token().empty()) {
        out.mutable_reject()->set_code(ioct::v1::REJECT_CODE_NOT_APPROVED);
        out.mutable_reject()->set_message("missing approval token");
        out.mutable_reject()->set_plan_id(in.plan().plan_id());
      } else {
        auto* state = out.mutable_state();
        state->set_operating_state(ioct::v1::OPERATING_STATE_ENABLED);
        state->set_active_plan_id(in.plan().plan_id());
        state->set_plans_completed(1);
      }
      if (!link.Send(out).ok()) return;
    }
  }
  std::unique_ptr<proto::Listener> listener_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

// Waits until the client's latest state satisfies `predicate` (held already or arriving within 2 s):
// WaitForState waits for a state newer than its call, and the fake's states may arrive before it.
template <typename Predicate>
bool LatestStateBecomes(const ControllerClient& client, Predicate predicate) {
  const auto deadline = std::chrono::steady_clock::now() + 2s;
  while (std::chrono::steady_clock::now() < deadline) {
    if (const auto state = client.latest_state(); state && predicate(*state)) return true;
    std::this_thread::sleep_for(5ms);
  }
  return false;
}

// A client of `controller` with the default options.
std::unique_ptr<ControllerClient> ConnectTo(const FakeController& controller) {
  ControllerClientOptions options;
  options.endpoint = controller.endpoint();
  auto client = ControllerClient::Connect(options);
  REQUIRE_MESSAGE(client.ok(), client.status().ToString());
  return std::move(client.value());
}

TEST_CASE("ControllerClient sends heartbeats at its period and gets a signed plan completed") {
  FakeController controller;
  ControllerClientOptions options;
  options.endpoint = controller.endpoint();
  options.heartbeat_period = 10ms;
  const auto connect_start = std::chrono::steady_clock::now();
  auto client = ControllerClient::Connect(options);
  REQUIRE_MESSAGE(client.ok(), client.status().ToString());
  CHECK(client.value()->controller_name() == "fake-controller");
  std::this_thread::sleep_for(300ms);
  // Counted against the time that really passed (a loaded machine oversleeps): never faster than the
  // period, and at least a third of the periods (a missing or stalled sender sends none).
  const int heartbeats = controller.heartbeats.load();
  const double periods = std::chrono::duration<double>(std::chrono::steady_clock::now() - connect_start) /
                         options.heartbeat_period;
  CHECK_MESSAGE(heartbeats >= periods / 3.0, heartbeats, " heartbeats in ", periods, " periods");
  CHECK_MESSAGE(heartbeats <= periods + 2.0, heartbeats, " heartbeats in ", periods, " periods");
  ioct::v1::Plan plan;
  plan.set_plan_id(42);
  plan.set_approval_token("signed");
  REQUIRE(client.value()->SendPlan(plan).ok());
  // The fake answers at once, possibly before a WaitForState call would begin (it waits for a newer
  // state): failed 2 of 3 full ctest runs this way.
  CHECK(LatestStateBecomes(*client.value(), [](const ioct::v1::ControllerState& state) {
    return state.plans_completed() >= 1 && state.active_plan_id() == 42;
  }));
  REQUIRE(client.value()->SendAbort("test over").ok());
  const auto abort_deadline = std::chrono::steady_clock::now() + 2s;
  while (controller.aborts.load() == 0 && std::chrono::steady_clock::now() < abort_deadline)
    std::this_thread::sleep_for(5ms);
  std::this_thread::sleep_for(20ms);  // a second (duplicated) Abort would arrive by now
  CHECK(controller.aborts.load() == 1);
}

TEST_CASE("ControllerClient reports the controller's reject of an unapproved plan") {
  FakeController controller;
  const std::unique_ptr<ControllerClient> client = ConnectTo(controller);
  // The fake's first state (sent after Hello) is in before the plan goes out: no later state satisfies
  // the wait below, only the reject answers it.
  REQUIRE(LatestStateBecomes(*client, [](const auto&) { return true; }));
  ioct::v1::Plan plan;
  plan.set_plan_id(43);
  REQUIRE(client->SendPlan(plan).ok());
  const proto::LinkStatus status =
      client->WaitForState([](const ioct::v1::ControllerState&) { return true; }, 43, 2000ms);
  CHECK(status.code() == proto::LinkCode::kInvalid);
  CHECK(status.message().find("missing approval token") != std::string::npos);
  CHECK(client->rejects().size() == 1);
}

TEST_CASE("ControllerClient signs the controller's challenge for a fault reset and reports a refusal") {
  FakeController controller;
  const std::unique_ptr<ControllerClient> client = ConnectTo(controller);
  ControllerClient& c = *client;
  REQUIRE(LatestStateBecomes(c, [](const auto& s) { return s.fault_reset_challenge() == 1234; }));
  const proto::LinkStatus reset = c.ResetFaults(Key(), "operator checked the drives", 2000ms);
  CHECK_MESSAGE(reset.ok(), reset.ToString());
  REQUIRE(c.acks().size() == 1);
  CHECK(c.acks()[0].fault_reset_challenge() == 1234);
  REQUIRE(LatestStateBecomes(c, [](const auto& s) { return s.fault_reset_challenge() == 1235; }));
  const proto::LinkStatus forged =
      c.ResetFaults(proto::ApprovalKey::FromHex(std::string(64, 'b')), "no key", 2000ms);
  CHECK(forged.code() == proto::LinkCode::kInvalid);
  CHECK(forged.message().find("NOT_APPROVED") != std::string::npos);
  CHECK(forged.message().find("does not match") != std::string::npos);
  // The refused reset (plan id 0) is not a reject of a plan: waiting for a state still works.
  CHECK(c.WaitForState([](const auto&) { return true; }, 0, 200ms).code() != proto::LinkCode::kInvalid);
}

TEST_CASE("ControllerClient fails to connect where no controller listens") {
  ControllerClientOptions options;
  options.endpoint = "tcp:127.0.0.1:1";
  options.connect_timeout = 200ms;
  CHECK_FALSE(ControllerClient::Connect(options).ok());
  options.heartbeat_period = 0ms;
  CHECK_THROWS_AS((void)ControllerClient::Connect(options), std::invalid_argument);
}

}  // namespace
}  // namespace ioct::host
