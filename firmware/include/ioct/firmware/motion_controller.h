#pragma once
/// @file MotionController: one tick of the deterministic cyclic path. Reads the drives, takes the
/// commands of the communication thread and the samples of the I/O thread from their queues, runs the
/// safety supervision and the state machine, advances the profile of the active segment and writes the
/// joint setpoints. Publishes a StateSnapshot every state period. No heap allocation, no blocking, no
/// unbounded loop: every queue is drained at most its capacity per tick.
///
/// State machine and fault reactions (docs/controller.md has the diagram, docs/safety.md the rules):
///   E-stop chain open or I/O lost   -> DISABLED at once: power off, plan dropped, E_STOP / IO_LOST
///                                      latched (IO_LOST once the module has answered at least once).
///                                      I/O lost: a failed poll, a stale module, or a sample older than
///                                      safety_io_max_age (the I/O thread stalled), whatever it said.
///   bus-off, drive fault, drive silent, lost TPDO, following error, FAULT_RESET_FAILED
///                                   -> FAULT: every joint quick-stopped, plan dropped, fault latched.
///   host heartbeat lost, or the host's session ended during a plan (SESSION_ENDED)
///                                   -> FAULT: controlled stop at stop_decel_um_per_s2 beginning in the
///                                      tick that detects it, then hold position (drives stay enabled).
///   pedal released while moving     -> PAUSED: controlled stop, hold; pedal pressed again -> resume.
///   Abort (its own atomic path)     -> controlled stop, plan dropped, no fault.
/// Every latched fault stays, across sessions and reconnects, until the operator's authenticated fault
/// reset (HostCommand::kFaultReset, verified by HostLink). A reset is refused while the E-stop chain is
/// open or the I/O module silent; otherwise it clears the latch, resets the drives (CiA 402 fault reset)
/// and lets them enable: ENABLED and idle, never restarting a plan. A drive not operation enabled within
/// fault_reset_timeout latches FAULT_RESET_FAILED. A new session (Hello) resets nothing.
///
/// Frames and units: tip setpoint p_R = q + tip_offset_R_um (R, um); joint positions q in Q, um.

#include <chrono>
#include <cstdint>

#include "ioct/firmware/controller_channels.h"
#include "ioct/firmware/controller_config.h"
#include "ioct/firmware/joint_bus.h"
#include "ioct/firmware/profile_generator.h"
#include "ioct/proto/heartbeat.h"

namespace ioct::firmware {

/// Where the E-stop and the dead-man pedal come from.
enum class SafetyIoSource : std::uint8_t {
  /// The safety I/O module's samples (SafetyIoPoller through ControllerChannels::safety): E-stop, pedal,
  /// and their age, supervised every tick. What every real bus needs.
  kModule,
  /// None: the E-stop reads released and the pedal pressed, always. Only for the simulated bus
  /// (`ioct-controller --simulated-safety-io`, refused on socketcan) and for unit tests.
  kSimulated,
};

/// Thread safety: Tick() runs on the cyclic thread only; the channels are the only shared state.
class MotionController {
 public:
  /// `config` must be Validate()d (copied). `bus` and `channels` must outlive the controller.
  /// `safety_io`: kModule supervises the samples of the safety I/O module; kSimulated runs without one
  /// (see SafetyIoSource; the hardware E-stop chain, if any, still cuts power).
  MotionController(const ControllerConfig& config, JointBus& bus, ControllerChannels& channels,
                   SafetyIoSource safety_io);

  /// One cycle at `now` (the tick's start on the monotonic clock).
  void Tick(TimePoint now);

  OperatingState operating_state() const { return snapshot_.operating_state; }
  /// The latest state (also what was last published).
  const StateSnapshot& snapshot() const { return snapshot_; }
  /// Tip setpoint in R, um.
  const Vec3& setpoint_R_um() const { return setpoint_R_um_; }
  bool busy() const { return has_plan_; }
  std::uint64_t tick_count() const { return tick_count_; }

 private:
  void DrainCommands(TimePoint now);
  /// Applies the Aborts counted up to `aborts` (ControllerChannels::aborts) not applied yet.
  void ApplyAborts(std::uint64_t aborts);
  /// The operator's authenticated reset answering `challenge` (see the file comment).
  void ResetFaults(TimePoint now, std::uint64_t challenge);
  /// The faults that stop under control and hold with the drives enabled (heartbeat lost, session ended).
  static bool IsControlledStop(FaultCode code);
  /// The first latched fault that is not a controlled stop (quick stop or power off); kNone if none.
  FaultCode FirstHardFault() const;
  void DrainSafety();
  void StartPlan(const PlanSegments& plan);
  void DropPlan(FaultCode cause);
  /// Latches a fault once per (code, node); a drive fault latched before its EMCY arrived gains the code.
  void Latch(FaultCode code, std::uint8_t node_id, double value, double limit,
             std::uint16_t emcy_error_code = 0);
  bool HasLatched(FaultCode code) const;
  void Supervise(TimePoint now);
  /// After a fault reset: latches FAULT_RESET_FAILED for each drive not enabled within the timeout.
  void SuperviseReset(TimePoint now, bool all_enabled);
  void Emit(const ControllerEvent& event);
  void AdvanceMotion();
  /// Updates the snapshot; pushes it to the communication thread when `send`.
  void Publish(TimePoint now, bool send);
  void SetpointFromMeasured();

  ControllerConfig config_;
  JointBus& bus_;
  ControllerChannels& channels_;
  SafetyIoSource safety_io_;
  ProfileGenerator profile_;
  ioct::proto::HeartbeatWatchdog watchdog_;
  std::int64_t publish_every_ticks_;

  JointFeedback feedback_[kMaxJoints];
  double q_setpoint_um_[kMaxJoints] = {};
  Vec3 setpoint_R_um_ = Vec3::Zero();
  Vec3 measured_R_um_ = Vec3::Zero();
  double following_error_um_ = 0.0;
  SafetyInputs safety_;
  bool contact_input_ = false;
  bool contact_seen_in_plan_ = false;

  // The plan being executed (a copy: the command queue's slot is reused).
  PlanSegments plan_;
  bool has_plan_ = false;
  std::size_t segment_index_ = 0;
  bool aborting_ = false;  ///< stopping because of Abort or heartbeat loss; drop when stopped
  FaultCode abort_cause_ = FaultCode::kNone;

  std::uint64_t aborts_applied_ = 0;  ///< ControllerChannels::aborts already acted on

  // Latched faults (cleared only by the operator's fault reset) and the current E-stop / I/O inputs.
  FaultRecord latched_[kMaxFaults];
  std::size_t latched_count_ = 0;
  bool estop_ = false;
  bool io_lost_ = false;
  bool io_answered_ = false;  ///< the I/O module gave a valid sample once: losing it now latches IO_LOST
  bool was_enabled_ = false;
  bool reset_pending_ = false;  ///< a fault reset waits for every drive to be operation enabled
  TimePoint reset_time_{};

  StateSnapshot snapshot_;
  std::uint64_t plans_completed_ = 0;
  std::uint64_t tick_count_ = 0;
};

}  // namespace ioct::firmware
