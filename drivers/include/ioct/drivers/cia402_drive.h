#pragma once
/// @file Cia402Drive: one CiA 402 servo drive on CANopen in cyclic synchronous position mode (CSP,
/// 0x6060 = 8), as the motion controller runs it.
///
/// Start-up (blocking, over SDO, node pre-operational): Configure() checks the device type 0x1000,
/// sets the heartbeat producer time 0x1017, maps RPDO1 = controlword 0x6040 + target 0x607A and
/// TPDO1 = statusword 0x6041 + position actual 0x6064 (optionally TPDO2 = following error 0x60F4), all
/// synchronous, writes the following-error window 0x6065, selects CSP and reads the position. With a
/// master node id configured it first sets up the drive's own supervision of the master: consumer
/// heartbeat time 0x1016:01 = (master node id << 16) | timeout ms (CiA 301) and abort connection option
/// code 0x6007 (CiA 402), so that a drive whose master falls silent stops by itself. With an RPDO
/// timeout configured it also sets RPDO1's event timer 0x1400:05 (CiA 301), the drive's deadline between
/// two RPDO1s: a drive that stops receiving its targets acts per 0x6007 too (EMCY 0x8250) even while
/// the master's heartbeat goes on. Release() ends both supervisions deliberately (0x1400:05 = 0, then
/// 0x1016:01 = 0) when the master shuts down in order.
///
/// Cyclic path (no heap, no blocking, bounded): per tick the owner (CanopenNetwork) feeds received
/// frames to OnFrame(), calls Update(now), the controller reads the state and calls WriteTarget(), and
/// PrepareRpdo() fills the preallocated RPDO1 frame with the next controlword step and target.
/// Supervision latches a DriveFault: drive fault bit, EMCY with an error code, heartbeat lost, TPDO1 not
/// received within the timeout, the node leaving NMT operational, following error bit. A latched fault
/// holds the power target at disabled until RequestFaultReset().
///
/// Thread safety: not thread-safe; owned by the controller's cyclic thread.

#include <chrono>
#include <cstdint>

#include "ioct/drivers/canopen.h"
#include "ioct/drivers/cia402.h"
#include "ioct/drivers/driver_status.h"
#include "ioct/drivers/emcy.h"
#include "ioct/drivers/heartbeat_consumer.h"
#include "ioct/drivers/joint_scaling.h"
#include "ioct/drivers/sdo_client.h"
#include "ioct/hal/can_frame.h"

namespace ioct::drivers {

struct Cia402DriveConfig {
  std::uint8_t node_id = 1;  ///< 1..127
  JointScaling scaling;
  /// Joint range accepted by WriteTarget, um (Q space). min < max.
  double min_position_um = -50'000.0;
  double max_position_um = 50'000.0;
  /// Heartbeat the drive produces (0x1017), 1..10000 ms; the consumer timeout, > producer time.
  std::chrono::milliseconds heartbeat_producer_time{50};
  std::chrono::milliseconds heartbeat_timeout{150};
  /// TPDO1 must arrive at least this often once operational (a few SYNC periods), 100 us..10 s.
  std::chrono::microseconds tpdo_timeout{10'000};
  /// Following-error window written to 0x6065, um (> 0); the drive raises statusword bit 13 beyond it.
  double following_error_window_um = 200.0;
  /// Also map TPDO2 = 0x60F4 following error actual (one more frame per cycle on the bus).
  bool map_following_error_tpdo = false;
  /// Drive-side supervision of the master: the node id whose heartbeat the drive consumes (0x1016:01),
  /// 1..127 and not node_id; 0 leaves 0x1016 as it is, and 0x6007 too unless rpdo_timeout is set.
  std::uint8_t master_node_id = 0;
  /// The drive's consumer heartbeat time for the master, 1..65535 ms (UNSIGNED16 in 0x1016).
  std::chrono::milliseconds master_heartbeat_timeout{100};
  /// What the drive does when the master's heartbeat (or RPDO1) stops while operation enabled (0x6007).
  AbortConnectionOption abort_connection_option = AbortConnectionOption::kQuickStop;
  /// RPDO1 deadline the drive monitors (0x1400:05 event timer, UNSIGNED16 ms, CiA 301): 0 leaves the
  /// object as it is (not configured, for drives without RPDO deadline monitoring), else 1..65535 ms.
  /// Independent of master_node_id; the drive's action on a timeout is its 0x6007.
  std::chrono::milliseconds rpdo_timeout{0};
  /// Throws std::invalid_argument naming the field, its value and the accepted range.
  void Validate() const;
};

/// Why a drive is considered faulted (latched until RequestFaultReset()).
enum class DriveFault : std::uint8_t {
  kNone,
  kDriveFault,      ///< statusword fault / fault reaction active
  kEmcy,            ///< an EMCY with a non-zero error code arrived
  kHeartbeatLost,   ///< no heartbeat within heartbeat_timeout
  kTpdoLost,        ///< no TPDO1 within tpdo_timeout while operational
  kNmtState,        ///< the node left operational, rebooted (boot-up message), or did not report operational
                    ///< within heartbeat_timeout of StartSupervision
  kFollowingError,  ///< statusword bit 13
};
/// "none", "drive-fault", "emcy", "heartbeat-lost", "tpdo-lost", "nmt-state", "following-error".
const char* DriveFaultName(DriveFault fault);

class Cia402Drive {
 public:
  /// Throws std::invalid_argument when `config` is invalid.
  explicit Cia402Drive(const Cia402DriveConfig& config);

  // ---- start-up (blocking; SDO) ----

  /// Configures the drive as described above through `sdo` (whose node id must match: checked).
  /// Returns the first failing step (an SDO abort names object and reason; kDevice for a device type
  /// that is not CiA 402).
  DriverStatus Configure(SdoClient& sdo);
  /// Ends the drive-side supervision of the master for an orderly shutdown: 0x1400:05 = 0 if an RPDO
  /// timeout was configured, then 0x1016:01 = 0 if a master node id was; nothing to do (Ok) without
  /// either. Returns the first failing write's status. Blocking (SDO).
  DriverStatus Release(SdoClient& sdo);

  // ---- cyclic path (no heap, no blocking) ----

  /// Decodes `frame` if it is this drive's TPDO1/TPDO2, EMCY or heartbeat (uses frame.timestamp).
  /// Returns true when the frame was this drive's.
  bool OnFrame(const hal::CanFrame& frame);
  /// Supervises heartbeat and TPDO age at `now`; latches faults.
  void Update(hal::TimePoint now);
  /// Starts heartbeat and TPDO supervision at `now` (call when the node was started operational).
  void StartSupervision(hal::TimePoint now);
  /// Where the power state machine should go; PrepareRpdo() takes one step per cycle.
  void RequestPower(PowerTarget target) { power_target_ = target; }
  /// Clears the latched fault and, if the drive is in fault, sends the fault-reset rising edge (controlword
  /// bit 7) once: a drive that stays in Fault gets no further edge until the next call.
  void RequestFaultReset();
  /// Sets the CSP target for the next RPDO, um in joint space. kInvalidArgument for a non-finite value
  /// or one outside [min_position_um, max_position_um] or int32 counts; kFault while a fault is latched;
  /// kState unless operation enabled (Configure() selected CSP). On failure the previous target is kept.
  DriverStatus WriteTarget(double position_um);
  /// Fills and returns the preallocated RPDO1 frame: the controlword step towards the power target and
  /// the target counts. While not operation enabled the target follows position actual, so enabling
  /// never jumps; after enabling it holds that position until WriteTarget(). While a fault is latched
  /// the power target is forced to quick stop (ramp down, then disable).
  const hal::CanFrame& PrepareRpdo();

  // ---- state (as of the last OnFrame/Update) ----
  std::uint8_t node_id() const { return config_.node_id; }
  const Cia402DriveConfig& config() const { return config_; }
  PowerState power_state() const { return DecodePowerState(statusword_); }
  std::uint16_t statusword() const { return statusword_; }
  std::uint16_t controlword() const { return controlword_; }
  bool operation_enabled() const { return power_state() == PowerState::kOperationEnabled; }
  std::int32_t position_actual_counts() const { return position_actual_counts_; }
  double position_actual_um() const { return config_.scaling.ToUm(position_actual_counts_); }
  /// Following error from TPDO2 (0 unless map_following_error_tpdo).
  double following_error_um() const;
  std::int32_t target_counts() const { return target_counts_; }
  double target_um() const { return config_.scaling.ToUm(target_counts_); }
  bool has_position() const { return tpdo_count_ > 0; }
  std::uint64_t tpdo_count() const { return tpdo_count_; }
  hal::TimePoint last_tpdo_time() const { return last_tpdo_; }
  DriveFault fault() const { return fault_; }
  bool faulted() const { return fault_ != DriveFault::kNone; }
  /// The last EMCY received (error_code 0 if none).
  const EmcyMessage& last_emcy() const { return last_emcy_; }
  /// The error code (CiA 301 / 402) of the first EMCY with a non-zero code since construction or the
  /// last RequestFaultReset(), 0 if none: the drive's own reason for its fault, kept when a later EMCY
  /// 0x0000 (error reset) arrives and whichever supervision latched fault() first.
  std::uint16_t fault_emcy_code() const { return fault_emcy_code_; }
  NmtState nmt_state() const { return heartbeat_.state(); }
  PowerTarget power_target() const { return power_target_; }

 private:
  void Latch(DriveFault fault);
  DriverStatus ConfigureMasterSupervision(SdoClient& sdo);

  Cia402DriveConfig config_;
  HeartbeatConsumer heartbeat_;
  hal::CanFrame rpdo_;
  std::uint16_t statusword_ = 0;
  std::uint16_t controlword_ = 0;
  std::int32_t position_actual_counts_ = 0;
  std::int32_t following_error_counts_ = 0;
  std::int32_t target_counts_ = 0;
  bool target_written_ = false;
  bool supervising_ = false;
  /// The node reported operational since supervision started. Until then a heartbeat with another state
  /// is the node's state before it took the NMT start (a heartbeat that crossed the command on the bus),
  /// not a fault; the node must report operational within heartbeat_timeout of the start.
  bool seen_operational_ = false;
  bool restart_supervision_ = false;  ///< set by RequestFaultReset: the next Update re-arms the timeouts
  bool fault_reset_pending_ = false;
  bool fault_reset_edge_sent_ = false;  ///< the edge of the pending reset went out
  std::uint64_t tpdo_count_ = 0;
  hal::TimePoint last_tpdo_{};
  hal::TimePoint supervision_start_{};
  DriveFault fault_ = DriveFault::kNone;
  EmcyMessage last_emcy_;
  std::uint16_t fault_emcy_code_ = 0;
  PowerTarget power_target_ = PowerTarget::kDisabled;
};

}  // namespace ioct::drivers
