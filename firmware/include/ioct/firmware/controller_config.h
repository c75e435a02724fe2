#pragma once
/// @file ControllerConfig: everything the motion controller needs to know about the robot, the bus and
/// its own timing, read from JSON (docs/controller.md lists every key with its accepted range).
///
/// Frames and units: the robot base frame R has its axes along the X/Y/Z linear stages; the needle is
/// rigidly mounted, so the tip is p_R(tip) = q + tip_offset_R_um, with q the joint positions in Q space
/// (um, one linear joint per axis). Workspace box and tip offset in R, um; joint limits in Q, um.

#include <array>
#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include "ioct/firmware/motion_types.h"

namespace ioct::firmware {

/// One drive-actuated joint.
struct JointConfig {
  std::string name = "x";              ///< for logs, e.g. "x"
  Axis axis = Axis::kX;                ///< which robot axis the linear stage moves
  std::uint8_t node_id = 1;            ///< CANopen node id, 1..127
  double counts_per_um = 10.0;         ///< encoder counts per um, |value| in 1e-6..1e6 (negative reverses)
  double min_position_um = -10'000.0;  ///< joint limit (Q), um
  double max_position_um = 10'000.0;   ///< joint limit (Q), um; > min_position_um
};

/// Speed and acceleration maxima of one motion phase (CRTK-like per-phase limits).
struct PhaseLimits {
  double max_speed_um_per_s = 1000.0;   ///< (0, 1e5]
  double max_accel_um_per_s2 = 5000.0;  ///< (0, 1e7]
};

/// The controller's configuration. Aggregate with defaults for a 3-axis Cartesian robot; Validate()
/// before use.
struct ControllerConfig {
  /// Drive-actuated joints, exactly one per axis X, Y, Z (roll/tilt joints are not part of this build:
  /// configured off, as the default).
  std::vector<JointConfig> joints;
  /// Tip position in R when all joints are at 0 um.
  Vec3 tip_offset_R_um{0.0, 0.0, 0.0};
  /// Workspace box of the tip in R, um. min < max per axis.
  Vec3 workspace_min_R_um{-5000.0, -5000.0, -5000.0};
  Vec3 workspace_max_R_um{5000.0, 5000.0, 5000.0};
  /// Per-phase maxima; HOLD has none (it does not move). Index with PhaseIndex().
  std::array<PhaseLimits, kMovingPhaseCount> phase_limits{};
  /// Upper bound of a segment's contact_speed_um_per_s, (0, 1e4].
  double max_contact_speed_um_per_s = 100.0;
  /// Cycle period of the real-time loop, 250..100000 us; the bus load must stay <= 70 %.
  std::chrono::microseconds period{2000};
  /// CAN bit rate, one of 125000, 250000, 500000, 800000, 1000000 bit/s.
  std::uint32_t can_bitrate_bit_per_s = 1'000'000;
  /// Host heartbeat timeout, 10..10000 ms; at least 3 cycle periods.
  std::chrono::milliseconds heartbeat_timeout{250};
  /// Largest |setpoint - measured| per joint before a FOLLOWING_ERROR fault, (0, 10000] um.
  double following_error_limit_um = 100.0;
  /// A plan's first point must be within this distance of the current setpoint, (0, 1000] um.
  double plan_start_tolerance_um = 10.0;
  /// Deceleration of controlled stops (heartbeat loss, pedal released, abort), (0, 1e7] um/s^2.
  double stop_decel_um_per_s2 = 10'000.0;
  /// ControllerState publication period, 5..1000 ms, at least one cycle period.
  std::chrono::milliseconds state_period{20};
  /// Drive heartbeat producer time (0x1017), 10..1000 ms; the consumer timeout is 3x that.
  std::chrono::milliseconds drive_heartbeat_period{50};
  /// The controller's own CANopen node id, 1..127 and no joint's: its heartbeat is COB-ID 0x700 + this.
  std::uint8_t controller_node_id = 127;
  /// Period of the controller's heartbeat, which the drives supervise; sent from the cyclic loop (and
  /// during the blocking start-up and shutdown). 1..1000 ms, at least one cycle period.
  std::chrono::milliseconds controller_heartbeat_period{20};
  /// Drive-side supervision: each drive's consumer heartbeat time for the controller (0x1016:01). A drive
  /// that hears no controller heartbeat for this long while operation enabled sends EMCY 0x8130 and
  /// quick-stops by itself (0x6007 = 3). At least 3 controller heartbeat periods, at most 10000 ms.
  std::chrono::milliseconds drive_supervision_timeout{100};
  /// Drive-side supervision of the controller's RPDOs: each drive's RPDO1 deadline (event timer
  /// 0x1400:05, CiA 301). A drive that receives no RPDO1 for this long while operation enabled sends
  /// EMCY 0x8250 and quick-stops by itself (0x6007 = 3), even while the heartbeat goes on. 0 = not
  /// configured (for drives without RPDO deadline monitoring), else at least 3 cycle periods, at most
  /// 10000 ms.
  std::chrono::milliseconds drive_rpdo_timeout{100};
  /// After an operator's fault reset every drive must be operation enabled within this time, 10..10000 ms;
  /// otherwise FAULT_RESET_FAILED is latched naming the drive.
  std::chrono::milliseconds fault_reset_timeout{500};
  /// Oldest safety I/O sample (SafetyInputs::sample_time) the cyclic thread still trusts, 20..500 ms and
  /// at least 2 cycle periods; older, it is lost I/O (IO_LOST, latched) even if it said pedal pressed.
  /// The I/O thread polls every 10 ms (kSafetyIoPollInterval), so the lower bound leaves two polls.
  std::chrono::milliseconds safety_io_max_age{30};
  /// TPDO1 must arrive within this many cycle periods, 2..100 (LOST_TPDO fault otherwise).
  int tpdo_timeout_cycles = 10;
  /// Longest an approval may be valid for when the controller receives the plan (its expiry minus the
  /// controller's time), 100..600000 ms; a plan whose approval expires later is refused.
  std::chrono::milliseconds max_approval_validity{60'000};
  /// A session that sends nothing (no heartbeat either) for this long is closed, 100..60000 ms and at
  /// least heartbeat_timeout: its plan has stopped on the heartbeat watchdog already, and the one host
  /// slot is free again for the host that replaces it.
  std::chrono::milliseconds session_idle_timeout{2'000};
  /// Hex key file shared with the host (ioct/proto/approval_token.h); relative paths are resolved
  /// against the configuration file's folder by LoadControllerConfig.
  std::string approval_key_file;

  /// Throws std::invalid_argument naming the field (JSON key), its value and the accepted range, or
  /// the bus load when it exceeds kMaxBusLoad (see bus_load.h).
  void Validate() const;
  /// The limits of a moving phase. Precondition: phase is not kHold (checked).
  const PhaseLimits& Limits(Phase phase) const;
  /// Joint positions for the tip at p_R (um), in joint order.
  void TipToJoints(const Vec3& p_R_um, double* q_um) const;
  /// Tip position for joint positions q (um, joint order).
  Vec3 JointsToTip(const double* q_um) const;
};

/// A configuration for three joints X/Y/Z on nodes 1, 2, 3 with defaults everywhere else (no key
/// file): a starting point for tests and docs/controller.md.
ControllerConfig DefaultControllerConfig();

/// Parses JSON text (keys as in docs/controller.md; unknown keys are refused so that a typo does not
/// pass silently). Throws std::invalid_argument naming the key and the expected type, then Validate()s.
ControllerConfig ParseControllerConfig(const std::string& json_text);

/// Reads and parses a JSON file; a relative approval_key_file is resolved against the file's folder.
/// Throws std::runtime_error when unreadable, std::invalid_argument as ParseControllerConfig.
ControllerConfig LoadControllerConfig(const std::string& path);

}  // namespace ioct::firmware
