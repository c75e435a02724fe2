// The demo's microscope (ioct::sim::RunRobotMicroscope) feeding the host service's MicroscopeReceiver over
// a real TCP socket: the needle is imaged where the drive simulator's truth file says the robot is.
#include "ioct/sim/robot_microscope.h"

#include <doctest/doctest.h>
#include <unistd.h>

#include <atomic>
#include <fstream>
#include <thread>

#include "ioct/host/microscope_receiver.h"
#include "ioct/proto/frame_codec.h"
#include "ioct/proto/protocol_version.h"
#include "ioct/sim/renderer.h"
#include "ioct/v1/bscan.pb.h"
#include "sim_test_scenes.h"

namespace ioct::sim {
namespace {

std::string TempPath(const std::string& name) {
  return "/tmp/ioct_robot_microscope_" + std::to_string(::getpid()) + "_" + name;
}

void WriteTruth(const std::string& path, double x, double y, double z) {
  const nlohmann::json truth = {{"joints",
                                 {{{"node_id", 1}, {"true_position_um", x}},
                                  {{"node_id", 2}, {"true_position_um", y}},
                                  {{"node_id", 3}, {"true_position_um", z}}}}};
  std::ofstream(path) << truth.dump();
}

NeedleMount TestMount() {
  NeedleMount mount;
  mount.X_VR.linear() = Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
                        Eigen::AngleAxisd(3.14159265358979, Eigen::Vector3d::UnitX()).toRotationMatrix();
  mount.X_VR.translation() = Eigen::Vector3d(1000.0, 2500.0, 2000.0);
  mount.needle_direction_R = Eigen::Vector3d(0.0, std::cos(0.4), -std::sin(0.4));
  return mount;
}

}  // namespace

TEST_CASE("ReadRobotTruth reads the drive simulator's true joint positions and says what is missing") {
  const std::string path = TempPath("truth_read.json");
  WriteTruth(path, 10.5, -20.25, 30.0);
  Eigen::Vector3d p;
  std::string message;
  REQUIRE(ReadRobotTruth(path, {1, 2, 3}, &p, &message));
  CHECK(p.isApprox(Eigen::Vector3d(10.5, -20.25, 30.0)));
  CHECK(ReadRobotTruth(path, {3, 1, 2}, &p, &message));
  CHECK(p.isApprox(Eigen::Vector3d(30.0, 10.5, -20.25)));
  CHECK_FALSE(ReadRobotTruth(path, {1, 2, 4}, &p, &message));
  CHECK(message.find("node 4") != std::string::npos);
  CHECK_FALSE(ReadRobotTruth(path + ".missing", {1, 2, 3}, &p, &message));
  CHECK(message.find("cannot open") != std::string::npos);
  std::remove(path.c_str());
}

TEST_CASE("PlaceNeedle puts the tip at X_VR p_R along the mounted axis") {
  const NeedleMount mount = TestMount();
  SceneParameters scene = testing::FlatTissueScene();
  const Eigen::Vector3d p_R(100.0, 200.0, 1200.0);
  PlaceNeedle(mount, p_R, &scene);
  CHECK(scene.needle.p_VN_um.isApprox(mount.X_VR * p_R));
  const Eigen::Vector3d d = mount.X_VR.linear() * mount.needle_direction_R;
  CHECK(scene.needle.theta_z_rad == doctest::Approx(std::atan2(d.x(), d.y())));
  CHECK(scene.needle.theta_y_rad == doctest::Approx(0.4));
}

TEST_CASE("The robot microscope streams the needle at the robot's true position to the host's receiver") {
  const std::string truth_path = TempPath("truth_stream.json");
  const NeedleMount mount = TestMount();
  const Eigen::Vector3d p_R(250.0, 1000.0, 1300.0);  // tip in V about (1262, 1490, 700)
  WriteTruth(truth_path, p_R.x(), p_R.y(), p_R.z());
  SceneParameters scene = testing::FlatTissueScene();

  host::MicroscopeReceiverOptions receiver_options;
  receiver_options.endpoint = "tcp:127.0.0.1:0";
  receiver_options.assembler.volume_timeout = std::chrono::milliseconds(2000);
  auto listening = host::MicroscopeReceiver::Listen(receiver_options);
  REQUIRE_MESSAGE(listening.ok(), listening.status().ToString());
  host::MicroscopeReceiver& receiver = *listening.value();

  RobotMicroscopeOptions options;
  options.stream.endpoint = receiver.endpoint();
  options.stream.volume_count = 2;
  options.stream.rate_hz = 100.0;
  options.stream.render_threads = 1;
  options.truth_file = truth_path;
  options.idle_period = std::chrono::milliseconds(1);
  const auto start = std::chrono::steady_clock::now();
  std::atomic<bool> stop{false};
  StreamSummary summary;
  proto::LinkStatus streamed;
  std::thread microscope([&] { streamed = RunRobotMicroscope(scene, mount, options, stop, &summary); });

  host::Volume volume;
  host::AxialProjection projection;
  host::AssembledVolumeInfo info;
  const proto::LinkStatus got =
      receiver.WaitForVolume(start, std::chrono::milliseconds(20000), &volume, &projection, &info);
  microscope.join();
  REQUIRE_MESSAGE(got.ok(), got.ToString());
  REQUIRE_MESSAGE(streamed.ok(), streamed.ToString());
  CHECK(summary.volumes_sent == 2);
  CHECK(info.complete);
  CHECK(info.first_acquisition_time_ns >=
        std::chrono::duration_cast<std::chrono::nanoseconds>(start.time_since_epoch()).count());
  CHECK(projection.geometry() == volume.geometry());

  // The first volume is the scene rendered with the needle placed at the true position.
  SceneParameters expected_scene = scene;
  PlaceNeedle(mount, p_R, &expected_scene);
  host::Volume expected;
  RenderVolume(expected_scene, &expected, nullptr);
  REQUIRE(volume.geometry() == expected.geometry());
  CHECK(std::equal(volume.bytes().begin(), volume.bytes().end(), expected.bytes().begin()));
  CHECK(receiver.connections() == 1);

  // Nothing acquired after now: a timeout that says so.
  const proto::LinkStatus none = receiver.WaitForVolume(
      std::chrono::steady_clock::now(), std::chrono::milliseconds(300), &volume, &projection, &info);
  CHECK(none.code() == proto::LinkCode::kTimeout);

  // A restarted microscope (volume ids from 1 again) replaces the first one.
  options.stream.volume_count = 1;
  const auto restart = std::chrono::steady_clock::now();
  std::thread second([&] { streamed = RunRobotMicroscope(scene, mount, options, stop, &summary); });
  const proto::LinkStatus again =
      receiver.WaitForVolume(restart, std::chrono::milliseconds(20000), &volume, &projection, &info);
  second.join();
  CHECK_MESSAGE(again.ok(), again.ToString());
  CHECK(info.volume_id == 1);
  CHECK(receiver.connections() == 2);
  std::remove(truth_path.c_str());
}

TEST_CASE("The receiver refuses a peer that is not a microscope and says why") {
  host::MicroscopeReceiverOptions receiver_options;
  receiver_options.endpoint = "tcp:127.0.0.1:0";
  auto listening = host::MicroscopeReceiver::Listen(receiver_options);
  REQUIRE(listening.ok());
  host::MicroscopeReceiver& receiver = *listening.value();
  auto connected = proto::Connection::Connect(proto::Endpoint::Parse(receiver.endpoint()).value(),
                                              proto::kMaxBScanMessageBytes, std::chrono::milliseconds(2000));
  REQUIRE(connected.ok());
  ioct::v1::MicroscopeToHost message;
  message.mutable_hello()->set_protocol_version(proto::kProtocolVersion);
  message.mutable_hello()->set_role(ioct::v1::ROLE_CONTROLLER);
  message.mutable_hello()->set_name("not-a-scanner");
  REQUIRE(connected.value().Send(message).ok());
  for (int n = 0; n < 100 && receiver.last_problem().empty(); ++n)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  CHECK(receiver.last_problem().find("not a microscope") != std::string::npos);
  CHECK(receiver.connections() == 0);
}

}  // namespace ioct::sim
