// ControllerRobotLink (host/service/controller_robot_link.h) against a controller peer on a loopback
// socket that speaks motion.proto: a plan that completes, one the controller rejects, one that never ends
// (the motion timeout), an Abort from another thread while a plan runs, and no session at all.

#include "ioct/host/service/controller_robot_link.h"

#include <doctest/doctest.h>

#include <atomic>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>

#include "../host/controller_peer.h"
#include "ioct/proto/connection.h"
#include "ioct/proto/frame_codec.h"
#include "ioct/proto/protocol_version.h"

namespace ioct::host::service {
namespace {

using namespace std::chrono_literals;

// A controller peer: Hello, then a state every 10 ms. A plan makes it busy; plan id `reject_id` is
// rejected instead; a plan completes after `complete_after` unless that is zero (it then runs until an
// Abort, which ends it without completing it, as the controller's controlled stop does).
class FakeController {
 public:
  explicit FakeController(std::chrono::milliseconds complete_after, std::uint64_t reject_id = 0)
      : complete_after_(complete_after), reject_id_(reject_id) {
    listener_ = testing::ListenForHost();
    thread_ = std::thread([this] { Run(); });
  }
  ~FakeController() {
    stop_ = true;
    thread_.join();
  }
  std::string endpoint() const { return listener_->endpoint().ToString(); }
  std::atomic<int> plans{0};
  std::atomic<int> aborts{0};

 private:
  void Run() {
    std::optional<proto::Connection> opened = testing::AcceptAsController(*listener_);
    if (!opened) return;
    proto::Connection& link = *opened;
    ioct::v1::HostToController in;
    ioct::v1::ControllerState state;
    state.set_operating_state(ioct::v1::OPERATING_STATE_ENABLED);
    state.set_approval_nonce(77);
    state.set_controller_time_ns(5'000'000'000);
    state.mutable_measured_cp_r_um()->set_x_um(1.0);
    state.mutable_measured_cp_r_um()->set_y_um(2.0);
    state.mutable_measured_cp_r_um()->set_z_um(3.0);
    auto busy_since = std::chrono::steady_clock::now();
    auto next_state = std::chrono::steady_clock::now();
    while (!stop_) {
      if (std::chrono::steady_clock::now() >= next_state) {
        if (state.is_busy() && complete_after_.count() > 0 &&
            std::chrono::steady_clock::now() - busy_since >= complete_after_) {
          state.set_is_busy(false);
          state.set_plans_completed(state.plans_completed() + 1);
        }
        ioct::v1::ControllerToHost out;
        *out.mutable_state() = state;
        if (!link.Send(out).ok()) return;
        next_state += 10ms;
      }
      const proto::LinkStatus got = link.Receive(&in, 2ms);
      if (got.code() == proto::LinkCode::kTimeout) continue;
      if (!got.ok()) return;
      if (in.has_abort()) {
        ++aborts;
        state.set_is_busy(false);  // a controlled stop: not completed
        ioct::v1::ControllerToHost ack;
        ack.mutable_ack()->set_command(ioct::v1::ACKED_COMMAND_ABORT);
        if (!link.Send(ack).ok()) return;
      } else if (in.has_plan()) {
        ++plans;
        if (in.plan().plan_id() == reject_id_) {
          ioct::v1::ControllerToHost out;
          out.mutable_reject()->set_code(ioct::v1::REJECT_CODE_NOT_APPROVED);
          out.mutable_reject()->set_message("not approved");
          out.mutable_reject()->set_plan_id(in.plan().plan_id());
          if (!link.Send(out).ok()) return;
        } else {
          state.set_is_busy(true);
          state.set_active_plan_id(in.plan().plan_id());
          busy_since = std::chrono::steady_clock::now();
        }
      }
    }
  }
  std::chrono::milliseconds complete_after_;
  std::uint64_t reject_id_;
  std::unique_ptr<proto::Listener> listener_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

ControllerRobotLinkOptions OptionsFor(const FakeController& controller, std::chrono::milliseconds timeout) {
  ControllerRobotLinkOptions options;
  options.client.endpoint = controller.endpoint();
  options.client.heartbeat_period = 10ms;
  options.motion_timeout = timeout;
  options.settle = 20ms;
  return options;
}

ioct::v1::Plan PlanWithId(std::uint64_t id) {
  ioct::v1::Plan plan;
  plan.set_plan_id(id);
  plan.set_approval_token("signed");
  return plan;
}

bool WaitForFirstState(const ControllerRobotLink& link) {
  for (int n = 0; n < 200; ++n) {
    if (link.LatestState().approval_nonce() == 77) return true;
    std::this_thread::sleep_for(10ms);
  }
  return false;
}

TEST_CASE("ControllerRobotLink reports the controller's tip and scope and waits for a plan to complete") {
  FakeController controller(150ms);
  ControllerRobotLink link(OptionsFor(controller, 5000ms));
  REQUIRE(link.Connect().ok());
  REQUIRE(WaitForFirstState(link));
  CHECK(link.MeasuredTip_R().isApprox(Eigen::Vector3d(1.0, 2.0, 3.0)));
  const ioct::proto::ApprovalScope scope = link.ApprovalScopeFor(std::chrono::seconds(2));
  CHECK(scope.nonce == 77);
  CHECK(scope.expires_controller_ns == 7'000'000'000);
  const auto before = std::chrono::steady_clock::now();
  const ExecutionResult result = link.Execute(PlanWithId(5));
  CHECK_MESSAGE(result.ok, result.message);
  CHECK(result.motion_time_s >= 0.1);
  CHECK(link.last_motion_end() > before);
  CHECK_FALSE(link.executing());
  CHECK(controller.plans == 1);
}

TEST_CASE("ControllerRobotLink: a rejected plan never ran; a plan that does not end may still be moving") {
  SUBCASE("rejected") {
    FakeController controller(100ms, 9);
    ControllerRobotLink link(OptionsFor(controller, 5000ms));
    REQUIRE(link.Connect().ok());
    REQUIRE(WaitForFirstState(link));
    const ExecutionResult result = link.Execute(PlanWithId(9));
    CHECK_FALSE(result.ok);
    CHECK_FALSE(result.may_be_moving);
    CHECK_MESSAGE(result.message.find("not approved") != std::string::npos, result.message);
    CHECK(link.last_motion_end() == std::chrono::steady_clock::time_point{});
  }
  SUBCASE("motion timeout") {
    FakeController controller(0ms);
    ControllerRobotLink link(OptionsFor(controller, 300ms));
    REQUIRE(link.Connect().ok());
    REQUIRE(WaitForFirstState(link));
    const ExecutionResult result = link.Execute(PlanWithId(3));
    CHECK_FALSE(result.ok);
    CHECK(result.may_be_moving);
    CHECK_MESSAGE(result.message.find("timeout") != std::string::npos, result.message);
  }
}

TEST_CASE("ControllerRobotLink: an Abort from another thread ends a running plan's Execute") {
  FakeController controller(0ms);  // runs until aborted
  ControllerRobotLink link(OptionsFor(controller, 20000ms));
  REQUIRE(link.Connect().ok());
  REQUIRE(WaitForFirstState(link));
  std::thread aborter([&] {
    for (int n = 0; n < 500 && !link.executing(); ++n) std::this_thread::sleep_for(2ms);
    std::this_thread::sleep_for(100ms);
    const AbortStatus sent = link.Abort("operator abort");
    CHECK_MESSAGE(sent.sent, sent.message);
  });
  const auto start = std::chrono::steady_clock::now();
  const ExecutionResult result = link.Execute(PlanWithId(4));
  aborter.join();
  CHECK_FALSE(result.ok);
  CHECK_FALSE(result.may_be_moving);
  CHECK_MESSAGE(result.message == "aborted: operator abort", result.message);
  CHECK(std::chrono::steady_clock::now() - start < 10s);  // not the motion timeout
  CHECK(controller.aborts == 1);
}

TEST_CASE("ControllerRobotLink without a session sends nothing and says why") {
  ControllerRobotLinkOptions options;
  options.client.endpoint = "tcp:127.0.0.1:1";
  options.client.connect_timeout = 200ms;
  ControllerRobotLink link(options);
  CHECK_FALSE(link.Connect().ok());
  const AbortStatus abort = link.Abort("stop");
  CHECK_FALSE(abort.sent);
  CHECK_MESSAGE(abort.message.find("not connected") != std::string::npos, abort.message);
  const ExecutionResult result = link.Execute(PlanWithId(1));
  CHECK_FALSE(result.ok);
  CHECK_FALSE(result.may_be_moving);
  options.motion_timeout = 0ms;
  CHECK_THROWS_AS(ControllerRobotLink{options}, std::invalid_argument);
}

}  // namespace
}  // namespace ioct::host::service
