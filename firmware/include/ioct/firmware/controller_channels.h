#pragma once
/// @file The messages the controller's threads exchange and the lock-free queues that carry them. The
/// real-time (cyclic) thread and the non-real-time threads share nothing else: no locks, no pointers
/// into each other's memory. Every element is a plain fixed-size value (copied in and out), so the
/// cyclic path never allocates.
///
///   communication thread --HostCommand-->   cyclic thread --StateSnapshot-->   communication thread
///   communication thread --aborts (atomic)->               --ControllerEvent--> communication thread
///   I/O thread          --SafetyInputs-->
///
/// Abort has its own path, a counter the cyclic thread reads every tick, so a full command queue can never
/// drop it. Each queued command carries the counter's value when it was queued, so the cyclic thread
/// applies an Abort exactly between the commands that came before and after it.
///
/// Frames and units: points in R, um; joint positions in Q, um.

#include <atomic>
#include <cstdint>

#include "ioct/firmware/fault.h"
#include "ioct/firmware/motion_types.h"
#include "ioct/firmware/spsc_queue.h"

namespace ioct::firmware {

/// Communication thread -> cyclic thread.
struct HostCommand {
  enum class Kind : std::uint8_t {
    kStartPlan,       ///< run `plan` (accepted by PlanAcceptor)
    kHeartbeat,       ///< the host is alive (feeds the watchdog)
    kSessionStarted,  ///< a host completed Hello: arms the watchdog (it resets nothing)
    kSessionEnded,    ///< the session's connection closed: a running plan stops (SESSION_ENDED)
    kFaultReset,      ///< the operator's reset, its signature verified by HostLink (fault_reset.h)
  };
  Kind kind = Kind::kHeartbeat;
  std::uint64_t aborts_before = 0;          ///< ControllerChannels::aborts when this command was queued
  std::uint64_t fault_reset_challenge = 0;  ///< kFaultReset: the challenge it answered (for the answer)
  PlanSegments plan;                        ///< kStartPlan only
};

/// I/O thread -> cyclic thread: the safety I/O module's last sample (ioct::drivers::IoModuleState).
/// The cyclic thread trusts a sample only for ControllerConfig::safety_io_max_age after `sample_time`:
/// older, it is lost I/O (IO_LOST), whatever it says. A sample without a time (the default) is stale.
struct SafetyInputs {
  bool valid = false;             ///< the module answered and is not stale
  bool estop_active = true;       ///< E-stop chain open (or module untrusted)
  bool pedal_pressed = false;     ///< the surgeon's dead-man pedal is held
  bool contact_detected = false;  ///< a force/contact input, if the module has one
  /// When the I/O thread read the module, on the controller's monotonic clock (the hal::Clock the
  /// cyclic loop runs on): taken before the Modbus request, so never later than the inputs themselves.
  TimePoint sample_time{};
};

/// The controller's operating state (CRTK operating_state).
enum class OperatingState : std::uint8_t { kDisabled, kEnabled, kPaused, kFault };

/// Cyclic thread -> communication thread, at the configured state period: what ControllerState carries.
struct StateSnapshot {
  OperatingState operating_state = OperatingState::kDisabled;
  bool is_homed = false;
  bool is_busy = false;
  std::size_t joint_count = 0;
  double measured_jp_um[kMaxJoints] = {};
  Vec3 measured_cp_R_um = Vec3::Zero();
  Vec3 setpoint_cp_R_um = Vec3::Zero();
  double following_error_um = 0.0;
  std::uint64_t active_plan_id = 0;
  std::uint32_t active_segment_sequence_number = 0;
  Phase active_phase = Phase::kHold;
  bool has_active_segment = false;
  std::size_t fault_count = 0;
  FaultRecord faults[kMaxFaults];
  bool contact_detected = false;
  TimePoint time{};
  std::uint64_t plans_completed = 0;
  std::uint64_t tick_count = 0;
};

/// Cyclic thread -> communication thread: things that happened once.
struct ControllerEvent {
  enum class Kind : std::uint8_t {
    kPlanRejected,  ///< the cyclic path could not start a plan (busy, fault, wrong start point)
    kPlanStarted,
    kPlanCompleted,
    kPlanAborted,  ///< stopped by Abort, a fault or the E-stop before its end
    kFaultRaised,
    kFaultUpdated,       ///< a latched fault's drive sent its EMCY a cycle later: `fault` now names the code
    kFaultResetDone,     ///< latched faults cleared, drives asked to reset and enable; no plan started
    kFaultResetRefused,  ///< the cause persists (`reason`): nothing was reset
  };
  enum class Reason : std::uint8_t {
    kNone,
    kBusy,
    kNotEnabled,
    kStartMismatch,
    kEmergencyStopActive,  ///< kFaultResetRefused: the E-stop chain is still open
    kIoLost,               ///< kFaultResetRefused: the safety I/O module still does not answer
  };
  Kind kind = Kind::kPlanStarted;
  Reason reason = Reason::kNone;
  std::uint64_t plan_id = 0;
  std::uint64_t fault_reset_challenge = 0;  ///< kFaultResetDone / kFaultResetRefused
  FaultRecord fault;                        ///< kFaultRaised; kPlanAborted: the cause (kNone for Abort)
  double value = 0.0;  ///< kStartMismatch: distance of the plan's start from the setpoint, um
  double limit = 0.0;  ///< kStartMismatch: plan_start_tolerance_um
};

/// The queues of one controller. Large (plans are copied by value): allocate once, e.g. with
/// std::make_unique, before the threads start.
struct ControllerChannels {
  /// Aborts requested so far: the communication thread increments it, the cyclic thread reads it.
  std::atomic<std::uint64_t> aborts{0};
  static_assert(std::atomic<std::uint64_t>::is_always_lock_free, "the cyclic thread never blocks");
  SpscQueue<HostCommand, 16> commands;
  SpscQueue<SafetyInputs, 16> safety;
  SpscQueue<StateSnapshot, 16> states;
  SpscQueue<ControllerEvent, 64> events;
};

}  // namespace ioct::firmware
