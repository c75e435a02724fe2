// OperatorApiLink (host/service/operator_api_link.h) as the operator of a real NavigationSession on the
// fake devices: a surgeon thread watches the state the link shows (as the operator API streams it) and
// answers with operator commands, as ioct-hostd's service loop hands them over; aborts, wrong plan ids,
// commands out of turn and the bounded waits.

#include "ioct/host/service/operator_api_link.h"

#include <doctest/doctest.h>

#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "fake_devices.h"
#include "ioct/host/service/navigation_session.h"
#include "ioct/host/trajectory_planner.h"
#include "test_segmenters.h"

namespace ioct::host::service {
namespace {

using namespace std::chrono_literals;
using testing::FakeMicroscope;
using testing::FakeRobot;

// As in navigation_session_test.cc: a target 60 um below the ILM of the synthetic volume, in air.
const Eigen::Vector3d kStart_V(600.0, 400.0, 450.0);
const Eigen::Vector3d kTarget_V =
    kStart_V + Eigen::Vector3d(60.0, 0.0, 0.0) +
    445.0 * ioct::host::NeedleAxisFromAngles(testing::kThetaZ, testing::kThetaY);

std::unique_ptr<NavigationSession> MakeSession() {
  NavigationOptions options;
  options.planner.refraction = {1.0, 1.0};
  options.safety.require_subretinal_target = false;
  auto estimator = std::make_unique<ioct::host::NeedlePoseEstimator>(
      std::make_unique<ioct::host::testing::ShadowThresholdSegmenter>(0.37f, cv::Size(256, 128)),
      std::make_unique<ioct::host::testing::IntensityBandSegmenter>(cv::Size(256, 256)));
  return std::make_unique<NavigationSession>(std::move(estimator),
                                             std::make_unique<ioct::host::LayerProbe>(nullptr), options);
}

ioct::v1::OperatorCommand SelectTarget(std::uint64_t id, const Eigen::Vector3d& p_V) {
  ioct::v1::OperatorCommand command;
  command.set_command_id(id);
  *command.mutable_select_target()->mutable_target_v_um() = ioct::host::ToPoint3Um(p_V);
  return command;
}
ioct::v1::OperatorCommand Approve(std::uint64_t id, std::uint64_t plan_id) {
  ioct::v1::OperatorCommand command;
  command.set_command_id(id);
  command.mutable_approve_plan()->set_plan_id(plan_id);
  return command;
}
ioct::v1::OperatorCommand Abort(std::uint64_t id, const std::string& reason) {
  ioct::v1::OperatorCommand command;
  command.set_command_id(id);
  command.mutable_abort()->set_reason(reason);
  return command;
}

// The bench, the link and the navigation on its own thread; `surgeon` is called with the state shown
// every few milliseconds on the test's thread until the navigation ended (return false to stop early).
struct ApiBench {
  ioct::proto::ApprovalKey key = ioct::proto::ApprovalKey::Generate();
  FakeRobot robot{key, testing::FakeX_VR(kStart_V)};
  FakeMicroscope microscope{&robot};
  Approver approver{key, std::chrono::seconds(10)};
  std::unique_ptr<NavigationSession> session = MakeSession();
  std::atomic<int> changes{0};
  std::unique_ptr<OperatorApiLink> link;

  explicit ApiBench(OperatorApiLinkOptions options = {}) {
    link = std::make_unique<OperatorApiLink>(
        options, session->estimator(), [this] { return static_cast<std::uint64_t>(microscope.acquired); },
        [this] { ++changes; });
  }

  // The surgeon's target, sent the first time the state asks for one with a pose; true when sent now.
  bool TargetOnce(const ioct::v1::ServiceState& state) {
    if (target_sent || state.workflow_state() != "wait_for_target" || state.pose().code() != "ok")
      return false;
    target_sent = true;
    const auto taken = link->Handle(SelectTarget(next_id++, kTarget_V));
    CHECK_MESSAGE(taken->ok(), taken->message());
    return true;
  }
  std::uint64_t next_id = 1;
  bool target_sent = false;

  NavigationRecord Run(const std::function<bool(const ioct::v1::ServiceState&)>& surgeon) {
    std::atomic<bool> done{false};
    NavigationRecord record;
    std::thread navigation([&] {
      record = session->Navigate({microscope, robot, *link, approver, nullptr}, "operator API test");
      done = true;
    });
    bool going = true;
    while (!done) {
      ioct::v1::ServiceState state;
      link->FillState(&state);
      if (going) going = surgeon(state);
      std::this_thread::sleep_for(5ms);
    }
    navigation.join();
    return record;
  }
};

TEST_CASE("OperatorApiLink: a navigation driven by operator commands, with commands out of turn refused") {
  ApiBench bench;
  std::uint64_t next_id = 1;
  std::vector<std::string> stages;
  bool refused_early_target = false;
  bool refused_wrong_plan = false;
  // Before any navigation: nothing is asked for.
  const auto early = bench.link->Handle(SelectTarget(next_id++, kTarget_V));
  REQUIRE(early);
  CHECK(early->outcome() == ioct::v1::COMMAND_OUTCOME_REFUSED);
  refused_early_target = true;
  bool target_sent = false;
  const NavigationRecord record = bench.Run([&](const ioct::v1::ServiceState& state) {
    if (state.workflow_state() == "wait_for_target" && state.pose().code() == "ok" && !target_sent) {
      target_sent = true;
      CHECK(state.pose().code() == "ok");
      CHECK(state.volume().ascan_count() > 0);
      // A target outside the volume is malformed; then the real one.
      const auto outside = bench.link->Handle(SelectTarget(next_id++, Eigen::Vector3d(-5.0, 0.0, 0.0)));
      CHECK(outside->outcome() == ioct::v1::COMMAND_OUTCOME_INVALID);
      const auto taken = bench.link->Handle(SelectTarget(next_id++, kTarget_V));
      CHECK_MESSAGE(taken->ok(), taken->message());
      CHECK(taken->target_v_um().x_um() == doctest::Approx(kTarget_V.x()));
      // Only one target per pick.
      CHECK(bench.link->Handle(SelectTarget(next_id++, kTarget_V))->outcome() ==
            ioct::v1::COMMAND_OUTCOME_REFUSED);
    } else if (state.has_plan() &&
               (stages.empty() ||
                stages.back() != state.plan().stage() + "#" + std::to_string(state.plan().plan_id()))) {
      CHECK(state.plan().safe());
      CHECK(state.plan().segments_size() > 0);
      const auto wrong = bench.link->Handle(Approve(next_id++, state.plan().plan_id() + 100));
      CHECK(wrong->outcome() == ioct::v1::COMMAND_OUTCOME_REFUSED);
      CHECK(wrong->message().find("is waiting") != std::string::npos);
      refused_wrong_plan = true;
      const auto approved = bench.link->Handle(Approve(next_id++, state.plan().plan_id()));
      CHECK_MESSAGE(approved->ok(), approved->message());
      stages.push_back(state.plan().stage() + "#" + std::to_string(state.plan().plan_id()));
    }
    return true;
  });
  INFO(record.failure);
  CHECK(record.ok);
  CHECK(refused_early_target);
  CHECK(refused_wrong_plan);
  REQUIRE(stages.size() >= 3);
  CHECK(stages[0].rfind("t_A#", 0) == 0);
  CHECK(stages[1].rfind("t_B_at_J#", 0) == 0);
  CHECK(stages[2].rfind("insertion_before_contact#", 0) == 0);
  CHECK(bench.robot.executed == static_cast<int>(stages.size()));
  CHECK(bench.robot.aborts.empty());
  CHECK((bench.robot.TrueTip_V() - kTarget_V).norm() < 45.0);
  CHECK(bench.changes > 0);
  CHECK(bench.link->images() != nullptr);
  // Image requests and other commands are not the link's.
  ioct::v1::OperatorCommand image;
  image.set_command_id(next_id++);
  image.mutable_image()->set_kind(ioct::v1::IMAGE_KIND_AXIAL_PROJECTION);
  CHECK_FALSE(bench.link->Handle(image).has_value());
}

TEST_CASE("OperatorApiLink: an abort while a plan waits for approval aborts the navigation and the robot") {
  ApiBench bench;
  const NavigationRecord record = bench.Run([&](const ioct::v1::ServiceState& state) {
    if (!bench.TargetOnce(state) && state.has_plan()) {
      const auto aborted = bench.link->Handle(Abort(bench.next_id++, "surgeon saw bleeding"));
      CHECK(aborted->ok());
      return false;
    }
    return true;
  });
  CHECK_FALSE(record.ok);
  CHECK_MESSAGE(record.failure == "operator abort: surgeon saw bleeding", record.failure);
  REQUIRE(bench.robot.aborts.size() == 1);
  CHECK(bench.robot.executed == 0);
}

TEST_CASE("OperatorApiLink: an abort requested from outside (operator lost) is taken at the next state") {
  ApiBench bench;
  const NavigationRecord record = bench.Run([&](const ioct::v1::ServiceState& state) {
    if (!bench.TargetOnce(state) && state.has_plan()) {
      CHECK(bench.link->Handle(Approve(bench.next_id++, state.plan().plan_id()))->ok());
      bench.link->RequestAbort("operator link lost");
      return false;
    }
    return true;
  });
  CHECK_FALSE(record.ok);
  CHECK_MESSAGE(record.failure == "operator abort: operator link lost", record.failure);
  CHECK(bench.robot.aborts.size() == 1);
}

TEST_CASE("OperatorApiLink bounds its waits: no target aborts, no decision rejects") {
  SUBCASE("target") {
    OperatorApiLinkOptions options;
    options.target_timeout = 200ms;
    ApiBench bench(options);
    const NavigationRecord record = bench.Run([](const ioct::v1::ServiceState&) { return true; });
    CHECK_FALSE(record.ok);
    CHECK_MESSAGE(record.failure.find("no target selected within operator.target_timeout_ms = 200 ms") !=
                      std::string::npos,
                  record.failure);
    CHECK(bench.robot.received.empty());
  }
  SUBCASE("approval") {
    OperatorApiLinkOptions options;
    options.approval_timeout = 200ms;
    ApiBench bench(options);
    const NavigationRecord record = bench.Run([&](const ioct::v1::ServiceState& state) {
      bench.TargetOnce(state);
      return true;
    });
    CHECK_FALSE(record.ok);
    CHECK_MESSAGE(record.failure.find("within operator.approval_timeout_ms = 200 ms") != std::string::npos,
                  record.failure);
    CHECK(bench.robot.received.empty());
  }
  OperatorApiLinkOptions bad;
  bad.target_timeout = 0ms;
  ApiBench bench;
  CHECK_THROWS_AS(OperatorApiLink(bad, bench.session->estimator(), {}, {}), std::invalid_argument);
}

}  // namespace
}  // namespace ioct::host::service
