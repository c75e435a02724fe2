#pragma once
/// @file CanopenJointBus: the JointBus of the real robot (and of the drive simulator): one CiA 402 drive
/// per joint in cyclic synchronous position mode on a CANopen network (ioct::drivers). Per tick: Read()
/// polls the network (TPDO1 of the previous SYNC, EMCY, heartbeats; drive supervision), Write() sets the
/// power targets and CSP targets, sends one RPDO1 per drive, the SYNC and, when due, the controller's own
/// heartbeat (COB-ID 0x700 + controller_node_id). Start() is the blocking start-up: NMT pre-operational,
/// SDO configuration of every drive (PDO mapping, heartbeat, drive-side supervision of the controller,
/// CSP), NMT start. Shutdown() is the orderly end. The controller's heartbeat goes on through all three,
/// so that the drives, which supervise it (0x1016), stop only when the controller really falls silent.
///
/// Frames and units: joint positions in Q, um (scaled from counts by counts_per_um per joint).

#include <array>
#include <memory>

#include "ioct/drivers/canopen_network.h"
#include "ioct/drivers/cia402_drive.h"
#include "ioct/firmware/controller_config.h"
#include "ioct/firmware/joint_bus.h"
#include "ioct/hal/can_bus.h"
#include "ioct/hal/clock.h"

namespace ioct::firmware {

/// The drive configuration a joint gets: scaling, limits, heartbeat (consumer timeout 3x the producer
/// time), TPDO timeout (tpdo_timeout_cycles periods), a following-error window of twice the
/// controller's limit (so the controller's own check, which names the values, trips first), and the
/// drive's supervision of the controller: consumer heartbeat time drive_supervision_timeout for
/// controller_node_id, abort connection option quick stop (docs/safety.md, "Drive-side supervision").
ioct::drivers::Cia402DriveConfig DriveConfigFor(const ControllerConfig& config, std::size_t joint);

/// Maps a latched drive fault to the controller's fault code.
FaultCode FaultCodeOf(ioct::drivers::DriveFault fault);

/// Thread safety: Start() before the cyclic thread runs; then Read/Write only from the cyclic thread.
class CanopenJointBus final : public JointBus {
 public:
  /// `config` must be Validate()d. `bus` must outlive this object. Throws std::invalid_argument for a
  /// configuration the drivers refuse.
  CanopenJointBus(const ControllerConfig& config, hal::CanBus& bus);

  /// Blocking start-up (SDO). Returns the first failure, e.g. a drive that does not answer or refuses an
  /// object (the message names the node, the object and the SDO abort code).
  ioct::drivers::DriverStatus Start(const hal::Clock& clock);
  /// Blocking orderly end, after the cyclic loop stopped (same thread): quick-stops every drive and
  /// cycles at the configured period (RPDO1, SYNC, heartbeat) until no drive's power stage is on (switch
  /// on disabled, fault, or never heard from), at most `stop_timeout`; then ends the drives' supervision
  /// of the controller (0x1016:01 = 0, heartbeats going on meanwhile), so that its silence afterwards is
  /// not a loss. Returns the first failure (drives still powered after the timeout, an SDO that failed);
  /// every step is tried.
  ioct::drivers::DriverStatus Shutdown(
      hal::Clock& clock, std::chrono::milliseconds stop_timeout = std::chrono::milliseconds(500));

  std::size_t joint_count() const override { return drive_count_; }
  void Read(TimePoint now, std::span<JointFeedback> feedback) override;
  bool bus_off() const override;
  bool contact_detected() const override { return false; }  // no contact input mapped in this build
  void Write(JointPower power, std::span<const double> q_setpoint_um) override;
  void ResetFaults() override;

  /// Frames the last Send failed with (kBus), for diagnostics; counted, never logged in the tick.
  std::uint64_t send_failures() const { return send_failures_; }
  const ioct::drivers::CanopenNetwork& network() const { return *network_; }

 private:
  std::array<std::unique_ptr<ioct::drivers::Cia402Drive>, kMaxJoints> drives_;
  std::size_t drive_count_ = 0;
  std::unique_ptr<ioct::drivers::CanopenNetwork> network_;
  std::chrono::microseconds period_;
  TimePoint last_read_{};  ///< the time of the last Read, for the heartbeat that Write sends
  bool supervising_ = false;
  bool bus_off_seen_ = false;
  std::uint64_t send_failures_ = 0;
};

}  // namespace ioct::firmware
