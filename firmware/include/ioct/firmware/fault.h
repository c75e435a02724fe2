#pragma once
/// @file The controller's fault vocabulary: what stopped the robot, reported to the host in
/// ControllerState.faults with a stable code (docs/controller.md, "Fault reactions").

#include <cstddef>
#include <cstdint>

namespace ioct::firmware {

/// Why the controller stopped or refuses to move.
enum class FaultCode : std::uint8_t {
  kNone,
  kHeartbeatLost,     ///< the host's heartbeats stopped: controlled stop, then hold
  kFollowingError,    ///< |setpoint - measured| of a joint above the configured limit: quick stop
  kDriveFault,        ///< a drive reported a fault (statusword fault bit, EMCY) or left operational
  kDriveSilent,       ///< a drive's CANopen heartbeat stopped
  kTpdoLost,          ///< a drive's TPDO1 did not arrive within the configured cycles
  kBusOff,            ///< the CAN controller went bus-off
  kEmergencyStop,     ///< the E-stop chain opened: drives disabled at once, latched (ISO 13850)
  kIoLost,            ///< the safety I/O module stopped answering or went stale: treated as an E-stop
  kSessionEnded,      ///< the host's session ended while a plan ran: controlled stop, then hold
  kFaultResetFailed,  ///< a drive was not operation enabled within fault_reset_timeout of a reset
};

/// "HEARTBEAT_LOST", "FOLLOWING_ERROR", "DRIVE_FAULT", "DRIVE_SILENT", "TPDO_LOST", "BUS_OFF",
/// "E_STOP", "IO_LOST", "SESSION_ENDED", "FAULT_RESET_FAILED" (the stable codes of ioct.v1.Fault.code),
/// "NONE".
const char* FaultCodeName(FaultCode code);

/// One active fault with the numbers the operator message needs. Plain value, no heap.
struct FaultRecord {
  FaultCode code = FaultCode::kNone;
  std::uint8_t node_id = 0;  ///< CANopen node, 0 when not drive related
  double value = 0.0;        ///< e.g. the following error in um
  double limit = 0.0;        ///< e.g. the configured limit in um
  /// The drive's own reason for a drive-related fault: the error code of its EMCY (CiA 301 7.2.7, table
  /// 21; CiA 402), e.g. 0x8250 RPDO timeout, 0x8130 heartbeat error; 0 when it sent none.
  std::uint16_t emcy_error_code = 0;
};

/// Most faults reported at once.
inline constexpr std::size_t kMaxFaults = 8;

}  // namespace ioct::firmware
