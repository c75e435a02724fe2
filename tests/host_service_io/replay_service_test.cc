#include "ioct/host/service/replay_service.h"

#include <doctest/doctest.h>

#include <cmath>
#include <string>
#include <vector>

namespace ioct::host::service {
namespace {

// A processed volume of the default geometry (1000 x 100 x 1024, 2.5 x 25 x 3.3 um) with pose `code`.
VolumeResult Result(std::uint64_t volume_id, const std::string& code) {
  VolumeResult result;
  result.volume.set_volume_id(volume_id);
  result.pose.set_volume_id(volume_id);
  result.pose.set_code(code);
  auto images = std::make_shared<ImageSnapshot>();
  images->volume_id = volume_id;
  images->projection = cv::Mat(100, 1000, CV_32F, cv::Scalar(10.0f));
  images->projection_spacing_x_um = 2.5;
  images->projection_spacing_y_um = 25.0;
  result.images = images;
  return result;
}

ioct::v1::OperatorCommand Command(std::uint64_t id) {
  ioct::v1::OperatorCommand command;
  command.set_command_id(id);
  return command;
}

ioct::v1::OperatorCommand Target(std::uint64_t id, double x_um, double y_um, double z_um) {
  ioct::v1::OperatorCommand command = Command(id);
  auto* target = command.mutable_select_target()->mutable_target_v_um();
  target->set_x_um(x_um);
  target->set_y_um(y_um);
  target->set_z_um(z_um);
  return command;
}

ioct::v1::OperatorCommand Projection(std::uint64_t id, std::uint32_t max_width_px) {
  ioct::v1::OperatorCommand command = Command(id);
  command.mutable_image()->set_kind(ioct::v1::IMAGE_KIND_AXIAL_PROJECTION);
  command.mutable_image()->set_max_width_px(max_width_px);
  return command;
}

TEST_CASE(
    "ReplayService refuses motion commands for want of a controller and names it when one is configured") {
  std::vector<std::string> log;
  ReplayService service("/data/replay", std::nullopt, [&](const std::string& line) { log.push_back(line); });
  bool changed = false;
  for (auto make : {+[](ioct::v1::OperatorCommand* c) { c->mutable_approve_plan()->set_plan_id(3); },
                    +[](ioct::v1::OperatorCommand* c) { c->mutable_calibrate(); },
                    +[](ioct::v1::OperatorCommand* c) { c->mutable_retract(); }}) {
    ioct::v1::OperatorCommand command = Command(5);
    make(&command);
    const ioct::v1::CommandReply reply = service.Handle(command, "tcp:client", &changed);
    CHECK(reply.command_id() == 5);
    CHECK_FALSE(reply.ok());
    CHECK(reply.outcome() == ioct::v1::COMMAND_OUTCOME_REFUSED);
    CHECK(reply.message().find("no controller is configured") != std::string::npos);
  }
  CHECK_FALSE(changed);
  CHECK(service.NextState(1).controller().message() == "no controller configured (replay)");
  REQUIRE(log.size() == 4);  // the start, then one line per command
  CHECK(log[0] == "workflow plan 0: idle -> acquire on start (replay of /data/replay)");
  CHECK(log[1].find("command 5 from tcp:client (approve_plan 3): not done: refused") == 0);

  ReplayService with_controller("/data/replay", "tcp:10.0.0.2:7301", {});
  ioct::v1::OperatorCommand approve = Command(6);
  approve.mutable_approve_plan()->set_plan_id(1);
  const ioct::v1::CommandReply reply = with_controller.Handle(approve, "tcp:client", &changed);
  CHECK(reply.outcome() == ioct::v1::COMMAND_OUTCOME_REFUSED);
  CHECK(reply.message().find("tcp:10.0.0.2:7301 is configured, but a replay drives no controller") !=
        std::string::npos);
  CHECK(with_controller.NextState(1).controller().configured());
}

TEST_CASE("ReplayService answers nothing-yet before the first volume and rejects malformed commands") {
  ReplayService service("r", std::nullopt, {});
  bool changed = false;
  CHECK(service.Handle(Projection(1, 0), "c", &changed).outcome() == ioct::v1::COMMAND_OUTCOME_UNAVAILABLE);
  const auto early = service.Handle(Target(2, 10, 10, 10), "c", &changed);
  CHECK(early.outcome() == ioct::v1::COMMAND_OUTCOME_REFUSED);
  CHECK(early.message().find("workflow state acquire") != std::string::npos);
  CHECK(service.Handle(Command(3), "c", &changed).outcome() == ioct::v1::COMMAND_OUTCOME_INVALID);  // no body
  CHECK(service.Handle(Projection(0, 0), "c", &changed).outcome() ==
        ioct::v1::COMMAND_OUTCOME_INVALID);  // id 0
  ioct::v1::OperatorCommand unknown = Command(4);
  unknown.mutable_image()->set_kind(ioct::v1::IMAGE_KIND_UNSPECIFIED);
  const auto bad_kind = service.Handle(unknown, "c", &changed);
  CHECK(bad_kind.outcome() == ioct::v1::COMMAND_OUTCOME_INVALID);
  CHECK(bad_kind.message().find("unknown image kind") != std::string::npos);
  CHECK_FALSE(changed);
  CHECK(service.workflow_state() == ioct::host::WorkflowState::kAcquire);
}

TEST_CASE(
    "ReplayService moves to wait_for_target on a pose, takes a target inside the volume and serves images") {
  ReplayService service("r", std::nullopt, {});
  service.AddVolume(Result(1, "needle_not_found"));
  CHECK(service.workflow_state() == ioct::host::WorkflowState::kAcquire);  // pose failed: the next volume
  service.AddVolume(Result(2, "ok"));
  CHECK(service.workflow_state() == ioct::host::WorkflowState::kWaitForTarget);
  service.AddVolume(Result(3, "ok"));  // later volumes update the pose while the surgeon looks
  const ioct::v1::ServiceState& state = service.NextState(42);
  CHECK(state.workflow_state() == "wait_for_target");
  CHECK(state.volume().volume_id() == 3);
  CHECK(state.pose().volume_id() == 3);
  CHECK(state.volumes_received() == 3);
  CHECK(state.host_ns() == 42);
  CHECK(state.sequence() == 1);
  CHECK(service.NextState(43).sequence() == 2);
  CHECK_FALSE(state.clock_offset().known());

  bool changed = false;
  const auto outside = service.Handle(Target(5, 100.0, 100.0, 4000.0), "c", &changed);
  CHECK(outside.outcome() == ioct::v1::COMMAND_OUTCOME_INVALID);
  CHECK(outside.message().find("outside the volume; accepted: [0, 2497.5] x [0, 2475] x [0, 3375.9] um") !=
        std::string::npos);
  CHECK_FALSE(changed);
  const auto inside = service.Handle(Target(6, 1000.0, 1200.0, 2000.0), "c", &changed);
  CHECK(inside.ok());
  CHECK(inside.target_v_um().z_um() == doctest::Approx(2000.0));
  CHECK(changed);
  CHECK(service.NextState(44).has_target());
  CHECK(service.NextState(45).target_v_um().y_um() == doctest::Approx(1200.0));

  const auto image = service.Handle(Projection(7, 100), "c", &changed);
  REQUIRE(image.ok());
  CHECK(image.image().volume_id() == 3);
  CHECK(image.image().width_px() == 100);
  CHECK(image.image().height_px() == 10);
  ioct::v1::OperatorCommand bscan = Command(8);
  bscan.mutable_image()->set_kind(ioct::v1::IMAGE_KIND_VIRTUAL_BSCAN);
  CHECK(service.Handle(bscan, "c", &changed).outcome() == ioct::v1::COMMAND_OUTCOME_UNAVAILABLE);  // no line
}

TEST_CASE("ReplayService aborts from any state, stays aborted and keeps the latest 16 faults") {
  ReplayService service("r", std::nullopt, {});
  service.AddVolume(Result(1, "ok"));
  bool changed = false;
  REQUIRE(service.Handle(Target(2, 10.0, 10.0, 10.0), "c", &changed).ok());
  ioct::v1::OperatorCommand abort = Command(3);
  abort.mutable_abort()->set_reason("test");
  changed = false;
  const auto first = service.Handle(abort, "c", &changed);
  CHECK(first.ok());
  CHECK(changed);
  CHECK(first.message().find("aborted (test)") == 0);
  CHECK(service.workflow_state() == ioct::host::WorkflowState::kAborted);
  CHECK_FALSE(service.NextState(1).has_target());
  CHECK(service.Handle(abort, "c", &changed).message() == "already aborted");
  CHECK(service.Handle(Target(4, 10.0, 10.0, 10.0), "c", &changed).outcome() ==
        ioct::v1::COMMAND_OUTCOME_REFUSED);
  service.AddVolume(Result(2, "ok"));  // volumes still update the view; the workflow stays aborted
  CHECK(service.workflow_state() == ioct::host::WorkflowState::kAborted);

  for (int n = 0; n < 20; ++n) {
    ioct::v1::ServiceFault fault;
    fault.set_code(std::to_string(n));
    service.AddFault(fault);
  }
  const ioct::v1::ServiceState& state = service.NextState(2);
  REQUIRE(state.faults_size() == 16);
  CHECK(state.faults(0).code() == "4");
  CHECK(state.faults(15).code() == "19");
  service.SourceFinished("replay finished");
  CHECK(service.NextState(3).source_finished());
}

TEST_CASE("PoseMessage carries the tip, its covariance and the angles only for a pose that is ok") {
  ioct::host::NeedlePose pose;
  pose.code = ioct::host::PoseCode::kOk;
  pose.p_VN_um = {1.0, 2.0, 3.0};
  pose.tip_covariance_um2 << 1, 2, 3, 4, 5, 6, 7, 8, 9;
  pose.theta_z_rad = 0.5;
  pose.layers.origin_V_um = {100.0, 200.0};
  pose.layers.direction_V = {0.6, 0.8};
  pose.layers.column_spacing_um = 2.5;
  pose.layers.ilm_depth_um = {1000.0, std::nan(""), 1010.0};
  pose.layers.rpe_depth_um = {1800.0, 1805.0, std::nan("")};
  const ioct::v1::PoseEstimate message = PoseMessage(pose, 9, 12.5);
  REQUIRE(message.layers().ilm_depth_um_size() == 3);
  CHECK(message.layers().ilm_depth_um(2) == doctest::Approx(1010.0));
  CHECK(std::isnan(message.layers().ilm_depth_um(1)));
  CHECK(std::isnan(message.layers().rpe_depth_um(2)));
  CHECK(message.layers().direction_v().y_um() == doctest::Approx(0.8));
  CHECK(message.layers().origin_v_um().x_um() == doctest::Approx(100.0));
  CHECK(message.layers().column_spacing_um() == doctest::Approx(2.5));
  CHECK(message.code() == "ok");
  CHECK(message.volume_id() == 9);
  CHECK(message.tip_v_um().z_um() == doctest::Approx(3.0));
  REQUIRE(message.tip_covariance_v_um2_size() == 9);
  CHECK(message.tip_covariance_v_um2(1) == doctest::Approx(2.0));  // row-major
  CHECK(message.tip_covariance_v_um2(3) == doctest::Approx(4.0));
  CHECK(message.theta_z_rad() == doctest::Approx(0.5));
  CHECK(message.estimate_ms() == doctest::Approx(12.5));
  pose.code = ioct::host::PoseCode::kTipHidden;
  pose.message = "cut by the edge";
  const ioct::v1::PoseEstimate failed = PoseMessage(pose, 10, 1.0);
  CHECK(failed.code() == "tip_hidden");
  CHECK(failed.message() == "cut by the edge");
  CHECK_FALSE(failed.has_tip_v_um());
  CHECK(failed.tip_covariance_v_um2_size() == 0);
}

}  // namespace
}  // namespace ioct::host::service
