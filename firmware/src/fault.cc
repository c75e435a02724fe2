#include "ioct/firmware/fault.h"

namespace ioct::firmware {

const char* FaultCodeName(FaultCode code) {
  switch (code) {
    case FaultCode::kNone:
      return "NONE";
    case FaultCode::kHeartbeatLost:
      return "HEARTBEAT_LOST";
    case FaultCode::kFollowingError:
      return "FOLLOWING_ERROR";
    case FaultCode::kDriveFault:
      return "DRIVE_FAULT";
    case FaultCode::kDriveSilent:
      return "DRIVE_SILENT";
    case FaultCode::kTpdoLost:
      return "TPDO_LOST";
    case FaultCode::kBusOff:
      return "BUS_OFF";
    case FaultCode::kEmergencyStop:
      return "E_STOP";
    case FaultCode::kIoLost:
      return "IO_LOST";
    case FaultCode::kSessionEnded:
      return "SESSION_ENDED";
    case FaultCode::kFaultResetFailed:
      return "FAULT_RESET_FAILED";
  }
  return "UNKNOWN";
}

}  // namespace ioct::firmware
