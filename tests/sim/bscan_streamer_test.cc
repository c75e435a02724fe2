#include "ioct/sim/bscan_streamer.h"

#include <doctest/doctest.h>

#include <thread>

#include "ioct/host/axial_projection.h"
#include "ioct/host/bscan_assembler.h"
#include "ioct/proto/connection.h"
#include "ioct/proto/frame_codec.h"
#include "ioct/proto/motion_validation.h"
#include "ioct/v1/bscan.pb.h"
#include "sim_test_scenes.h"

namespace ioct::sim {

TEST_CASE("ioct-sim's stream feeds the host's B-scan assembler over the protobuf link, with lost B-scans") {
  const SceneParameters scene = RandomScene(SceneKind::kTissue, 8, testing::SmallGeometry());
  proto::LinkResult<proto::Listener> listening = proto::Listener::Listen(
      proto::Endpoint::Parse("tcp:127.0.0.1:0").value(), proto::kMaxBScanMessageBytes);
  REQUIRE_MESSAGE(listening.ok(), listening.status().ToString());
  proto::Listener& listener = listening.value();

  StreamOptions options;
  options.endpoint = listener.endpoint().ToString();
  options.volume_count = 2;
  options.rate_hz = 50.0;
  options.drop_bscan_fraction = 0.2;
  StreamSummary summary;
  proto::LinkStatus stream_status;
  std::thread streamer([&] { stream_status = StreamVolumes(scene, options, &summary); });

  proto::LinkResult<proto::Connection> accepted = listener.Accept(std::chrono::milliseconds(5000));
  REQUIRE_MESSAGE(accepted.ok(), accepted.status().ToString());
  proto::Connection& connection = accepted.value();
  ioct::v1::MicroscopeToHost message;
  REQUIRE(connection.Receive(&message, std::chrono::milliseconds(5000)).ok());
  REQUIRE(message.has_hello());
  CHECK(proto::ValidateHello(message.hello(), ioct::v1::ROLE_MICROSCOPE).ok());

  host::BScanAssemblerOptions assembler_options;
  assembler_options.volume_timeout = std::chrono::milliseconds(2000);
  host::BScanAssembler assembler(assembler_options);
  std::vector<host::AssembledVolumeInfo> infos;
  std::vector<std::vector<int>> lost;
  host::Volume volume;
  host::AxialProjection projection;
  while (true) {
    const proto::LinkStatus status = connection.Receive(&message, std::chrono::milliseconds(5000));
    if (status.code() == proto::LinkCode::kClosed) break;
    REQUIRE_MESSAGE(status.ok(), status.ToString());
    REQUIRE(message.has_bscan());
    CHECK(assembler.Add(message.bscan(), host::BScanAssembler::Clock::now()).ok());
    host::AssembledVolumeInfo info;
    if (assembler.TakeVolume(&volume, &projection, &info)) {
      infos.push_back(info);
      lost.push_back(volume.LostBScans());
    }
  }
  streamer.join();
  REQUIRE_MESSAGE(stream_status.ok(), stream_status.ToString());
  // The last volume is handed out on timeout (its last B-scans were dropped) or when complete.
  assembler.Poll(host::BScanAssembler::Clock::now() + std::chrono::seconds(5));
  host::AssembledVolumeInfo info;
  if (assembler.TakeVolume(&volume, &projection, &info)) {
    infos.push_back(info);
    lost.push_back(volume.LostBScans());
  }
  REQUIRE(infos.size() == 2);
  CHECK(summary.volumes_sent == 2);
  CHECK(summary.bscans_sent == 2 * (20 - 4));
  for (int v = 0; v < 2; ++v) {
    CHECK(infos[v].volume_id == static_cast<std::uint64_t>(v + 1));
    CHECK(lost[v] == summary.dropped_bscans[v]);
    CHECK(infos[v].present_count == 16);
  }
  // The payload that arrived is the rendered volume's.
  host::Volume rendered;
  SceneParameters second = scene;
  second.seed = scene.seed + 1;
  RenderVolume(second, &rendered, nullptr);
  for (int j = 0; j < 20; ++j) {
    if (!volume.bscan_present(j)) continue;
    CHECK(volume.At(100, j, 500) == rendered.At(100, j, 500));
    CHECK(volume.At(7, j, 320) == rendered.At(7, j, 320));
  }
}

TEST_CASE("StreamVolumes reports a refused connection and rejects bad options") {
  StreamOptions options;
  options.endpoint = "tcp:127.0.0.1:1";
  options.connect_timeout = std::chrono::milliseconds(500);
  StreamSummary summary;
  const proto::LinkStatus status =
      StreamVolumes(RandomScene(SceneKind::kAir, 1, testing::SmallGeometry()), options, &summary);
  CHECK_FALSE(status.ok());
  CHECK(summary.volumes_sent == 0);
  options.endpoint = "bogus";
  CHECK_THROWS_AS((void)StreamVolumes(SceneParameters{}, options, &summary), std::invalid_argument);
  options.endpoint = "tcp:127.0.0.1:7300";
  options.rate_hz = 0.0;
  CHECK_THROWS_WITH_AS((void)StreamVolumes(SceneParameters{}, options, &summary),
                       doctest::Contains("rate_hz"), std::invalid_argument);
}

}  // namespace ioct::sim
