#include "ioct/sim/bscan_streamer.h"

#include <stdexcept>
#include <thread>

#include "ioct/host/volume.h"
#include "ioct/proto/connection.h"
#include "ioct/proto/frame_codec.h"
#include "ioct/proto/protocol_version.h"
#include "ioct/v1/bscan.pb.h"

namespace ioct::sim {

void StreamOptions::Validate() const {
  auto reject = [](const std::string& field, const std::string& value, const std::string& expected) {
    throw std::invalid_argument("StreamOptions::Validate: " + field + " = " + value + "; expected " +
                                expected);
  };
  const proto::LinkResult<proto::Endpoint> parsed = proto::Endpoint::Parse(endpoint);
  if (!parsed.ok()) reject("endpoint", "'" + endpoint + "'", "tcp:HOST:PORT or unix:PATH");
  if (volume_count < 1 || volume_count > 1000000)
    reject("volume_count", std::to_string(volume_count), "1 .. 1000000");
  if (!(rate_hz > 0.0) || rate_hz > 1000.0) reject("rate_hz", std::to_string(rate_hz), "0 < rate <= 1000 Hz");
  if (!(drop_bscan_fraction >= 0.0 && drop_bscan_fraction <= 0.9)) {
    reject("drop_bscan_fraction", std::to_string(drop_bscan_fraction), "0 .. 0.9");
  }
  if (connect_timeout.count() < 1)
    reject("connect_timeout", std::to_string(connect_timeout.count()) + " ms", ">= 1 ms");
  if (send_timeout.count() < 1)
    reject("send_timeout", std::to_string(send_timeout.count()) + " ms", ">= 1 ms");
}

std::vector<int> StreamDroppedBScans(std::uint64_t seed, int volume_index, int bscan_count, double fraction) {
  // A key distinct from the render's own lost B-scans (ChooseLostBScans(seed, ...)).
  return ChooseLostBScans(
      seed * 0x9e3779b97f4a7c15ull + 0x5f3759dfull + static_cast<std::uint64_t>(volume_index), bscan_count,
      fraction);
}

proto::LinkResult<proto::Connection> ConnectAsMicroscope(const StreamOptions& options) {
  const proto::Endpoint endpoint = proto::Endpoint::Parse(options.endpoint).value();
  proto::LinkResult<proto::Connection> connected =
      proto::Connection::Connect(endpoint, proto::kMaxBScanMessageBytes, options.connect_timeout);
  if (!connected.ok()) return connected;
  ioct::v1::MicroscopeToHost message;
  ioct::v1::Hello* hello = message.mutable_hello();
  hello->set_protocol_version(proto::kProtocolVersion);
  hello->set_role(ioct::v1::ROLE_MICROSCOPE);
  hello->set_name("ioct-sim 0.1");
  const proto::LinkStatus status = connected.value().Send(message, options.send_timeout);
  if (!status.ok()) return status;
  return connected;
}

proto::LinkStatus SendVolume(const host::Volume& volume, std::uint64_t volume_id,
                             const std::vector<int>& dropped, std::chrono::steady_clock::time_point start,
                             std::int64_t acquisition_time_ns, const StreamOptions& options,
                             proto::Connection* connection, int* bscans_sent) {
  using Clock = std::chrono::steady_clock;
  const host::VolumeGeometry& g = volume.geometry();
  const auto bscan_period = std::chrono::duration<double>(1.0 / options.rate_hz) / g.bscan_count;
  const std::size_t bscan_bytes =
      static_cast<std::size_t>(g.ascan_count) * g.samples_per_ascan * host::SampleBytes(volume.sample_type());
  ioct::v1::MicroscopeToHost message;
  std::size_t next_drop = 0;
  for (int j = 0; j < g.bscan_count; ++j) {
    if (next_drop < dropped.size() && dropped[next_drop] == j) {
      ++next_drop;
      continue;
    }
    std::this_thread::sleep_until(start + std::chrono::duration_cast<Clock::duration>(bscan_period * j));
    ioct::v1::BScan* bscan = message.mutable_bscan();
    bscan->set_volume_id(volume_id);
    bscan->set_bscan_index(static_cast<std::uint32_t>(j));
    bscan->set_bscan_count(static_cast<std::uint32_t>(g.bscan_count));
    bscan->set_ascan_count(static_cast<std::uint32_t>(g.ascan_count));
    bscan->set_samples_per_ascan(static_cast<std::uint32_t>(g.samples_per_ascan));
    bscan->set_sample_type(volume.sample_type() == host::SampleType::kUint8 ? ioct::v1::SAMPLE_TYPE_UINT8
                                                                            : ioct::v1::SAMPLE_TYPE_UINT16);
    bscan->set_spacing_x_um(g.spacing_x_um);
    bscan->set_spacing_y_um(g.spacing_y_um);
    bscan->set_spacing_z_um(g.spacing_z_um);
    bscan->set_acquisition_time_ns(
        acquisition_time_ns >= 0
            ? acquisition_time_ns
            : std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now().time_since_epoch()).count());
    bscan->set_payload(volume.bytes().data() + static_cast<std::size_t>(j) * bscan_bytes, bscan_bytes);
    const proto::LinkStatus status = connection->Send(message, options.send_timeout);
    if (!status.ok()) return status;
    ++*bscans_sent;
  }
  return proto::LinkStatus::Ok();
}

proto::LinkStatus StreamVolumes(const SceneParameters& scene, const StreamOptions& options,
                                StreamSummary* summary) {
  options.Validate();
  scene.Validate();
  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now();
  *summary = {};
  proto::LinkResult<proto::Connection> connected = ConnectAsMicroscope(options);
  if (!connected.ok()) return connected.status();
  proto::Connection& connection = connected.value();

  const host::VolumeGeometry& g = scene.geometry;
  const auto volume_period = std::chrono::duration<double>(1.0 / options.rate_hz);
  host::Volume volume;
  RenderOptions render_options;
  render_options.threads = options.render_threads;
  auto next_volume = Clock::now();
  for (int v = 0; v < options.volume_count; ++v) {
    SceneParameters volume_scene = scene;
    volume_scene.seed = scene.seed + static_cast<std::uint64_t>(v);
    GroundTruth truth;
    RenderVolume(volume_scene, &volume, &truth, render_options);
    const std::vector<int> dropped =
        StreamDroppedBScans(scene.seed, v, g.bscan_count, options.drop_bscan_fraction);
    const auto volume_start = std::max(next_volume, Clock::now());
    const proto::LinkStatus status =
        SendVolume(volume, static_cast<std::uint64_t>(v) + 1, dropped, volume_start, -1, options, &connection,
                   &summary->bscans_sent);
    if (!status.ok()) return status;
    truth.vitreous_surface_k.clear();
    truth.ilm_k.clear();
    truth.rpe_top_k.clear();
    truth.bruch_k.clear();
    truth.needle_top_k.clear();
    truth.needle_bottom_k.clear();
    summary->truths.push_back(std::move(truth));
    summary->dropped_bscans.push_back(dropped);
    ++summary->volumes_sent;
    next_volume = volume_start + std::chrono::duration_cast<Clock::duration>(volume_period);
  }
  summary->seconds = std::chrono::duration<double>(Clock::now() - start).count();
  return proto::LinkStatus::Ok();
}

}  // namespace ioct::sim
