// SimulatedDrive at run time: NMT, SYNC, PDOs, the CiA 402 power state machine and motion.
// (The object dictionary it serves is built in simulated_drive.cc.)
#include <cmath>

#include "ioct/drivers/emcy.h"
#include "simulated_drive.h"

namespace ioct::tools {

using drivers::DeviceCommand;
using drivers::NmtState;
using drivers::PowerState;
namespace od = drivers::od;
namespace cw = drivers::controlword;

namespace {
constexpr std::uint32_t kPdoInvalid = 0x80000000u;
constexpr auto kFaultReactionTime = std::chrono::milliseconds(10);
constexpr auto kQuickStopTime = std::chrono::milliseconds(50);
constexpr auto kSettleTime = std::chrono::milliseconds(20);
}  // namespace

std::uint8_t SimulatedDrive::ErrorRegister() const {
  std::uint8_t value = 0;
  if (error_code_ != 0 || communication_error()) value |= drivers::error_register::kGeneric;
  if (communication_error()) value |= drivers::error_register::kCommunication;
  return value;
}

void SimulatedDrive::SendEmcy(std::uint16_t error_code) {
  drivers::EmcyMessage message;
  message.node_id = options_.node_id;
  message.error_code = error_code;
  message.error_register =
      ErrorRegister() | (error_code != 0 ? drivers::error_register::kGeneric : std::uint8_t{0});
  emit_(drivers::MakeEmcyFrame(message));
}

void SimulatedDrive::BeginQuickStop() {
  power_state_ = PowerState::kQuickStopActive;  // transition 11
  quick_stop_end_ = now_ + kQuickStopTime;
  profile_.Halt();
  csp_setpoint_counts_ = stage_.position_counts();
}

void SimulatedDrive::OnMasterHeartbeat(std::uint8_t producer, hal::TimePoint now) {
  const std::uint32_t entry = dictionary_.GetU32(od::kConsumerHeartbeatTime, 1);
  if (drivers::ConsumerHeartbeatNode(entry) != producer || drivers::ConsumerHeartbeatTimeMs(entry) == 0)
    return;
  master_heartbeat_seen_ = true;  // the first heartbeat starts the monitoring (CiA 301)
  master_heartbeat_last_ = std::max(master_heartbeat_last_, now);
  ClearCommunicationError(heartbeat_error_);
}

void SimulatedDrive::ClearCommunicationError(bool& error) {
  if (!error) return;
  error = false;
  SendEmcy(drivers::emcy_code::kNoError);  // error reset; the register shows what remains
  UpdateObjects();
}

void SimulatedDrive::SuperviseMaster(hal::TimePoint now) {
  if (!master_heartbeat_seen_) return;
  const std::uint32_t entry = dictionary_.GetU32(od::kConsumerHeartbeatTime, 1);
  const std::uint8_t producer = drivers::ConsumerHeartbeatNode(entry);
  const std::uint16_t time_ms = drivers::ConsumerHeartbeatTimeMs(entry);
  if (!drivers::ValidNodeId(producer) || time_ms == 0) return;  // entry not used
  if (now - master_heartbeat_last_ <= std::chrono::milliseconds(time_ms)) return;
  // Heartbeat event: report it, act on it, and wait for the master's next heartbeat.
  master_heartbeat_seen_ = false;
  ++heartbeat_events_;
  heartbeat_error_ = true;
  LoseConnection(drivers::emcy_code::kLifeGuardHeartbeat);
}

void SimulatedDrive::SuperviseRpdos(hal::TimePoint now) {
  for (std::size_t n = 0; n < rpdo_deadline_armed_.size(); ++n) {
    if (!rpdo_deadline_armed_[n]) continue;
    const auto comm = static_cast<std::uint16_t>(od::kRpdo1Communication + n);
    const std::uint32_t time_ms = dictionary_.GetU32(comm, od::kPdoEventTimerSub);
    if (nmt_state_ != NmtState::kOperational || (dictionary_.GetU32(comm, 1) & kPdoInvalid) != 0 ||
        time_ms == 0) {
      rpdo_deadline_armed_[n] = false;  // no PDOs outside operational, or the PDO / deadline is gone
      continue;
    }
    if (now - last_rpdo_[n] <= std::chrono::milliseconds(time_ms)) continue;
    // RPDO timeout: report it, act on it, and wait for the next reception of that RPDO.
    rpdo_deadline_armed_[n] = false;
    ++rpdo_timeouts_;
    rpdo_error_ = true;
    LoseConnection(drivers::emcy_code::kRpdoTimeout);
  }
}

void SimulatedDrive::LoseConnection(std::uint16_t emcy_code) {
  const auto option = static_cast<drivers::AbortConnectionOption>(
      static_cast<std::int16_t>(dictionary_.GetU32(od::kAbortConnectionOptionCode, 0)));
  if (power_state_ == PowerState::kOperationEnabled &&
      option == drivers::AbortConnectionOption::kFaultSignal) {
    EnterFault(emcy_code);  // sends the EMCY
    return;
  }
  SendEmcy(emcy_code);
  if (power_state_ == PowerState::kOperationEnabled) {
    if (option == drivers::AbortConnectionOption::kDisableVoltage) {
      power_state_ = PowerState::kSwitchOnDisabled;  // transition 9
    } else if (option == drivers::AbortConnectionOption::kQuickStop) {
      BeginQuickStop();
    }
  }
  UpdateObjects();
}

void SimulatedDrive::InjectFault(std::uint16_t error_code) {
  EnterFault(error_code == 0 ? 0x1000 : error_code);
}

void SimulatedDrive::EnterFault(std::uint16_t error_code) {
  if (power_state_ == PowerState::kFault || power_state_ == PowerState::kFaultReactionActive) return;
  error_code_ = error_code;
  power_state_ = PowerState::kFaultReactionActive;
  fault_reaction_end_ = now_ + kFaultReactionTime;
  profile_.Halt();
  SendEmcy(error_code);
  UpdateObjects();
}

void SimulatedDrive::ApplyControlword(std::uint16_t controlword) {
  const bool reset_edge = (controlword & cw::kFaultReset) && !(last_controlword_ & cw::kFaultReset);
  const bool new_set_point_edge = (controlword & cw::kNewSetPoint) && !(last_controlword_ & cw::kNewSetPoint);
  last_controlword_ = controlword;
  if (power_state_ == PowerState::kFault) {
    if (reset_edge) {
      error_code_ = 0;
      following_error_ = false;
      power_state_ = PowerState::kSwitchOnDisabled;  // transition 15
      SendEmcy(0);                                   // error reset
    }
    UpdateObjects();
    return;
  }
  if (power_state_ == PowerState::kFaultReactionActive || power_state_ == PowerState::kNotReadyToSwitchOn)
    return;
  const DeviceCommand command =
      drivers::DecodeDeviceCommand(controlword & static_cast<std::uint16_t>(~cw::kFaultReset));
  const PowerState before = power_state_;
  switch (power_state_) {
    case PowerState::kSwitchOnDisabled:
      if (command == DeviceCommand::kShutdown) power_state_ = PowerState::kReadyToSwitchOn;  // 2
      break;
    case PowerState::kReadyToSwitchOn:
      if (command == DeviceCommand::kSwitchOn) power_state_ = PowerState::kSwitchedOn;               // 3
      if (command == DeviceCommand::kEnableOperation) power_state_ = PowerState::kOperationEnabled;  // 3 + 4
      if (command == DeviceCommand::kDisableVoltage || command == DeviceCommand::kQuickStop) {
        power_state_ = PowerState::kSwitchOnDisabled;  // 7
      }
      break;
    case PowerState::kSwitchedOn:
      if (command == DeviceCommand::kEnableOperation) power_state_ = PowerState::kOperationEnabled;  // 4
      if (command == DeviceCommand::kShutdown) power_state_ = PowerState::kReadyToSwitchOn;          // 6
      if (command == DeviceCommand::kDisableVoltage || command == DeviceCommand::kQuickStop) {
        power_state_ = PowerState::kSwitchOnDisabled;  // 10
      }
      break;
    case PowerState::kOperationEnabled:
      if (command == DeviceCommand::kSwitchOn) power_state_ = PowerState::kSwitchedOn;              // 5
      if (command == DeviceCommand::kShutdown) power_state_ = PowerState::kReadyToSwitchOn;         // 8
      if (command == DeviceCommand::kDisableVoltage) power_state_ = PowerState::kSwitchOnDisabled;  // 9
      if (command == DeviceCommand::kQuickStop) BeginQuickStop();                                   // 11
      break;
    case PowerState::kQuickStopActive:
      if (command == DeviceCommand::kDisableVoltage) power_state_ = PowerState::kSwitchOnDisabled;  // 12
      break;
    default:
      break;
  }
  if (power_state_ == PowerState::kOperationEnabled && before != PowerState::kOperationEnabled) {
    // Enabling holds the current position: no jump.
    csp_setpoint_counts_ = stage_.position_counts();
    profile_.Place(stage_.position_counts());
    dictionary_.Set(od::kTargetPosition, 0, static_cast<std::uint32_t>(position_actual_counts()));
  }
  if (power_state_ == PowerState::kOperationEnabled && mode_display_ == 1) {
    if (new_set_point_edge && !set_point_acknowledge_) {
      double target = static_cast<double>(dictionary_.GetI32(od::kTargetPosition, 0));
      if (controlword & cw::kRelative) target += profile_.setpoint_counts();
      profile_.Start(stage_.position_counts(), target, dictionary_.GetU32(od::kProfileVelocity, 0),
                     dictionary_.GetU32(od::kProfileAcceleration, 0),
                     dictionary_.GetU32(od::kProfileDeceleration, 0));
      set_point_acknowledge_ = true;
    }
    if (!(controlword & cw::kNewSetPoint)) set_point_acknowledge_ = false;
    if (controlword & cw::kHalt) profile_.Halt();
  } else {
    set_point_acknowledge_ = false;
  }
  UpdateObjects();
}

void SimulatedDrive::OnFrame(const hal::CanFrame& frame, hal::TimePoint now) {
  if (!booted_ || frame.error || frame.extended) return;
  // Only the time stamps move here; the stage is integrated by Step from its last step, so a frame
  // that arrives just before a step does not take the step's time away from the motion.
  now_ = std::max(now_, now);
  const std::uint8_t node = options_.node_id;
  if (frame.id == drivers::cob::kNmt && frame.dlc >= 2) {
    if (frame.data[1] != 0 && frame.data[1] != node) return;
    switch (static_cast<drivers::NmtCommand>(frame.data[0])) {
      case drivers::NmtCommand::kStart:
        nmt_state_ = NmtState::kOperational;
        break;
      case drivers::NmtCommand::kStop:
        nmt_state_ = NmtState::kStopped;
        break;
      case drivers::NmtCommand::kEnterPreOperational:
        nmt_state_ = NmtState::kPreOperational;
        break;
      case drivers::NmtCommand::kResetNode:
        // Application reset: the object dictionary returns to its defaults; the stage stays where it is.
        error_code_ = 0;
        following_error_ = false;
        mode_display_ = 0;
        last_controlword_ = 0;
        BuildDictionary();
        Boot(now);
        break;
      case drivers::NmtCommand::kResetCommunication: {
        // Communication objects (0x1000..0x1FFF, 0x1016 included) return to their defaults; the
        // application's (0x6007, controlword, mode) stay.
        const std::uint16_t controlword = static_cast<std::uint16_t>(dictionary_.GetU32(od::kControlword, 0));
        const std::uint32_t abort_option = dictionary_.GetU32(od::kAbortConnectionOptionCode, 0);
        const std::int8_t mode = mode_display_;
        BuildDictionary();
        dictionary_.Set(od::kAbortConnectionOptionCode, 0, abort_option);
        dictionary_.Set(od::kControlword, 0, controlword);
        dictionary_.Set(od::kModesOfOperation, 0, static_cast<std::uint8_t>(mode));
        const PowerState state = power_state_;
        Boot(now);
        power_state_ = state;
        UpdateObjects();
        break;
      }
    }
    return;
  }
  if (frame.id > drivers::cob::kHeartbeat && frame.id <= drivers::cob::kHeartbeat + drivers::kMaxNodeId &&
      frame.dlc >= 1 && !frame.remote) {
    // Error control runs in every NMT state, stopped included.
    OnMasterHeartbeat(static_cast<std::uint8_t>(frame.id - drivers::cob::kHeartbeat), now);
    return;
  }
  if (nmt_state_ == NmtState::kStopped) return;  // only NMT and error control when stopped
  if (frame.id == drivers::cob::kSdoRx + node) {
    UpdateObjects();
    if (const auto response = sdo_.OnRequest(frame)) emit_(*response);
    return;
  }
  if (nmt_state_ != NmtState::kOperational) return;
  if (frame.id == drivers::cob::kSync) {
    OnSync();
    return;
  }
  for (int n = 0; n < 2; ++n) {
    const std::uint32_t cob_id = dictionary_.GetU32(static_cast<std::uint16_t>(0x1400 + n), 1);
    if ((cob_id & kPdoInvalid) == 0 && frame.id == cob_id) {
      if (dictionary_.GetU32(static_cast<std::uint16_t>(0x1400 + n), od::kPdoEventTimerSub) != 0) {
        rpdo_deadline_armed_[n] = true;  // the first reception after the write starts the deadline
        last_rpdo_[n] = std::max(last_rpdo_[n], now);
        ClearCommunicationError(rpdo_error_);
      }
      const std::uint32_t type = dictionary_.GetU32(static_cast<std::uint16_t>(0x1400 + n), 2);
      if (type <= 240) {
        pending_rpdo_[n] = frame;  // synchronous: applied at the next SYNC
        rpdo_pending_[n] = true;
      } else {
        ApplyRpdo(n, frame);
      }
      return;
    }
  }
}

void SimulatedDrive::ApplyRpdo(int n, const hal::CanFrame& frame) {
  const auto mapping = static_cast<std::uint16_t>(0x1600 + n);
  const std::uint32_t count = dictionary_.GetU32(mapping, 0);
  std::size_t offset = 0;
  for (std::uint8_t sub = 1; sub <= count; ++sub) offset += (dictionary_.GetU32(mapping, sub) & 0xFF) / 8;
  if (frame.dlc < offset) {
    SendEmcy(drivers::emcy_code::kPdoLength);
    return;
  }
  offset = 0;
  for (std::uint8_t sub = 1; sub <= count; ++sub) {
    const std::uint32_t entry = dictionary_.GetU32(mapping, sub);
    const std::size_t bytes = (entry & 0xFF) / 8;
    (void)dictionary_.Write(static_cast<std::uint16_t>(entry >> 16), static_cast<std::uint8_t>(entry >> 8),
                            std::span<const std::uint8_t>(frame.data.data() + offset, bytes));
    offset += bytes;
  }
}

void SimulatedDrive::OnSync() {
  for (int n = 0; n < 2; ++n) {
    if (rpdo_pending_[n]) {
      rpdo_pending_[n] = false;
      ApplyRpdo(n, pending_rpdo_[n]);
    }
  }
  if (power_state_ == PowerState::kOperationEnabled && mode_display_ == 8) {
    csp_setpoint_counts_ = static_cast<double>(dictionary_.GetI32(od::kTargetPosition, 0));
  }
  UpdateObjects();
  for (int n = 0; n < 2; ++n) {
    const auto comm = static_cast<std::uint16_t>(0x1800 + n);
    const std::uint32_t type = dictionary_.GetU32(comm, 2);
    if ((dictionary_.GetU32(comm, 1) & kPdoInvalid) != 0 || type == 0 || type > 240) continue;
    if (++tpdo_sync_count_[n] >= static_cast<int>(type)) {
      tpdo_sync_count_[n] = 0;
      SendTpdo(n);
    }
  }
}

void SimulatedDrive::SendTpdo(int n) {
  const auto comm = static_cast<std::uint16_t>(0x1800 + n);
  const auto mapping = static_cast<std::uint16_t>(0x1A00 + n);
  hal::CanFrame frame;
  frame.id = dictionary_.GetU32(comm, 1) & 0x7FF;
  const std::uint32_t count = dictionary_.GetU32(mapping, 0);
  std::size_t offset = 0;
  for (std::uint8_t sub = 1; sub <= count; ++sub) {
    const std::uint32_t entry = dictionary_.GetU32(mapping, sub);
    std::vector<std::uint8_t> value;
    if (dictionary_.Read(static_cast<std::uint16_t>(entry >> 16), static_cast<std::uint8_t>(entry >> 8),
                         value) != 0) {
      continue;
    }
    for (std::uint8_t byte : value) {
      if (offset < 8) frame.data[offset++] = byte;
    }
  }
  frame.dlc = static_cast<std::uint8_t>(offset);
  emit_(frame);
}

void SimulatedDrive::Step(hal::TimePoint now) {
  if (!booted_) return;
  const double dt_s = std::chrono::duration<double>(now - last_step_).count();
  last_step_ = now;
  now_ = std::max(now_, now);
  SuperviseMaster(now);  // before the motion: a stop takes effect in this step
  SuperviseRpdos(now);
  if (dt_s > 0.0) {
    double setpoint = stage_.position_counts();  // unpowered / stopped: the stage holds where it is
    if (power_state_ == PowerState::kOperationEnabled) {
      setpoint = mode_display_ == 1   ? profile_.Step(dt_s)
                 : mode_display_ == 8 ? csp_setpoint_counts_
                                      : setpoint;
    } else if (power_state_ == PowerState::kQuickStopActive ||
               power_state_ == PowerState::kFaultReactionActive) {
      setpoint = mode_display_ == 1 ? profile_.Step(dt_s) : csp_setpoint_counts_;
    }
    const double before = stage_.position_counts();
    stage_.Step(setpoint, dt_s);
    moved_since_draw_counts_ += std::abs(stage_.position_counts() - before);
    // A new settling error each time the stage comes to rest after a move of more than 1 um.
    const bool resting = std::abs(stage_.velocity_counts_per_s()) < 1.0;
    if (!resting) {
      at_rest_ = false;
    } else if (!at_rest_) {
      at_rest_ = true;
      at_rest_since_ = now;
    } else if (now - at_rest_since_ > kSettleTime && moved_since_draw_counts_ > options_.counts_per_um) {
      DrawPositionError();
    }
    // Following error supervision (0x6065 window, 0x6066 time).
    if (power_state_ == PowerState::kOperationEnabled) {
      const std::uint32_t window = dictionary_.GetU32(od::kFollowingErrorWindow, 0);
      const double error = std::abs(setpoint - stage_.position_counts());
      if (window != 0xFFFFFFFFu && error > window) {
        if (!following_error_timing_) {
          following_error_timing_ = true;
          following_error_since_ = now;
        }
        const auto allowed = std::chrono::milliseconds(dictionary_.GetU32(od::kFollowingErrorTimeout, 0));
        if (now - following_error_since_ >= allowed) {
          following_error_ = true;
          EnterFault(drivers::emcy_code::kFollowingError);
        }
      } else {
        following_error_timing_ = false;
      }
    }
  }
  if (power_state_ == PowerState::kFaultReactionActive && now >= fault_reaction_end_) {
    power_state_ = PowerState::kFault;  // transition 14
  }
  if (power_state_ == PowerState::kQuickStopActive && now >= quick_stop_end_ &&
      dictionary_.GetU32(od::kQuickStopOptionCode, 0) <= 4) {
    power_state_ = PowerState::kSwitchOnDisabled;  // option codes 1..4: to switch on disabled after stopping
  }
  UpdateObjects();
  const std::uint32_t heartbeat_ms = dictionary_.GetU32(od::kHeartbeatProducerTime, 0);
  if (heartbeat_ms > 0 && now >= next_heartbeat_) {
    emit_(drivers::MakeHeartbeatFrame(options_.node_id, nmt_state_));
    next_heartbeat_ = now + std::chrono::milliseconds(heartbeat_ms);
  }
  if (nmt_state_ == NmtState::kOperational) {
    // Event-driven TPDOs (254/255): on a statusword change, at most every 10 ms.
    for (int n = 0; n < 2; ++n) {
      const auto comm = static_cast<std::uint16_t>(0x1800 + n);
      if ((dictionary_.GetU32(comm, 1) & kPdoInvalid) != 0 || dictionary_.GetU32(comm, 2) < 254) continue;
      const std::uint16_t word = statusword();
      if (word != last_event_statusword_[n] && now - last_event_tpdo_[n] >= std::chrono::milliseconds(10)) {
        last_event_statusword_[n] = word;
        last_event_tpdo_[n] = now;
        SendTpdo(n);
      }
    }
  }
}

}  // namespace ioct::tools
