#pragma once
/// @file Serves rendered volumes like a microscope: connects to the host, sends Hello (role
/// microscope), then each volume as ioct.v1.MicroscopeToHost BScan messages (proto/ioct/v1/bscan.proto)
/// over ioct::proto::Connection, paced at a volume rate, optionally dropping B-scans as a lossy network
/// would (dropped B-scans are simply not sent).
///
/// Frames and units: the BScan fields are those of host/volume.h (spacings in um, optical depth).

#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include "ioct/host/volume.h"
#include "ioct/proto/connection.h"
#include "ioct/proto/status.h"
#include "ioct/sim/renderer.h"
#include "ioct/sim/scene_parameters.h"

namespace ioct::sim {

/// Options of StreamVolumes. Aggregate with defaults; Validate() throws std::invalid_argument.
struct StreamOptions {
  std::string endpoint = "tcp:127.0.0.1:7300";  ///< "tcp:HOST:PORT" or "unix:PATH"
  int volume_count = 1;                         ///< 1 .. 1e6
  double rate_hz = 1.0;                         ///< volumes per second, > 0 (B-scans evenly spaced)
  double drop_bscan_fraction = 0.0;             ///< B-scans not sent per volume, 0 .. 0.9
  std::chrono::milliseconds connect_timeout{5000};
  std::chrono::milliseconds send_timeout{2000};
  int render_threads = 2;
  void Validate() const;
};

/// What was sent.
struct StreamSummary {
  int volumes_sent = 0;
  int bscans_sent = 0;
  std::vector<std::vector<int>> dropped_bscans;  ///< per volume, the j not sent
  std::vector<GroundTruth> truths;               ///< per volume (maps cleared to keep memory small)
  double seconds = 0.0;
};

/// The B-scans dropped from volume `volume_index` of a stream seeded `seed`.
std::vector<int> StreamDroppedBScans(std::uint64_t seed, int volume_index, int bscan_count, double fraction);

/// Renders `volume_count` volumes of `scene` (volume v with seed scene.seed + v: same anatomy and
/// pose, new speckle and noise; volume_id = v + 1) and streams them. Returns the first link failure
/// (connect, send) and stops there; `summary` says how far it got. Throws only on invalid options.
[[nodiscard]] proto::LinkStatus StreamVolumes(const SceneParameters& scene, const StreamOptions& options,
                                              StreamSummary* summary);

/// Connects to options.endpoint and sends Hello (role microscope).
proto::LinkResult<proto::Connection> ConnectAsMicroscope(const StreamOptions& options);

/// Sends the present B-scans of `volume` (those not in the sorted `dropped`) as volume `volume_id`, B-scan
/// j at start + j / (rate_hz * bscan_count); each stamped `acquisition_time_ns`, or with the steady clock
/// at sending when it is negative. Counts them in `bscans_sent`; returns the first send failure.
proto::LinkStatus SendVolume(const host::Volume& volume, std::uint64_t volume_id,
                             const std::vector<int>& dropped, std::chrono::steady_clock::time_point start,
                             std::int64_t acquisition_time_ns, const StreamOptions& options,
                             proto::Connection* connection, int* bscans_sent);

}  // namespace ioct::sim
