#pragma once
/// @file CanopenNetwork: the CANopen master's cyclic side for a fixed set of CiA 402 drives on one bus:
/// drains received frames and dispatches them to the drives by COB-ID, sends their RPDOs and the SYNC.
/// Start-up helpers (NMT, SDO configuration of every drive) block; the cyclic calls never allocate,
/// never block and do bounded work.
///
/// A cycle, in this order (CiA 301 synchronous PDOs: an RPDO received before a SYNC is applied at it,
/// TPDOs answer the SYNC):
///   network.Poll(now);        // TPDOs of the previous SYNC, EMCY, heartbeats -> drives; supervision
///   ... controller reads drives, calls drive.WriteTarget(...)
///   network.SendRpdos();      // one RPDO1 per drive
///   network.SendSync();       // SYNC
///   network.SendHeartbeat(now);  // the master's own heartbeat, when due (if configured)
///
/// With `heartbeat_node_id` set the network is a heartbeat producer (CiA 301) that its drives consume
/// (Cia402DriveConfig::master_node_id): it sends in every wait of ConfigureDrives() and ReleaseDrives(),
/// and the owner calls SendHeartbeat() every cycle, so the heartbeat never pauses while drives supervise.
///
/// Thread safety: not thread-safe; the controller's cyclic thread owns it.

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>

#include "ioct/drivers/cia402_drive.h"
#include "ioct/drivers/driver_status.h"
#include "ioct/drivers/heartbeat_producer.h"
#include "ioct/drivers/nmt_master.h"
#include "ioct/drivers/sdo_client.h"
#include "ioct/drivers/sync_producer.h"
#include "ioct/hal/can_bus.h"
#include "ioct/hal/clock.h"

namespace ioct::drivers {

struct CanopenNetworkOptions {
  /// Most frames Poll() handles per call (bounds the work per tick), 1..1024.
  int max_frames_per_poll = 64;
  /// SYNC counter overflow (0 = SYNC without counter; 2..240).
  std::uint8_t sync_counter_overflow = 0;
  /// The master's own node id for its heartbeat (COB-ID 0x700 + id), 1..127; 0 = no heartbeat.
  std::uint8_t heartbeat_node_id = 0;
  /// Producer heartbeat time of the master, 1..65535 ms.
  std::chrono::milliseconds heartbeat_period{20};
  /// Throws std::invalid_argument naming the field, its value and the accepted range.
  void Validate() const;
};

/// What Poll() saw, for the controller's diagnostics.
struct PollSummary {
  int frames = 0;          ///< frames handled
  int unknown_frames = 0;  ///< frames no drive claimed (other nodes, SDO responses, foreign traffic)
  int error_frames = 0;
  bool budget_exhausted = false;  ///< max_frames_per_poll reached: more may be waiting
  hal::HalStatus receive_status;  ///< the last non-timeout receive failure, ok otherwise
};

class CanopenNetwork {
 public:
  static constexpr std::size_t kMaxDrives = 8;

  /// Throws std::invalid_argument for invalid options.
  explicit CanopenNetwork(hal::CanBus& bus, CanopenNetworkOptions options = {});

  /// Registers a drive (start-up only). Throws std::invalid_argument for a duplicate node id, more than
  /// kMaxDrives drives, a node id equal to heartbeat_node_id, or a drive that would supervise a master
  /// heartbeat this network does not produce (master_node_id not heartbeat_node_id, or a consumer time
  /// not longer than heartbeat_period). The drive must outlive the network.
  void AddDrive(Cia402Drive& drive);

  // ---- start-up (blocking) ----

  /// Sends an NMT command (node 0 = all).
  DriverStatus Nmt(NmtCommand command, std::uint8_t node_id);
  /// Configure()s every drive over SDO; frames arriving meanwhile are dispatched to the drives.
  DriverStatus ConfigureDrives(const hal::Clock& clock, SdoClientOptions options = {});
  /// NMT start for all registered drives and StartSupervision(now) on each.
  DriverStatus StartDrives(hal::TimePoint now);
  /// Cia402Drive::Release() on every drive (ends their supervision of the master), heartbeats going on
  /// meanwhile; for an orderly shutdown after the cyclic path stopped. Every drive is tried; the first
  /// failure is returned.
  DriverStatus ReleaseDrives(const hal::Clock& clock, SdoClientOptions options = {});

  // ---- cyclic path ----

  /// Receives without waiting until the bus is empty or the frame budget is spent, dispatches frames,
  /// then Update(now) on every drive.
  PollSummary Poll(hal::TimePoint now);
  /// PrepareRpdo() and Send for every drive; the first failure is returned, the rest still sent.
  DriverStatus SendRpdos();
  /// One SYNC.
  DriverStatus SendSync();
  /// The master's heartbeat if one is configured and due at `now` (HeartbeatProducer::Poll); Ok otherwise.
  DriverStatus SendHeartbeat(hal::TimePoint now);
  /// True when any drive has a latched fault or the bus is bus-off.
  bool AnyFault() const;

  hal::CanBusState bus_state() const { return bus_.State(); }
  std::span<Cia402Drive* const> drives() const { return {drives_.data(), drive_count_}; }
  /// The drive with `node_id`, or nullptr.
  Cia402Drive* FindDrive(std::uint8_t node_id) const;
  hal::CanBus& bus() { return bus_; }
  /// The master's heartbeat producer, or nullptr when heartbeat_node_id is 0.
  const HeartbeatProducer* heartbeat() const { return heartbeat_ ? &*heartbeat_ : nullptr; }

 private:
  bool Dispatch(const hal::CanFrame& frame);
  void KeepHeartbeat(SdoClient& sdo);

  hal::CanBus& bus_;
  CanopenNetworkOptions options_;
  NmtMaster nmt_;
  SyncProducer sync_;
  std::optional<HeartbeatProducer> heartbeat_;
  std::array<Cia402Drive*, kMaxDrives> drives_{};
  std::size_t drive_count_ = 0;
  std::array<std::int8_t, 128> drive_by_node_{};  // index into drives_, -1 when none
};

}  // namespace ioct::drivers
