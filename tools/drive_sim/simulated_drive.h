#pragma once
/// @file SimulatedDrive: one CiA 402 servo drive node for ioct-drive-sim: NMT slave (boot-up,
/// pre-operational, operational, stopped, resets), heartbeat producer (0x1017), SDO server, PDOs
/// configurable over SDO (0x1400/0x1600, 0x1800/0x1A00), SYNC consumer, EMCY producer, the CiA 402
/// power state machine, cyclic synchronous position (8) and profile position (1) modes, a stage model
/// with encoder quantisation and a seeded positioning error that the encoder does not see (the
/// paper's robot: 5 +- 2 um per axis), following-error supervision (0x6065/0x6066, EMCY 0x8611), and
/// supervision of its master: a heartbeat consumer (0x1016, CiA 301) whose heartbeat event sends EMCY
/// 0x8130 and, while operation enabled, performs the abort connection option code (0x6007, CiA 402),
/// and an RPDO deadline (the event timer 0x1400+n:05 of a receive PDO, CiA 301) whose expiry sends
/// EMCY 0x8250 (RPDO timeout) and performs the same 0x6007 action.
///
/// Master supervision in detail (docs/can.md, "Drive simulator"): 0x1016 has one entry, sub 1 = (node id
/// << 16) | time ms, 0 by default (not used). Monitoring starts with the first heartbeat (or boot-up) of
/// that node after the entry was written, as CiA 301 says, so masters that produce no heartbeat and never
/// write 0x1016 are not supervised. When no heartbeat arrived for longer than the time: a heartbeat event
/// (EMCY 0x8130, error register generic + communication bits; the consumer waits for the next first
/// heartbeat), and, in operation enabled, the 0x6007 action: 0 none, 1 fault (fault reaction, Fault; the
/// EMCY is the fault's), 2 disable voltage (switch on disabled), 3 quick stop (quick stop active, then per
/// 0x605A). The communication error clears, with EMCY 0x0000, when the master's heartbeat comes back or
/// 0x1016 is written again.
///
/// RPDO deadline: 0x1400+n:05 (UNSIGNED16 ms, 0 by default = not monitored). Monitoring starts with the
/// first reception of that RPDO after the entry was written (CiA 301) and only in NMT operational (PDOs
/// exist only there; leaving operational disarms it). When no RPDO n arrived for longer than the time:
/// EMCY 0x8250 (error register generic + communication), the 0x6007 action while operation enabled,
/// and the deadline waits for the next RPDO n, whose arrival clears the error with EMCY 0x0000.

#include <array>
#include <chrono>
#include <cstdint>
#include <functional>
#include <random>
#include <string>

#include "ioct/drivers/canopen.h"
#include "ioct/drivers/cia402.h"
#include "ioct/hal/can_frame.h"
#include "object_dictionary.h"
#include "sdo_server.h"
#include "stage_model.h"

namespace ioct::tools {

struct SimulatedDriveOptions {
  std::uint8_t node_id = 1;
  double counts_per_um = 10.0;           ///< encoder resolution: 0.1 um per count
  double max_speed_um_per_s = 20'000.0;  ///< stage speed limit
  double lag_ms = 2.0;                   ///< first-order lag of the stage
  double position_error_mean_um = 5.0;   ///< magnitude of the unseen positioning error per axis
  double position_error_sd_um = 2.0;
  std::uint16_t heartbeat_ms = 100;  ///< initial 0x1017 (0 = no heartbeat)
  std::uint64_t seed = 1;
  double initial_position_um = 0.0;
};

class SimulatedDrive {
 public:
  using Emit = std::function<void(const hal::CanFrame&)>;

  SimulatedDrive(const SimulatedDriveOptions& options, Emit emit);

  /// Power-on: boot-up message, pre-operational.
  void Boot(hal::TimePoint now);
  /// A frame from the bus (NMT, SYNC, SDO request, RPDO).
  void OnFrame(const hal::CanFrame& frame, hal::TimePoint now);
  /// Advances motion, fault reaction, heartbeat and event-driven TPDOs to `now`.
  void Step(hal::TimePoint now);
  /// Raises a drive fault: fault reaction, then fault, with an EMCY carrying `error_code`.
  void InjectFault(std::uint16_t error_code);

  std::uint8_t node_id() const { return options_.node_id; }
  drivers::PowerState power_state() const { return power_state_; }
  drivers::NmtState nmt_state() const { return nmt_state_; }
  std::int8_t mode() const { return mode_display_; }
  std::int32_t position_actual_counts() const;
  /// Where the joint really is, um: encoder position plus the unseen positioning error.
  double true_position_um() const;
  double position_error_um() const { return position_error_um_; }
  std::uint16_t statusword() const;
  /// Heartbeat events of the master supervision (0x1016) since construction.
  std::uint64_t heartbeat_events() const { return heartbeat_events_; }
  /// RPDO deadline expiries (0x1400+n:05) since construction.
  std::uint64_t rpdo_timeouts() const { return rpdo_timeouts_; }
  /// A heartbeat event or an RPDO timeout is present (error register bit 4) until the master's
  /// heartbeat, or the RPDO, returns.
  bool communication_error() const { return heartbeat_error_ || rpdo_error_; }

 private:
  void BuildDictionary();
  void ApplyControlword(std::uint16_t controlword);
  void EnterFault(std::uint16_t error_code);
  void SendEmcy(std::uint16_t error_code);
  std::uint8_t ErrorRegister() const;
  void BeginQuickStop();
  void OnMasterHeartbeat(std::uint8_t producer, hal::TimePoint now);
  void SuperviseMaster(hal::TimePoint now);
  void SuperviseRpdos(hal::TimePoint now);
  /// A lost connection to the master: EMCY `emcy_code`, then the 0x6007 action if operation enabled.
  void LoseConnection(std::uint16_t emcy_code);
  /// Clears `error` (heartbeat_error_ or rpdo_error_) with an EMCY error reset if it was set.
  void ClearCommunicationError(bool& error);
  void OnSync();
  void SendTpdo(int number);
  void ApplyRpdo(int number, const hal::CanFrame& frame);
  void UpdateObjects();
  void DrawPositionError();
  std::uint32_t CheckMapping(std::uint16_t mapping_index, std::uint32_t entry) const;

  SimulatedDriveOptions options_;
  Emit emit_;
  ObjectDictionary dictionary_;
  SdoServer sdo_;
  StageModel stage_;
  ProfileGenerator profile_;
  std::mt19937_64 random_;
  drivers::NmtState nmt_state_ = drivers::NmtState::kBootUp;
  drivers::PowerState power_state_ = drivers::PowerState::kNotReadyToSwitchOn;
  std::int8_t mode_display_ = 0;
  std::uint16_t last_controlword_ = 0;
  std::uint16_t error_code_ = 0;
  bool set_point_acknowledge_ = false;
  bool following_error_ = false;
  double csp_setpoint_counts_ = 0.0;
  double position_error_um_ = 0.0;
  double moved_since_draw_counts_ = 0.0;
  hal::TimePoint last_step_{};  ///< the time the stage was last integrated to (Step only)
  hal::TimePoint now_{};        ///< the latest time seen, by Step or OnFrame: for time stamps
  hal::TimePoint next_heartbeat_{};
  hal::TimePoint fault_reaction_end_{};
  hal::TimePoint quick_stop_end_{};
  hal::TimePoint following_error_since_{};
  hal::TimePoint at_rest_since_{};
  bool master_heartbeat_seen_ = false;  ///< 0x1016 consumer active: a heartbeat arrived since the write
  hal::TimePoint master_heartbeat_last_{};
  bool heartbeat_error_ = false;  ///< a heartbeat event of 0x1016, until the master's heartbeat returns
  std::uint64_t heartbeat_events_ = 0;
  std::array<bool, 2> rpdo_deadline_armed_{};  ///< 0x1400+n:05 set and RPDO n received since
  std::array<hal::TimePoint, 2> last_rpdo_{};
  bool rpdo_error_ = false;  ///< an RPDO timeout, until that RPDO arrives again
  std::uint64_t rpdo_timeouts_ = 0;
  bool following_error_timing_ = false;
  bool at_rest_ = true;
  bool booted_ = false;
  std::array<hal::CanFrame, 2> pending_rpdo_{};
  std::array<bool, 2> rpdo_pending_{};
  std::array<int, 2> tpdo_sync_count_{};
  std::array<std::uint16_t, 2> last_event_statusword_{};
  std::array<hal::TimePoint, 2> last_event_tpdo_{};
};

}  // namespace ioct::tools
