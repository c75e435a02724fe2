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
///
/// Thread safety: not thread-safe; the controller's cyclic thread owns it.

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "ioct/drivers/cia402_drive.h"
#include "ioct/drivers/driver_status.h"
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

  /// Registers a drive (start-up only). Throws std::invalid_argument for a duplicate node id or more than
  /// kMaxDrives drives. The drive must outlive the network.
  void AddDrive(Cia402Drive& drive);

  // ---- start-up (blocking) ----

  /// Sends an NMT command (node 0 = all).
  DriverStatus Nmt(NmtCommand command, std::uint8_t node_id);
  /// Configure()s every drive over SDO; frames arriving meanwhile are dispatched to the drives.
  DriverStatus ConfigureDrives(const hal::Clock& clock, SdoClientOptions options = {});
  /// NMT start for all registered drives and StartSupervision(now) on each.
  DriverStatus StartDrives(hal::TimePoint now);

  // ---- cyclic path ----

  /// Receives without waiting until the bus is empty or the frame budget is spent, dispatches frames,
  /// then Update(now) on every drive.
  PollSummary Poll(hal::TimePoint now);
  /// PrepareRpdo() and Send for every drive; the first failure is returned, the rest still sent.
  DriverStatus SendRpdos();
  /// One SYNC.
  DriverStatus SendSync();
  /// True when any drive has a latched fault or the bus is bus-off.
  bool AnyFault() const;

  hal::CanBusState bus_state() const { return bus_.State(); }
  std::span<Cia402Drive* const> drives() const { return {drives_.data(), drive_count_}; }
  /// The drive with `node_id`, or nullptr.
  Cia402Drive* FindDrive(std::uint8_t node_id) const;
  hal::CanBus& bus() { return bus_; }

 private:
  bool Dispatch(const hal::CanFrame& frame);

  hal::CanBus& bus_;
  CanopenNetworkOptions options_;
  NmtMaster nmt_;
  SyncProducer sync_;
  std::array<Cia402Drive*, kMaxDrives> drives_{};
  std::size_t drive_count_ = 0;
  std::array<std::int8_t, 128> drive_by_node_{};  // index into drives_, -1 when none
};

}  // namespace ioct::drivers
