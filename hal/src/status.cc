#include "ioct/hal/status.h"

#include <algorithm>
#include <cstdio>

namespace ioct::hal {

const char* HalCodeName(HalCode code) {
  switch (code) {
    case HalCode::kOk:
      return "ok";
    case HalCode::kTimeout:
      return "timeout";
    case HalCode::kWouldBlock:
      return "would-block";
    case HalCode::kBusOff:
      return "bus-off";
    case HalCode::kIo:
      return "io";
    case HalCode::kMalformed:
      return "malformed";
    case HalCode::kUnsupported:
      return "unsupported";
    case HalCode::kClosed:
      return "closed";
    case HalCode::kRemote:
      return "remote";
  }
  return "unknown";
}

HalStatus::HalStatus(HalCode code, std::string_view message) : code_(code) { message_.Assign(message); }

HalStatus HalStatus::Format(HalCode code, const char* format, ...) {
  HalStatus status;
  status.code_ = code;
  va_list arguments;
  va_start(arguments, format);
  status.message_.VFormat(format, arguments);
  va_end(arguments);
  return status;
}

std::string HalStatus::ToString() const { return StatusText(HalCodeName(code_), message_.view()); }

}  // namespace ioct::hal
