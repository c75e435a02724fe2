#pragma once
/// @file SimulatedDrive: one CiA 402 servo drive node for ioct-drive-sim: NMT slave (boot-up,
/// pre-operational, operational, stopped, resets), heartbeat producer (0x1017), SDO server, PDOs
/// configurable over SDO (0x1400/0x1600, 0x1800/0x1A00), SYNC consumer, EMCY producer, the CiA 402
/// power state machine, cyclic synchronous position (8) and profile position (1) modes, a stage model
/// with encoder quantisation and a seeded positioning error that the encoder does not see (the
/// paper's robot: 5 +- 2 um per axis), following-error supervision (0x6065/0x6066, EMCY 0x8611).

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

 private:
  void BuildDictionary();
  void ApplyControlword(std::uint16_t controlword);
  void EnterFault(std::uint16_t error_code);
  void SendEmcy(std::uint16_t error_code);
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
