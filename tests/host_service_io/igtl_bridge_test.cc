#include "ioct/host/service/igtl_bridge.h"

#include <doctest/doctest.h>

#include <chrono>
#include <thread>

#include "igtl_test_client.h"
#include "ioct/host/needle_pose.h"
#include "ioct/host/service/igtl_volume_image.h"

namespace ioct::host::service::igtl {
namespace {

using namespace std::chrono_literals;
using testing::TestClient;

IgtlBridgeOptions LocalOptions() {
  IgtlBridgeOptions options;
  options.server.endpoint = "tcp:127.0.0.1:0";
  return options;
}

ioct::v1::ServiceState StateWithPose(std::uint64_t volume_id) {
  ioct::v1::ServiceState state;
  state.set_workflow_state("wait_for_target");
  ioct::v1::PoseEstimate* pose = state.mutable_pose();
  pose->set_volume_id(volume_id);
  pose->set_code("ok");
  pose->mutable_tip_v_um()->set_x_um(1200.0);
  pose->mutable_tip_v_um()->set_y_um(900.0);
  pose->mutable_tip_v_um()->set_z_um(1500.0);
  pose->set_theta_z_rad(0.3);
  pose->set_theta_y_rad(0.1);
  return state;
}

std::vector<IgtlCommand> WaitForCommands(IgtlBridge* bridge, std::size_t count) {
  std::vector<IgtlCommand> commands;
  const auto deadline = std::chrono::steady_clock::now() + 3s;
  while (commands.size() < count && std::chrono::steady_clock::now() < deadline) {
    bridge->TakeCommands(&commands);
    std::this_thread::sleep_for(5ms);
  }
  return commands;
}

Status StatusOf(const testing::Message& message) {
  Status status;
  std::string why;
  REQUIRE(UnpackStatus(message.body, &status, &why));
  return status;
}

TEST_CASE(
    "IgtlBridge sends the volume's IMAGE and its pose as NeedleTipToVolume with the volume's timestamp") {
  IgtlBridge bridge(LocalOptions(), {}, {});
  TestClient client(bridge.endpoint());
  ioct::host::VolumeGeometry g;
  g.ascan_count = 10;
  g.bscan_count = 4;
  g.samples_per_ascan = 16;
  auto volume = std::make_shared<ioct::host::Volume>(g, ioct::host::SampleType::kUint8);
  const std::int64_t unix_ns = 1797944478000000000LL;
  bridge.PublishVolume(volume, 7, unix_ns);
  bridge.PublishState(StateWithPose(7));
  const auto image = client.ReceiveFrom("IMAGE", "Volume");
  REQUIRE(image);
  ImageHeader header;
  std::string why;
  REQUIRE(UnpackImageHeader(image->body, &header, &why));
  CHECK(header.size == std::array<std::uint16_t, 3>{16, 10, 4});
  CHECK(image->header.timestamp == TimestampFromUnixNs(unix_ns));
  TestClient late(bridge.endpoint());  // connects afterwards: gets the same at once
  for (TestClient* c : {&client, &late}) {
    const auto transform = c->ReceiveFrom("TRANSFORM", "NeedleTipToVolume");
    REQUIRE(transform);
    CHECK(transform->header.timestamp == TimestampFromUnixNs(unix_ns));
    Eigen::Matrix4d X_SN;
    REQUIRE(UnpackTransform(transform->body, &X_SN, &why));
    const Eigen::Matrix4d expected =
        NeedleTipToVolume(ioct::host::RotationVNFromAngles(0.3, 0.1), Eigen::Vector3d(1200.0, 900.0, 1500.0));
    CHECK((X_SN - expected).norm() < 1e-6);
  }
  CHECK(late.ReceiveFrom("IMAGE", "Volume"));
  // A failed pose: a STATUS saying so, and no TRANSFORM.
  ioct::v1::ServiceState failed = StateWithPose(8);
  failed.mutable_pose()->set_code("needle_not_found");
  bridge.PublishState(failed);
  const auto ok_status = client.ReceiveFrom("STATUS", "NeedlePose");
  REQUIRE(ok_status);
  CHECK(StatusOf(*ok_status).code == static_cast<std::uint16_t>(StatusCode::kOk));
  CHECK(StatusOf(*ok_status).subcode == 7);
  const auto status = client.ReceiveFrom("STATUS", "NeedlePose");
  REQUIRE(status);
  CHECK(StatusOf(*status).code == static_cast<std::uint16_t>(StatusCode::kNotFound));
  CHECK(StatusOf(*status).error_name == "needle_not_found");
  bridge.PublishState(failed);
  CHECK_FALSE(client.ReceiveFrom("TRANSFORM", "NeedleTipToVolume", 300ms));
}

TEST_CASE("IgtlBridge turns a Target POINT into select_target in V and sends the taken target back") {
  IgtlBridge bridge(LocalOptions(), {}, {});
  TestClient client(bridge.endpoint());
  PointElement point;
  point.name = "Target";
  const Eigen::Vector3d p_V_um(1100.0, 1300.0, 1800.0);
  point.p_ras_mm = SlicerFromVolumeMm(p_V_um);
  client.Send(*MakeMessage("POINT", "F", 0, PackPoints({point})));
  const auto commands = WaitForCommands(&bridge, 1);
  REQUIRE(commands.size() == 1);
  REQUIRE(commands[0].command.has_select_target());
  const auto& target = commands[0].command.select_target().target_v_um();
  CHECK((Eigen::Vector3d(target.x_um(), target.y_um(), target.z_um()) - p_V_um).norm() < 1e-3);
  CHECK(commands[0].command.command_id() > 0);
  ioct::v1::CommandReply reply;
  reply.set_command_id(commands[0].command.command_id());
  reply.set_ok(true);
  reply.set_outcome(ioct::v1::COMMAND_OUTCOME_DONE);
  reply.set_message("target recorded");
  bridge.Answer(commands[0], reply);
  const auto answer = client.ReceiveFrom("STATUS", "CommandReply");
  REQUIRE(answer);
  CHECK(StatusOf(*answer).code == 1);
  CHECK(StatusOf(*answer).error_name == "DONE");
  CHECK(StatusOf(*answer).subcode == static_cast<std::int64_t>(commands[0].command.command_id()));
  ioct::v1::ServiceState state = StateWithPose(1);
  state.set_has_target(true);
  state.mutable_target_v_um()->set_x_um(p_V_um.x());
  state.mutable_target_v_um()->set_y_um(p_V_um.y());
  state.mutable_target_v_um()->set_z_um(p_V_um.z());
  bridge.PublishState(state);
  const auto echoed = client.ReceiveFrom("POINT", "Target");
  REQUIRE(echoed);
  std::vector<PointElement> points;
  std::string why;
  REQUIRE(UnpackPoints(echoed->body, &points, &why));
  REQUIRE(points.size() == 1);
  CHECK((points[0].p_ras_mm - point.p_ras_mm).norm() < 1e-5);
  // Another point list that names no Target is not a command.
  point.name = "Landmark";
  client.Send(*MakeMessage("POINT", "Landmarks", 0, PackPoints({point})));
  CHECK(WaitForCommands(&bridge, 1).empty());
}

TEST_CASE(
    "IgtlBridge takes STRING commands only where string_commands lists them; approval is off by default") {
  IgtlBridge closed(LocalOptions(), {}, {});
  TestClient client(closed.endpoint());
  client.Send(*MakeMessage("STRING", "Command", 0, PackString("abort from Slicer")));
  client.Send(*MakeMessage("STRING", "Command", 0, PackString("approve_plan 3")));
  CHECK(WaitForCommands(&closed, 1).empty());  // refused, and answered, as the service loop takes them
  for (int n = 0; n < 2; ++n) {
    const auto answer = client.ReceiveFrom("STATUS", "CommandReply");
    REQUIRE(answer);
    CHECK(StatusOf(*answer).code == static_cast<std::uint16_t>(StatusCode::kAccessDenied));
    CHECK(StatusOf(*answer).message.find("igtl.string_commands") != std::string::npos);
  }

  IgtlBridgeOptions options = LocalOptions();
  options.string_commands = {"abort", "reject_plan"};
  IgtlBridge open(options, {}, {});
  TestClient other(open.endpoint());
  other.Send(*MakeMessage("STRING", "Command", 0, PackString("abort from Slicer")));
  other.Send(*MakeMessage("STRING", "Command", 0, PackString("reject_plan 12 too deep")));
  other.Send(*MakeMessage("STRING", "Command", 0, PackString("reject_plan soon")));
  other.Send(*MakeMessage("STRING", "Command", 0, PackString("approve_plan 12")));
  const auto commands = WaitForCommands(&open, 2);
  REQUIRE(commands.size() == 2);
  CHECK(commands[0].command.abort().reason() == "from Slicer");
  CHECK(commands[1].command.reject_plan().plan_id() == 12);
  CHECK(commands[1].command.reject_plan().reason() == "too deep");
  CHECK(commands[0].command.command_id() != commands[1].command.command_id());
  // Refused commands are answered as the service loop takes commands: a refused one that arrived after the
  // two accepted ones is answered by the next TakeCommands, so take for a while more (nothing is accepted).
  std::vector<IgtlCommand> late;
  for (int n = 0; n < 200; ++n) {
    open.TakeCommands(&late);
    std::this_thread::sleep_for(5ms);
  }
  CHECK(late.empty());
  const auto no_id = other.ReceiveFrom("STATUS", "CommandReply");
  REQUIRE(no_id);
  CHECK(StatusOf(*no_id).message.find("needs a plan id") != std::string::npos);
  const auto no_approval = other.ReceiveFrom("STATUS", "CommandReply");
  REQUIRE(no_approval);
  CHECK(StatusOf(*no_approval).code == static_cast<std::uint16_t>(StatusCode::kAccessDenied));

  options.string_commands = {"move"};
  CHECK_THROWS_WITH_AS(options.Validate(), doctest::Contains("string command 'move'"), std::invalid_argument);
}

TEST_CASE("IgtlBridge logs a volume it cannot make an IMAGE of, once, and goes on") {
  IgtlBridgeOptions options = LocalOptions();
  options.image_downsample = 8;
  std::mutex mutex;
  std::vector<std::string> lines;
  IgtlBridge bridge(options,
                    [&](const std::string& line) {
                      const std::lock_guard<std::mutex> lock(mutex);
                      lines.push_back(line);
                    },
                    {});
  TestClient client(bridge.endpoint());
  ioct::host::VolumeGeometry g;
  g.ascan_count = 64;
  g.bscan_count = 4;  // fewer B-scans than the factor
  g.samples_per_ascan = 64;
  for (std::uint64_t id = 1; id <= 2; ++id) {
    bridge.PublishVolume(std::make_shared<ioct::host::Volume>(g, ioct::host::SampleType::kUint8), id, 0);
    bridge.PublishState(StateWithPose(id));
    CHECK(client.ReceiveFrom("TRANSFORM", "NeedleTipToVolume"));
  }
  CHECK_FALSE(client.ReceiveFrom("IMAGE", "Volume", 300ms));
  CHECK(bridge.images_sent() == 0);
  const std::lock_guard<std::mutex> lock(mutex);
  // Volume 2 may replace volume 1 before the IMAGE thread takes it (a volume still waiting is replaced by a
  // newer one): the one line names whichever came first to that thread.
  int errors = 0;
  for (const std::string& line : lines)
    if ((line.find("igtl: no IMAGE of volume 1: MakeVolumeImage") != std::string::npos ||
         line.find("igtl: no IMAGE of volume 2: MakeVolumeImage") != std::string::npos) &&
        line.find("accepted: 1 to 65535 voxels") != std::string::npos)
      ++errors;
  CHECK(errors == 1);
}

}  // namespace
}  // namespace ioct::host::service::igtl
