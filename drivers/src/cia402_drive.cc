#include "ioct/drivers/cia402_drive.h"

#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <stdexcept>
#include <string>

#include "ioct/drivers/pdo_mapping.h"
#include "ioct/proto/check.h"

namespace ioct::drivers {
namespace {

[[noreturn]] void Invalid(const std::string& what) {
  throw std::invalid_argument("Cia402DriveConfig: " + what);
}

// `cause` (code and SDO abort code kept) with what was being configured in front of its message.
[[gnu::format(printf, 2, 3)]] DriverStatus Refused(const DriverStatus& cause, const char* format, ...) {
  char text[DriverStatus::kMaxMessageLength + 1];
  va_list arguments;
  va_start(arguments, format);
  const int written = std::vsnprintf(text, sizeof text, format, arguments);
  va_end(arguments);
  std::string message = written < 0 ? std::string() : std::string(text);
  message += " could not be set: ";
  message.append(cause.message());
  return DriverStatus(cause.code(), message, cause.abort_code());
}

}  // namespace

void Cia402DriveConfig::Validate() const {
  if (!ValidNodeId(node_id)) Invalid("node_id " + std::to_string(node_id) + " outside 1..127");
  scaling.Validate();
  if (!std::isfinite(min_position_um) || !std::isfinite(max_position_um) ||
      !(min_position_um < max_position_um)) {
    Invalid("joint range [" + std::to_string(min_position_um) + ", " + std::to_string(max_position_um) +
            "] um must be finite with min < max");
  }
  if (heartbeat_producer_time.count() < 1 || heartbeat_producer_time.count() > 10000) {
    Invalid("heartbeat_producer_time " + std::to_string(heartbeat_producer_time.count()) +
            " ms outside 1..10000");
  }
  if (heartbeat_timeout <= heartbeat_producer_time) {
    Invalid("heartbeat_timeout " + std::to_string(heartbeat_timeout.count()) +
            " ms must exceed heartbeat_producer_time " + std::to_string(heartbeat_producer_time.count()) +
            " ms");
  }
  if (tpdo_timeout.count() < 100 || tpdo_timeout.count() > 10'000'000) {
    Invalid("tpdo_timeout " + std::to_string(tpdo_timeout.count()) + " us outside 100..10000000");
  }
  if (!std::isfinite(following_error_window_um) || following_error_window_um <= 0.0) {
    Invalid("following_error_window_um " + std::to_string(following_error_window_um) + " must be > 0");
  }
  if (master_node_id != 0) {
    if (!ValidNodeId(master_node_id) || master_node_id == node_id) {
      Invalid("master_node_id " + std::to_string(master_node_id) + " outside 1..127 or equal to node_id " +
              std::to_string(node_id) + " (0 = no supervision of the master)");
    }
    if (master_heartbeat_timeout.count() < 1 || master_heartbeat_timeout.count() > 65535) {
      Invalid("master_heartbeat_timeout " + std::to_string(master_heartbeat_timeout.count()) +
              " ms outside 1..65535 (0x1016 consumer heartbeat time, UNSIGNED16 ms)");
    }
  }
  if (master_node_id != 0 || rpdo_timeout.count() > 0) {
    const auto option = static_cast<std::int16_t>(abort_connection_option);
    if (option < 0 || option > 3) {
      Invalid("abort_connection_option " + std::to_string(option) + " outside 0..3 (CiA 402 0x6007)");
    }
  }
  if (rpdo_timeout.count() < 0 || rpdo_timeout.count() > 65535) {
    Invalid("rpdo_timeout " + std::to_string(rpdo_timeout.count()) +
            " ms outside 0..65535 (0x1400:05 RPDO event timer, UNSIGNED16 ms; 0 = not configured)");
  }
}

const char* DriveFaultName(DriveFault fault) {
  switch (fault) {
    case DriveFault::kNone:
      return "none";
    case DriveFault::kDriveFault:
      return "drive-fault";
    case DriveFault::kEmcy:
      return "emcy";
    case DriveFault::kHeartbeatLost:
      return "heartbeat-lost";
    case DriveFault::kTpdoLost:
      return "tpdo-lost";
    case DriveFault::kNmtState:
      return "nmt-state";
    case DriveFault::kFollowingError:
      return "following-error";
  }
  return "unknown";
}

Cia402Drive::Cia402Drive(const Cia402DriveConfig& config)
    : config_(config), heartbeat_((config.Validate(), config.heartbeat_timeout)) {
  rpdo_.id = cob::kRpdo1 + config_.node_id;
  rpdo_.dlc = 6;
}

DriverStatus Cia402Drive::Configure(SdoClient& sdo) {
  IOCT_CHECK(sdo.node_id() == config_.node_id, "Cia402Drive::Configure: SDO client of node " +
                                                   std::to_string(sdo.node_id()) + " for drive " +
                                                   std::to_string(config_.node_id));
  std::uint32_t device_type = 0;
  DriverStatus status = sdo.ReadU32({od::kDeviceType, 0}, device_type);
  if (!status.ok()) return status;
  if ((device_type & 0xFFFF) != od::kProfileCia402) {
    return DriverStatus::Format(DriverCode::kDevice,
                                "node %u: device type 0x%08X is not a CiA 402 drive (0x....0192)",
                                config_.node_id, device_type);
  }
  status = sdo.WriteU16({od::kHeartbeatProducerTime, 0},
                        static_cast<std::uint16_t>(config_.heartbeat_producer_time.count()));
  if (!status.ok()) return status;
  status = ConfigureMasterSupervision(sdo);
  if (!status.ok()) return status;
  status = ConfigurePdo(sdo, CspRpdo1(config_.node_id));
  if (!status.ok()) return status;
  if (config_.rpdo_timeout.count() > 0) {
    // The deadline is armed by the drive with the first RPDO1 after this write (CiA 301), i.e. once the
    // cyclic loop runs: the blocking start-up sends none.
    const auto timeout_ms = static_cast<std::uint16_t>(config_.rpdo_timeout.count());
    status = sdo.WriteU16({od::kRpdo1Communication, od::kPdoEventTimerSub}, timeout_ms);
    if (!status.ok())
      return Refused(status, "RPDO1 event timer (RPDO timeout) = %u ms", static_cast<unsigned>(timeout_ms));
  }
  status = ConfigurePdo(sdo, CspTpdo1(config_.node_id));
  if (!status.ok()) return status;
  status = ConfigurePdo(sdo, config_.map_following_error_tpdo
                                 ? FollowingErrorTpdo2(config_.node_id)
                                 : DisabledPdo(PdoDirection::kTransmit, 2, config_.node_id));
  if (!status.ok()) return status;
  status = sdo.WriteU32({od::kFollowingErrorWindow, 0},
                        config_.scaling.RateToCounts(config_.following_error_window_um));
  if (!status.ok()) return status;
  status = sdo.WriteI8({od::kModesOfOperation, 0},
                       static_cast<std::int8_t>(OperationMode::kCyclicSynchronousPosition));
  if (!status.ok()) return status;
  std::int8_t mode = 0;
  status = sdo.ReadI8({od::kModesOfOperationDisplay, 0}, mode);
  if (!status.ok()) return status;
  if (mode != static_cast<std::int8_t>(OperationMode::kCyclicSynchronousPosition)) {
    return DriverStatus::Format(DriverCode::kDevice,
                                "node %u: modes of operation display %d (%s) after selecting 8 (CSP)",
                                config_.node_id, mode, OperationModeName(mode));
  }
  status = sdo.ReadU16({od::kStatusword, 0}, statusword_);
  if (!status.ok()) return status;
  status = sdo.ReadI32({od::kPositionActualValue, 0}, position_actual_counts_);
  if (!status.ok()) return status;
  target_counts_ = position_actual_counts_;
  return DriverStatus::Ok();
}

DriverStatus Cia402Drive::ConfigureMasterSupervision(SdoClient& sdo) {
  if (config_.master_node_id == 0 && config_.rpdo_timeout.count() == 0) return DriverStatus::Ok();
  // The action first: once 0x1016 is set, the drive supervises from the master's next heartbeat on
  // (and the RPDO deadline, written with RPDO1 below, from the first RPDO1 on).
  const auto option = static_cast<std::int16_t>(config_.abort_connection_option);
  DriverStatus status = sdo.WriteI16({od::kAbortConnectionOptionCode, 0}, option);
  if (!status.ok()) {
    return Refused(status, "abort connection option code = %d (%s)", option,
                   AbortConnectionOptionName(option));
  }
  if (config_.master_node_id == 0) return DriverStatus::Ok();
  const std::uint32_t entry = ConsumerHeartbeatEntry(
      config_.master_node_id, static_cast<std::uint16_t>(config_.master_heartbeat_timeout.count()));
  status = sdo.WriteU32({od::kConsumerHeartbeatTime, 1}, entry);
  if (!status.ok()) {
    return Refused(status, "consumer heartbeat time = 0x%08X (master %u, %u ms)", entry,
                   config_.master_node_id, static_cast<unsigned>(config_.master_heartbeat_timeout.count()));
  }
  return DriverStatus::Ok();
}

DriverStatus Cia402Drive::Release(SdoClient& sdo) {
  IOCT_CHECK(sdo.node_id() == config_.node_id, "Cia402Drive::Release: SDO client of node " +
                                                   std::to_string(sdo.node_id()) + " for drive " +
                                                   std::to_string(config_.node_id));
  DriverStatus first;
  if (config_.rpdo_timeout.count() > 0)
    first = sdo.WriteU16({od::kRpdo1Communication, od::kPdoEventTimerSub}, 0);  // before its silence
  if (config_.master_node_id != 0) {
    const DriverStatus status = sdo.WriteU32({od::kConsumerHeartbeatTime, 1}, 0);
    if (first.ok()) first = status;
  }
  return first;
}

bool Cia402Drive::OnFrame(const hal::CanFrame& frame) {
  if (frame.error || frame.extended || frame.remote) return false;
  const std::uint32_t node = config_.node_id;
  if (frame.id == cob::kTpdo1 + node) {
    if (frame.dlc < 6) return true;  // a short TPDO carries nothing we can use; supervision sees its absence
    statusword_ = ReadU16(&frame.data[0]);
    position_actual_counts_ = static_cast<std::int32_t>(ReadU32(&frame.data[2]));
    ++tpdo_count_;
    last_tpdo_ = frame.timestamp;
    const PowerState state = power_state();
    if ((state == PowerState::kFault || state == PowerState::kFaultReactionActive) && !fault_reset_pending_) {
      Latch(DriveFault::kDriveFault);  // while a reset is pending the fault bit is expected to linger
    }
    if ((statusword_ & statusword::kFollowingError) && state == PowerState::kOperationEnabled) {
      Latch(DriveFault::kFollowingError);
    }
    return true;
  }
  if (frame.id == cob::kTpdo2 + node) {
    if (frame.dlc >= 4) following_error_counts_ = static_cast<std::int32_t>(ReadU32(&frame.data[0]));
    return true;
  }
  if (frame.id == cob::kEmcy + node) {
    if (const auto emcy = DecodeEmcy(frame)) {
      last_emcy_ = *emcy;
      if (!emcy->IsReset()) {
        if (fault_emcy_code_ == 0) fault_emcy_code_ = emcy->error_code;
        Latch(DriveFault::kEmcy);
      }
    }
    return true;
  }
  if (frame.id == cob::kHeartbeat + node) {
    if (frame.dlc < 1) return true;
    const auto state = NmtStateFromByte(frame.data[0]);
    if (!state) return true;
    heartbeat_.OnHeartbeat(*state, frame.timestamp);
    if (supervising_) {
      if (heartbeat_.restarted()) {
        Latch(DriveFault::kNmtState);  // a boot-up message: the node rebooted
      } else if (*state == NmtState::kOperational) {
        seen_operational_ = true;
      } else if (seen_operational_) {
        Latch(DriveFault::kNmtState);  // it left operational
      }
      // Not yet seen operational: the heartbeat was sent before the node took the NMT start.
    }
    return true;
  }
  return false;
}

void Cia402Drive::StartSupervision(hal::TimePoint now) {
  supervising_ = true;
  seen_operational_ = false;
  supervision_start_ = now;
  heartbeat_.Arm(now);
  heartbeat_.ClearRestarted();
}

void Cia402Drive::Update(hal::TimePoint now) {
  if (!supervising_) return;
  if (restart_supervision_) {
    // After a fault reset the timeouts run from now: feedback that stopped while faulted is not a new loss.
    restart_supervision_ = false;
    supervision_start_ = now;
    heartbeat_.Arm(now);
  }
  if (heartbeat_.Expired(now)) Latch(DriveFault::kHeartbeatLost);
  if (!seen_operational_ && now - supervision_start_ > config_.heartbeat_timeout)
    Latch(DriveFault::kNmtState);
  const hal::TimePoint reference = last_tpdo_ > supervision_start_ ? last_tpdo_ : supervision_start_;
  if (now - reference > config_.tpdo_timeout) Latch(DriveFault::kTpdoLost);
}

void Cia402Drive::Latch(DriveFault fault) {
  if (fault_ == DriveFault::kNone) fault_ = fault;
}

void Cia402Drive::RequestFaultReset() {
  fault_ = DriveFault::kNone;
  fault_emcy_code_ = 0;
  fault_reset_pending_ = true;
  fault_reset_edge_sent_ = false;
  restart_supervision_ = supervising_;
  heartbeat_.ClearRestarted();
}

DriverStatus Cia402Drive::WriteTarget(double position_um) {
  if (!std::isfinite(position_um) || position_um < config_.min_position_um ||
      position_um > config_.max_position_um) {
    return DriverStatus::Format(DriverCode::kInvalidArgument, "node %u: target %g um outside [%g, %g] um",
                                config_.node_id, position_um, config_.min_position_um,
                                config_.max_position_um);
  }
  std::int32_t counts = 0;
  if (!config_.scaling.ToCounts(position_um, counts)) {
    return DriverStatus::Format(DriverCode::kInvalidArgument,
                                "node %u: target %g um does not fit int32 counts", config_.node_id,
                                position_um);
  }
  if (faulted()) {
    return DriverStatus::Format(DriverCode::kFault, "node %u: fault %s latched", config_.node_id,
                                DriveFaultName(fault_));
  }
  if (!operation_enabled()) {
    return DriverStatus::Format(DriverCode::kState, "node %u: drive is %s, not operation-enabled",
                                config_.node_id, PowerStateName(power_state()));
  }
  target_counts_ = counts;
  target_written_ = true;
  return DriverStatus::Ok();
}

const hal::CanFrame& Cia402Drive::PrepareRpdo() {
  const PowerState state = power_state();
  if (state != PowerState::kFault) fault_reset_pending_ = false;
  const PowerTarget target = faulted() ? PowerTarget::kQuickStop : power_target_;
  // CiA 402 resets on the rising edge of bit 7: one edge per RequestFaultReset, however long the drive
  // stays in Fault (whoever asked for the reset supervises whether it took).
  controlword_ =
      NextControlword(state, target, fault_reset_pending_ && !fault_reset_edge_sent_, controlword_);
  if (controlword_ & controlword::kFaultReset) fault_reset_edge_sent_ = true;
  if (state != PowerState::kOperationEnabled) {
    target_counts_ = position_actual_counts_;
    target_written_ = false;
  }
  WriteU16(&rpdo_.data[0], controlword_);
  WriteU32(&rpdo_.data[2], static_cast<std::uint32_t>(target_counts_));
  return rpdo_;
}

double Cia402Drive::following_error_um() const {
  return static_cast<double>(following_error_counts_) / config_.scaling.counts_per_um;
}

}  // namespace ioct::drivers
