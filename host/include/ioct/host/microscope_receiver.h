#pragma once
/// @file The host service's microscope link (proto/ioct/v1/bscan.proto): listens for the microscope,
/// checks its Hello (role MICROSCOPE, our protocol version), feeds every BScan to a BScanAssembler on
/// its own thread, and hands out assembled volumes. One microscope at a time: a second one that connects
/// while the current one streams waits, unanswered, until the current one has closed or been silent for
/// takeover_silence; then it replaces it (its volume ids start again), so a restarted scanner needs no
/// restart of the host, and a second one cannot cut into a live stream. Volumes above the
/// assembler's max_volume_bytes are rejected before allocating; when memory still runs out
/// (std::bad_alloc), that microscope's connection is dropped, the reason printed to stderr and kept in
/// last_problem(), and the receiver goes on serving.
///
/// Frames and units: those of volume.h. Times: acquisition_time_ns is the microscope's clock; on one
/// machine the simulator uses std::chrono::steady_clock (CLOCK_MONOTONIC), so the host can compare it
/// with its own steady clock (WaitForVolume's `not_before`).

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "ioct/host/bscan_assembler.h"
#include "ioct/proto/connection.h"
#include "ioct/proto/status.h"

namespace ioct::host {

/// Options of the receiver. Validate() throws std::invalid_argument naming the field.
struct MicroscopeReceiverOptions {
  std::string endpoint = "tcp:127.0.0.1:7300";  ///< where to listen (tcp port 0: any free port)
  BScanAssemblerOptions assembler;
  std::chrono::milliseconds hello_timeout{2000};  ///< a connection must say Hello within this, >= 1 ms
  /// A new microscope replaces the current one only after the current one sent nothing for this long,
  /// >= 1 ms (a scanner streams B-scans every few milliseconds).
  std::chrono::milliseconds takeover_silence{500};
  void Validate() const;
};

/// Thread-safe: WaitForVolume and the accessors may be called from any thread.
class MicroscopeReceiver {
 public:
  /// Binds and starts the receive thread; the link error when the endpoint cannot be bound.
  static proto::LinkResult<std::unique_ptr<MicroscopeReceiver>> Listen(
      const MicroscopeReceiverOptions& options);
  ~MicroscopeReceiver();
  MicroscopeReceiver(const MicroscopeReceiver&) = delete;
  MicroscopeReceiver& operator=(const MicroscopeReceiver&) = delete;

  /// Waits for the next volume whose first B-scan was acquired at or after `not_before` (older ones are
  /// dropped) and moves it into `volume` / `projection` (their buffers are reused). kTimeout when none
  /// came within `timeout`.
  proto::LinkStatus WaitForVolume(std::chrono::steady_clock::time_point not_before,
                                  std::chrono::milliseconds timeout, Volume* volume,
                                  AxialProjection* projection, AssembledVolumeInfo* info);

  /// The bound endpoint, e.g. "tcp:127.0.0.1:40123" (the real port when 0 was asked for).
  std::string endpoint() const;
  std::uint64_t connections() const;        ///< microscopes accepted so far
  std::uint64_t volumes_assembled() const;  ///< volumes handed out by the assembler
  std::uint64_t bscans_rejected() const;    ///< invalid, duplicate or stale B-scans
  std::string last_problem() const;         ///< the latest link or B-scan problem, "" when none

 private:
  MicroscopeReceiver(proto::Listener listener, const MicroscopeReceiverOptions& options);
  void Run();
  bool AcceptPending();
  void Publish(std::chrono::steady_clock::time_point now);
  void Problem(const std::string& text);

  proto::Listener listener_;
  MicroscopeReceiverOptions options_;
  std::optional<proto::Connection> connection_;
  std::chrono::steady_clock::time_point last_message_{};  ///< connection_'s latest message (or accept)
  BScanAssembler assembler_;
  Volume taken_volume_;
  AxialProjection taken_projection_;
  AssembledVolumeInfo taken_info_;

  mutable std::mutex mutex_;  // guards everything below
  std::condition_variable changed_;
  Volume ready_volume_;
  AxialProjection ready_projection_;
  AssembledVolumeInfo ready_info_;
  bool have_ready_ = false;
  std::uint64_t connections_ = 0;
  std::uint64_t volumes_ = 0;
  std::uint64_t rejected_ = 0;
  std::string problem_;
  bool stop_ = false;
  std::thread thread_;
};

}  // namespace ioct::host
