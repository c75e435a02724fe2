#include "ioct/firmware/motion_controller.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "ioct/proto/check.h"

namespace ioct::firmware {

MotionController::MotionController(const ControllerConfig& config, JointBus& bus,
                                   ControllerChannels& channels, SafetyIoSource safety_io)
    : config_(config),
      bus_(bus),
      channels_(channels),
      safety_io_(safety_io),
      profile_(config.period),
      watchdog_(config.heartbeat_timeout),
      publish_every_ticks_(std::max<std::int64_t>(
          1, std::chrono::duration_cast<std::chrono::microseconds>(config.state_period).count() /
                 config.period.count())) {
  IOCT_CHECK(bus.joint_count() == config.joints.size() && config.joints.size() <= kMaxJoints,
             "bus has " + std::to_string(bus.joint_count()) + " joints, configuration " +
                 std::to_string(config.joints.size()));
  if (safety_io_ == SafetyIoSource::kSimulated)
    safety_ = SafetyInputs{.valid = true, .estop_active = false, .pedal_pressed = true};
  setpoint_R_um_ = config_.JointsToTip(q_setpoint_um_);
}

void MotionController::Emit(const ControllerEvent& event) {
  // A full event queue means the communication thread is stuck; the state snapshots still say it all.
  (void)channels_.events.TryPush(event);
}

bool MotionController::HasLatched(FaultCode code) const {
  for (std::size_t i = 0; i < latched_count_; ++i) {
    if (latched_[i].code == code) return true;
  }
  return false;
}

void MotionController::Latch(FaultCode code, std::uint8_t node_id, double value, double limit,
                             std::uint16_t emcy_error_code) {
  for (std::size_t i = 0; i < latched_count_; ++i) {
    if (latched_[i].code == code && latched_[i].node_id == node_id) {
      // The drive's EMCY may arrive a tick after its statusword's fault bit: the state then names it,
      // and so does the log (kFaultUpdated).
      if (latched_[i].emcy_error_code == 0 && emcy_error_code != 0) {
        latched_[i].emcy_error_code = emcy_error_code;
        ControllerEvent event;
        event.kind = ControllerEvent::Kind::kFaultUpdated;
        event.fault = latched_[i];
        event.plan_id = has_plan_ ? plan_.plan_id : 0;
        Emit(event);
      }
      return;
    }
  }
  const FaultRecord record{code, node_id, value, limit, emcy_error_code};
  if (latched_count_ < kMaxFaults) latched_[latched_count_++] = record;
  ControllerEvent event;
  event.kind = ControllerEvent::Kind::kFaultRaised;
  event.fault = record;
  event.plan_id = has_plan_ ? plan_.plan_id : 0;
  Emit(event);
}

void MotionController::DrainSafety() {
  for (std::size_t i = 0; i < channels_.safety.capacity(); ++i) {
    if (!channels_.safety.TryPop(&safety_)) break;
  }
  if (safety_io_ == SafetyIoSource::kSimulated)
    safety_ = SafetyInputs{.valid = true, .estop_active = false, .pedal_pressed = true};
}

void MotionController::DrainCommands(TimePoint now) {
  for (std::size_t i = 0; i < channels_.commands.capacity(); ++i) {
    const HostCommand* command = channels_.commands.Front();
    if (command == nullptr) break;
    ApplyAborts(command->aborts_before);  // an Abort sent before this command acts before it
    switch (command->kind) {
      case HostCommand::Kind::kHeartbeat:
        watchdog_.Feed(now);
        break;
      case HostCommand::Kind::kSessionStarted:
        watchdog_.Arm(now);  // and nothing else: a Hello proves nothing about who sent it
        break;
      case HostCommand::Kind::kSessionEnded:
        // Nobody is left to watch the motion or to stop it: stop now rather than at the heartbeat timeout.
        if (has_plan_) Latch(FaultCode::kSessionEnded, 0, 0.0, 0.0);
        watchdog_ = ioct::proto::HeartbeatWatchdog(config_.heartbeat_timeout);
        break;
      case HostCommand::Kind::kFaultReset:
        ResetFaults(now, command->fault_reset_challenge);
        break;
      case HostCommand::Kind::kStartPlan:
        StartPlan(command->plan);
        break;
    }
    channels_.commands.Pop();
  }
  ApplyAborts(channels_.aborts.load(std::memory_order_acquire));
}

void MotionController::ApplyAborts(std::uint64_t aborts) {
  if (aborts <= aborts_applied_) return;
  aborts_applied_ = aborts;
  if (has_plan_ && !aborting_) {
    aborting_ = true;
    abort_cause_ = FaultCode::kNone;
  }
}

bool MotionController::IsControlledStop(FaultCode code) {
  return code == FaultCode::kHeartbeatLost || code == FaultCode::kSessionEnded;
}

FaultCode MotionController::FirstHardFault() const {
  for (std::size_t i = 0; i < latched_count_; ++i) {
    if (!IsControlledStop(latched_[i].code)) return latched_[i].code;
  }
  return FaultCode::kNone;
}

void MotionController::ResetFaults(TimePoint now, std::uint64_t challenge) {
  ControllerEvent event;
  event.fault_reset_challenge = challenge;
  if (estop_ || io_lost_) {
    // ISO 13850: the E-stop device must be released before a reset can take effect.
    event.kind = ControllerEvent::Kind::kFaultResetRefused;
    event.reason = estop_ ? ControllerEvent::Reason::kEmergencyStopActive : ControllerEvent::Reason::kIoLost;
    Emit(event);
    return;
  }
  latched_count_ = 0;
  bus_.ResetFaults();  // CiA 402: controlword bit 7 rising edge to every drive in fault
  // This tick's feedback was read before the reset: its faults are the ones just cleared.
  for (std::size_t i = 0; i < config_.joints.size(); ++i) feedback_[i].fault = FaultCode::kNone;
  reset_pending_ = true;
  reset_time_ = now;
  event.kind = ControllerEvent::Kind::kFaultResetDone;
  Emit(event);
}

void MotionController::StartPlan(const PlanSegments& plan) {
  ControllerEvent event;
  event.kind = ControllerEvent::Kind::kPlanRejected;
  event.plan_id = plan.plan_id;
  if (has_plan_) {
    event.reason = ControllerEvent::Reason::kBusy;
    Emit(event);
    return;
  }
  if (estop_ || io_lost_ || latched_count_ > 0 || !was_enabled_) {
    event.reason = ControllerEvent::Reason::kNotEnabled;
    Emit(event);
    return;
  }
  IOCT_CHECK(plan.segment_count >= 1 && plan.segment_count <= kMaxSegments,
             "accepted plan with " + std::to_string(plan.segment_count) + " segments");
  const double distance_um = (plan.segments[0].start_R_um - setpoint_R_um_).norm();
  if (!(distance_um <= config_.plan_start_tolerance_um)) {
    event.reason = ControllerEvent::Reason::kStartMismatch;
    event.value = distance_um;
    event.limit = config_.plan_start_tolerance_um;
    Emit(event);
    return;
  }
  plan_ = plan;
  has_plan_ = true;
  segment_index_ = 0;
  aborting_ = false;
  abort_cause_ = FaultCode::kNone;
  contact_seen_in_plan_ = false;
  // Start exactly where the setpoint is (within tolerance): the first segment absorbs the difference.
  plan_.segments[0].start_R_um = setpoint_R_um_;
  profile_.Start(plan_.segments[0]);
  event.kind = ControllerEvent::Kind::kPlanStarted;
  Emit(event);
}

void MotionController::DropPlan(FaultCode cause) {
  if (!has_plan_) return;
  has_plan_ = false;
  aborting_ = false;
  ControllerEvent event;
  event.kind = ControllerEvent::Kind::kPlanAborted;
  event.plan_id = plan_.plan_id;
  event.fault.code = cause;
  Emit(event);
}

void MotionController::Supervise(TimePoint now) {
  const std::size_t n = config_.joints.size();
  const bool module = safety_io_ == SafetyIoSource::kModule;
  // A sample is trusted for safety_io_max_age after it was read: a stalled I/O thread must not leave its
  // last "pedal pressed, E-stop released" in force. Losing the safety input stops; it never permits.
  const std::chrono::nanoseconds age = now - safety_.sample_time;
  const bool stale = module && safety_.valid && age > config_.safety_io_max_age;
  estop_ = module && safety_.valid && !stale && safety_.estop_active;
  io_lost_ = module && (!safety_.valid || stale);
  if (estop_) Latch(FaultCode::kEmergencyStop, 0, 0.0, 0.0);
  if (io_lost_ && io_answered_) {
    // value / limit: the sample's age and the limit in ms when it went stale; 0 for a failed poll.
    const double age_ms = stale ? std::chrono::duration<double, std::milli>(age).count() : 0.0;
    const double limit_ms =
        stale ? std::chrono::duration<double, std::milli>(config_.safety_io_max_age).count() : 0.0;
    Latch(FaultCode::kIoLost, 0, age_ms, limit_ms);
  }
  io_answered_ = io_answered_ || (module && safety_.valid && !stale);
  contact_input_ = safety_.contact_detected || bus_.contact_detected();
  if (bus_.bus_off()) Latch(FaultCode::kBusOff, 0, 0.0, 0.0);
  bool all_enabled = true;
  bool all_positions = true;
  for (std::size_t i = 0; i < n; ++i) {
    const JointFeedback& joint = feedback_[i];
    all_enabled = all_enabled && joint.enabled;
    all_positions = all_positions && joint.has_position;
    if (joint.fault != FaultCode::kNone) {
      Latch(joint.fault, config_.joints[i].node_id, 0.0, 0.0, joint.emcy_error_code);
    } else if (was_enabled_ && !joint.enabled && !estop_ && !io_lost_ && latched_count_ == 0) {
      Latch(FaultCode::kDriveFault, config_.joints[i].node_id, 0.0, 0.0);  // left operation enabled
    }
  }
  if (all_positions) {
    double q_measured_um[kMaxJoints];
    following_error_um_ = 0.0;
    std::size_t worst = 0;
    for (std::size_t i = 0; i < n; ++i) {
      q_measured_um[i] = feedback_[i].position_um;
      const double error_um = std::abs(q_setpoint_um_[i] - q_measured_um[i]);
      if (error_um > following_error_um_) {
        following_error_um_ = error_um;
        worst = i;
      }
    }
    measured_R_um_ = config_.JointsToTip(q_measured_um);
    // Only while the drives follow our setpoints (before enabling the setpoint is not theirs).
    if (was_enabled_ && all_enabled && following_error_um_ > config_.following_error_limit_um) {
      Latch(FaultCode::kFollowingError, config_.joints[worst].node_id, following_error_um_,
            config_.following_error_limit_um);
    }
  }
  if (watchdog_.Expired(now)) {
    Latch(FaultCode::kHeartbeatLost, 0, 0.0,
          std::chrono::duration<double, std::milli>(watchdog_.timeout()).count());
  }
  if (reset_pending_) SuperviseReset(now, all_enabled);
}

void MotionController::SuperviseReset(TimePoint now, bool all_enabled) {
  if (all_enabled || FirstHardFault() != FaultCode::kNone) {
    reset_pending_ = false;  // done, or a new fault stopped the drives again
    return;
  }
  if (now - reset_time_ < config_.fault_reset_timeout) return;
  reset_pending_ = false;
  const double elapsed_ms = std::chrono::duration<double, std::milli>(now - reset_time_).count();
  const double limit_ms = std::chrono::duration<double, std::milli>(config_.fault_reset_timeout).count();
  for (std::size_t i = 0; i < config_.joints.size(); ++i) {
    if (!feedback_[i].enabled)
      Latch(FaultCode::kFaultResetFailed, config_.joints[i].node_id, elapsed_ms, limit_ms);
  }
}

void MotionController::SetpointFromMeasured() {
  for (std::size_t i = 0; i < config_.joints.size(); ++i) {
    if (!feedback_[i].has_position) return;
  }
  setpoint_R_um_ = measured_R_um_;
}

void MotionController::AdvanceMotion() {
  if (!has_plan_) return;  // hold the setpoint
  if (contact_input_) {
    contact_seen_in_plan_ = true;
    profile_.OnContactDetected();
  }
  for (std::size_t i = 0; i < latched_count_ && !aborting_; ++i) {
    if (IsControlledStop(latched_[i].code)) {
      aborting_ = true;
      abort_cause_ = latched_[i].code;
    }
  }
  if (aborting_ || !safety_.pedal_pressed) {
    profile_.RequestStop(config_.stop_decel_um_per_s2);
  } else if (profile_.stopping_or_stopped() && profile_.current().stopped) {
    profile_.Resume();
  }
  ProfileGenerator::Step step = profile_.Advance();
  setpoint_R_um_ = step.p_R_um;
  if (aborting_ && (step.stopped || step.finished)) {
    DropPlan(abort_cause_);
    return;
  }
  if (!step.finished) return;
  ++segment_index_;
  if (segment_index_ < plan_.segment_count) {
    profile_.Start(plan_.segments[segment_index_]);
    if (!safety_.pedal_pressed) profile_.RequestStop(config_.stop_decel_um_per_s2);
    setpoint_R_um_ = profile_.Advance().p_R_um;
    return;
  }
  has_plan_ = false;
  ++plans_completed_;
  ControllerEvent event;
  event.kind = ControllerEvent::Kind::kPlanCompleted;
  event.plan_id = plan_.plan_id;
  Emit(event);
}

void MotionController::Tick(TimePoint now) {
  ++tick_count_;
  const std::size_t n = config_.joints.size();
  bus_.Read(now, std::span<JointFeedback>(feedback_, n));
  DrainSafety();
  DrainCommands(now);
  Supervise(now);

  bool all_enabled = true;
  for (std::size_t i = 0; i < n; ++i) all_enabled = all_enabled && feedback_[i].enabled;
  const FaultCode first_hard = FirstHardFault();
  const bool hard_fault = first_hard != FaultCode::kNone;
  const bool estop_latched = HasLatched(FaultCode::kEmergencyStop);

  JointPower power = JointPower::kEnabled;
  OperatingState state = OperatingState::kEnabled;
  if (estop_ || io_lost_ || estop_latched || HasLatched(FaultCode::kIoLost)) {
    DropPlan(estop_ || estop_latched ? FaultCode::kEmergencyStop : FaultCode::kIoLost);
    power = JointPower::kDisabled;
    state = OperatingState::kDisabled;
    was_enabled_ = false;
    SetpointFromMeasured();
  } else if (hard_fault) {
    DropPlan(first_hard);
    power = JointPower::kQuickStop;
    state = OperatingState::kFault;
    was_enabled_ = false;
    SetpointFromMeasured();
  } else if (!all_enabled) {
    DropPlan(FaultCode::kDriveFault);
    power = JointPower::kEnabled;  // ask the drives to enable
    state = OperatingState::kDisabled;
    was_enabled_ = false;
    SetpointFromMeasured();
  } else {
    if (!was_enabled_) {
      SetpointFromMeasured();  // enabling never jumps
      was_enabled_ = true;
    }
    AdvanceMotion();
    if (latched_count_ > 0) {  // controlled-stop faults only: the hard ones took the branch above
      state = OperatingState::kFault;
    } else if (has_plan_ && profile_.stopping_or_stopped() && !aborting_) {
      state = OperatingState::kPaused;
    }
  }
  config_.TipToJoints(setpoint_R_um_, q_setpoint_um_);
  bus_.Write(power, std::span<const double>(q_setpoint_um_, n));

  snapshot_.operating_state = state;
  Publish(now, ((tick_count_ - 1) % static_cast<std::uint64_t>(publish_every_ticks_)) == 0);
}

void MotionController::Publish(TimePoint now, bool send) {
  StateSnapshot& s = snapshot_;
  const std::size_t n = config_.joints.size();
  s.joint_count = n;
  bool homed = true;
  for (std::size_t i = 0; i < n; ++i) {
    s.measured_jp_um[i] = feedback_[i].position_um;
    homed = homed && feedback_[i].has_position;
  }
  s.is_homed = homed;  // absolute encoders: a reported position is a homed position (docs/controller.md)
  s.is_busy = has_plan_;
  s.measured_cp_R_um = measured_R_um_;
  s.setpoint_cp_R_um = setpoint_R_um_;
  s.following_error_um = following_error_um_;
  s.active_plan_id = has_plan_ ? plan_.plan_id : 0;
  s.has_active_segment = has_plan_;
  s.active_segment_sequence_number = has_plan_ ? plan_.segments[segment_index_].sequence_number : 0;
  s.active_phase = has_plan_ ? plan_.segments[segment_index_].phase : Phase::kHold;
  s.fault_count = 0;
  // Before the I/O module first answers, IO_LOST is reported but not latched (nothing has stopped yet).
  if (io_lost_ && !HasLatched(FaultCode::kIoLost))
    s.faults[s.fault_count++] = FaultRecord{.code = FaultCode::kIoLost};
  for (std::size_t i = 0; i < latched_count_ && s.fault_count < kMaxFaults; ++i)
    s.faults[s.fault_count++] = latched_[i];
  s.contact_detected = contact_input_ || contact_seen_in_plan_;
  s.time = now;
  s.plans_completed = plans_completed_;
  s.tick_count = tick_count_;
  if (send) (void)channels_.states.TryPush(s);  // a full queue: the communication thread takes the next one
}

}  // namespace ioct::firmware
