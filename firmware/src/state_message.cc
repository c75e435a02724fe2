#include "ioct/firmware/state_message.h"

#include <chrono>
#include <cstdio>
#include <sstream>

#include "ioct/drivers/emcy.h"
#include "ioct/firmware/plan_acceptance.h"

namespace ioct::firmware {
namespace {

std::string Num(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

// "EMCY 0x8250 (RPDO timeout)": the code as the drive's manual and CiA 301 table 21 print it, and its name.
std::string Emcy(std::uint16_t error_code) {
  char hex[8];
  std::snprintf(hex, sizeof hex, "0x%04X", static_cast<unsigned>(error_code));
  return std::string("EMCY ") + hex + " (" + ioct::drivers::EmcyCodeText(error_code) + ")";
}

// For drive faults other than kDriveFault: the drive's own EMCY, when it sent one, after the message.
std::string WithEmcy(std::string message, std::uint16_t error_code) {
  if (error_code == 0) return message;
  return message + "; the drive reported " + Emcy(error_code);
}

void SetPoint(const Vec3& p, ioct::v1::Point3Um* out) {
  out->set_x_um(p.x());
  out->set_y_um(p.y());
  out->set_z_um(p.z());
}

}  // namespace

ioct::v1::OperatingState ToProtoOperatingState(OperatingState state) {
  switch (state) {
    case OperatingState::kDisabled:
      return ioct::v1::OPERATING_STATE_DISABLED;
    case OperatingState::kEnabled:
      return ioct::v1::OPERATING_STATE_ENABLED;
    case OperatingState::kPaused:
      return ioct::v1::OPERATING_STATE_PAUSED;
    case OperatingState::kFault:
      return ioct::v1::OPERATING_STATE_FAULT;
  }
  return ioct::v1::OPERATING_STATE_UNSPECIFIED;
}

std::string FaultMessage(const FaultRecord& fault) {
  const std::string node = "drive on node " + std::to_string(fault.node_id);
  switch (fault.code) {
    case FaultCode::kHeartbeatLost:
      return "no heartbeat from the host within " + Num(fault.limit) +
             " ms: controlled stop, holding position";
    case FaultCode::kFollowingError:
      if (fault.limit <= 0.0) {  // the drive's own detection (statusword bit 13): no figures of ours
        return WithEmcy(node +
                            ": following error beyond the drive's own window (0x6065): all joints "
                            "quick-stopped",
                        fault.emcy_error_code);
      }
      return WithEmcy(node + ": following error " + Num(fault.value) + " um exceeds the limit of " +
                          Num(fault.limit) + " um: all joints quick-stopped",
                      fault.emcy_error_code);
    case FaultCode::kDriveFault:
      if (fault.emcy_error_code != 0)
        return node + " reported " + Emcy(fault.emcy_error_code) + ": all joints quick-stopped";
      return node + " reported a fault or left operation (no EMCY): all joints quick-stopped";
    case FaultCode::kDriveSilent:
      return WithEmcy(node + " stopped sending its heartbeat: all joints quick-stopped",
                      fault.emcy_error_code);
    case FaultCode::kTpdoLost:
      return WithEmcy(node + ": position feedback (TPDO1) lost: all joints quick-stopped",
                      fault.emcy_error_code);
    case FaultCode::kBusOff:
      return "CAN controller is bus-off: all joints stopped";
    case FaultCode::kEmergencyStop:
      return "E-stop pressed: drives disabled until it is released and the operator resets the fault";
    case FaultCode::kIoLost:
      if (fault.limit > 0.0) {
        return "last safety I/O sample " + Num(fault.value) + " ms old, limit " + Num(fault.limit) +
               " ms (I/O thread or module stalled): drives disabled";
      }
      return "safety I/O module not answering or stale: drives disabled";
    case FaultCode::kSessionEnded:
      return "the host's session ended during a plan: controlled stop, holding position";
    case FaultCode::kFaultResetFailed:
      return node + " still not operation enabled " + Num(fault.value) + " ms after the fault reset (limit " +
             Num(fault.limit) + " ms): all joints quick-stopped";
    case FaultCode::kNone:
      break;
  }
  return "no fault";
}

void ToControllerState(const StateSnapshot& s, const ControllerConfig& config,
                       ioct::v1::ControllerState* out) {
  out->Clear();
  out->set_operating_state(ToProtoOperatingState(s.operating_state));
  out->set_is_homed(s.is_homed);
  out->set_is_busy(s.is_busy);
  for (std::size_t i = 0; i < s.joint_count && i < config.joints.size(); ++i)
    out->add_measured_jp_um(s.measured_jp_um[i]);
  SetPoint(s.measured_cp_R_um, out->mutable_measured_cp_r_um());
  SetPoint(s.setpoint_cp_R_um, out->mutable_setpoint_cp_r_um());
  out->set_following_error_um(s.following_error_um);
  out->set_active_plan_id(s.active_plan_id);
  out->set_active_segment_sequence_number(s.active_segment_sequence_number);
  out->set_active_phase(s.has_active_segment ? ToProtoPhase(s.active_phase) : ioct::v1::PHASE_UNSPECIFIED);
  for (std::size_t i = 0; i < s.fault_count; ++i) {
    ioct::v1::Fault* fault = out->add_faults();
    fault->set_code(FaultCodeName(s.faults[i].code));
    fault->set_message(FaultMessage(s.faults[i]));
    fault->set_node_id(s.faults[i].node_id);
    fault->set_emcy_error_code(s.faults[i].emcy_error_code);
  }
  out->set_contact_detected(s.contact_detected);
  out->set_controller_time_ns(
      std::chrono::duration_cast<std::chrono::nanoseconds>(s.time.time_since_epoch()).count());
  out->set_plans_completed(s.plans_completed);
}

ioct::v1::Reject ToReject(const ControllerEvent& event) {
  ioct::v1::Reject reject;
  reject.set_plan_id(event.plan_id);
  const std::string id = "plan " + std::to_string(event.plan_id) + ": ";
  switch (event.reason) {
    case ControllerEvent::Reason::kBusy:
      reject.set_code(ioct::v1::REJECT_CODE_BUSY);
      reject.set_message(id + "another plan is executing; send Abort first or wait for it to finish");
      break;
    case ControllerEvent::Reason::kNotEnabled:
      reject.set_code(ioct::v1::REJECT_CODE_FAULT);
      reject.set_message(
          id + "the controller is not ENABLED (disabled, E-stop or a latched fault; see the state)");
      break;
    case ControllerEvent::Reason::kStartMismatch:
      reject.set_code(ioct::v1::REJECT_CODE_OUT_OF_LIMITS);
      reject.set_message(id + "the first segment starts " + Num(event.value) +
                         " um from the current setpoint; accepted at most plan_start_tolerance_um = " +
                         Num(event.limit) + " um");
      break;
    case ControllerEvent::Reason::kEmergencyStopActive:
    case ControllerEvent::Reason::kIoLost:  // reset refusals: FaultResetAnswer
    case ControllerEvent::Reason::kNone:
      reject.set_code(ioct::v1::REJECT_CODE_UNSPECIFIED);
      reject.set_message(id + "rejected");
      break;
  }
  return reject;
}

ioct::v1::ControllerToHost FaultResetAnswer(const ControllerEvent& event) {
  ioct::v1::ControllerToHost out;
  if (event.kind == ControllerEvent::Kind::kFaultResetDone) {
    ioct::v1::Ack* ack = out.mutable_ack();
    ack->set_command(ioct::v1::ACKED_COMMAND_FAULT_RESET);
    ack->set_fault_reset_challenge(event.fault_reset_challenge);
    ack->set_message("fault reset: latched faults cleared, drives reset and enabling; no plan restarted");
    return out;
  }
  ioct::v1::Reject* reject = out.mutable_reject();
  reject->set_code(ioct::v1::REJECT_CODE_FAULT);
  reject->set_fault_reset_challenge(event.fault_reset_challenge);
  reject->set_message(event.reason == ControllerEvent::Reason::kEmergencyStopActive
                          ? "fault reset refused: the E-stop is still pressed; release it first"
                          : "fault reset refused: the safety I/O module still does not answer or its "
                            "samples are stale");
  return out;
}

std::string DescribeEvent(const ControllerEvent& event) {
  const std::string id = "plan " + std::to_string(event.plan_id);
  switch (event.kind) {
    case ControllerEvent::Kind::kPlanRejected:
      return ToReject(event).message();
    case ControllerEvent::Kind::kPlanStarted:
      return id + " started";
    case ControllerEvent::Kind::kPlanCompleted:
      return id + " completed";
    case ControllerEvent::Kind::kPlanAborted:
      return id + " aborted" +
             (event.fault.code == FaultCode::kNone ? std::string(" by the host")
                                                   : std::string(" by ") + FaultCodeName(event.fault.code));
    case ControllerEvent::Kind::kFaultRaised:
      return std::string("fault ") + FaultCodeName(event.fault.code) + ": " + FaultMessage(event.fault);
    case ControllerEvent::Kind::kFaultUpdated:
      return std::string("fault ") + FaultCodeName(event.fault.code) +
             " (its EMCY arrived after it): " + FaultMessage(event.fault);
    case ControllerEvent::Kind::kFaultResetDone:
      return FaultResetAnswer(event).ack().message();
    case ControllerEvent::Kind::kFaultResetRefused:
      return FaultResetAnswer(event).reject().message();
  }
  return "event";
}

}  // namespace ioct::firmware
