#include "ioct/drivers/driver_status.h"

#include <algorithm>
#include <cstdarg>
#include <cstdio>

#include "ioct/drivers/sdo_abort.h"

namespace ioct::drivers {

const char* DriverCodeName(DriverCode code) {
  switch (code) {
    case DriverCode::kOk:
      return "ok";
    case DriverCode::kTimeout:
      return "timeout";
    case DriverCode::kSdoAbort:
      return "sdo-abort";
    case DriverCode::kProtocol:
      return "protocol";
    case DriverCode::kBus:
      return "bus";
    case DriverCode::kState:
      return "state";
    case DriverCode::kFault:
      return "fault";
    case DriverCode::kInvalidArgument:
      return "invalid-argument";
    case DriverCode::kDevice:
      return "device";
  }
  return "unknown";
}

DriverStatus::DriverStatus(DriverCode code, std::string_view message, std::uint32_t abort_code)
    : code_(code), abort_code_(abort_code) {
  message_.Assign(message);
}

DriverStatus DriverStatus::Format(DriverCode code, const char* format, ...) {
  DriverStatus status;
  status.code_ = code;
  va_list arguments;
  va_start(arguments, format);
  status.message_.VFormat(format, arguments);
  va_end(arguments);
  return status;
}

DriverStatus DriverStatus::SdoAbort(std::uint8_t node_id, const char* transfer, std::uint16_t index,
                                    std::uint8_t subindex, std::uint32_t abort_code) {
  DriverStatus status = Format(DriverCode::kSdoAbort, "node %u SDO %s 0x%04X:%02X aborted: 0x%08X %s",
                               node_id, transfer, index, subindex, abort_code, SdoAbortText(abort_code));
  status.abort_code_ = abort_code;
  return status;
}

DriverStatus DriverStatus::FromHal(const hal::HalStatus& status, const char* context) {
  const DriverCode code = status.code() == hal::HalCode::kTimeout ? DriverCode::kTimeout : DriverCode::kBus;
  return Format(code, "%s: %s: %.*s", context, hal::HalCodeName(status.code()),
                static_cast<int>(status.message().size()), status.message().data());
}

std::string DriverStatus::ToString() const { return hal::StatusText(DriverCodeName(code_), message_.view()); }

}  // namespace ioct::drivers
