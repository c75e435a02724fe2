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

HalStatus::HalStatus(HalCode code, std::string_view message) : code_(code) {
  length_ = std::min(message.size(), kMaxMessageLength);
  std::copy_n(message.data(), length_, message_.data());
  message_[length_] = '\0';
}

HalStatus HalStatus::Format(HalCode code, const char* format, ...) {
  HalStatus status;
  status.code_ = code;
  va_list arguments;
  va_start(arguments, format);
  const int written = std::vsnprintf(status.message_.data(), status.message_.size(), format, arguments);
  va_end(arguments);
  status.length_ = written < 0 ? 0 : std::min(static_cast<std::size_t>(written), kMaxMessageLength);
  return status;
}

std::string HalStatus::ToString() const {
  std::string text = HalCodeName(code_);
  if (length_ > 0) {
    text += ": ";
    text.append(message_.data(), length_);
  }
  return text;
}

}  // namespace ioct::hal
