#pragma once
/// @file HalStatus: the result of a HAL operation that can fail at run time (I/O, timeout, bus-off).
/// Holds its message in a fixed buffer, so creating, copying and returning one never allocates: it is
/// safe in the controller's cyclic path (STYLE.md, Errors; DESIGN.md, firmware).

#include <array>
#include <cstdarg>
#include <cstddef>
#include <string>
#include <string_view>

#include "ioct/hal/fixed_message.h"

namespace ioct::hal {

/// Why a HAL operation did not succeed.
enum class HalCode {
  kOk,
  kTimeout,      ///< nothing arrived within the timeout (receive) or the port did not answer (Modbus)
  kWouldBlock,   ///< a non-blocking send found the transmit queue full; the frame was not sent
  kBusOff,       ///< the CAN controller is bus-off: nothing can be sent until it recovers
  kIo,           ///< an operating-system or library error (errno / libmodbus text in the message)
  kMalformed,    ///< bytes from outside that do not decode (e.g. a udp_multicast datagram)
  kUnsupported,  ///< the operation or frame kind is not supported by this implementation
  kClosed,       ///< the port or bus is not open
  kRemote,       ///< the remote device answered with an error (e.g. a Modbus exception)
};

/// Stable text for a HalCode, e.g. "timeout".
const char* HalCodeName(HalCode code);

/// The outcome of a HAL operation: a code and, when not ok, a message saying what was wrong.
/// Trivially copyable; never allocates.
class [[nodiscard]] HalStatus {
 public:
  static constexpr std::size_t kMaxMessageLength = 159;

  HalStatus() = default;
  /// `message` is truncated to kMaxMessageLength characters.
  HalStatus(HalCode code, std::string_view message);
  static HalStatus Ok() { return {}; }
  /// printf-style constructor, e.g. HalStatus::Format(HalCode::kIo, "sendto %s: %s", group, strerror(e)).
  [[gnu::format(printf, 2, 3)]] static HalStatus Format(HalCode code, const char* format, ...);

  bool ok() const { return code_ == HalCode::kOk; }
  HalCode code() const { return code_; }
  /// The message; empty when ok().
  std::string_view message() const { return message_.view(); }
  /// "timeout: no frame within 10 ms" (allocates: not for the cyclic path).
  std::string ToString() const;

 private:
  HalCode code_ = HalCode::kOk;
  FixedMessage<kMaxMessageLength> message_;
};

}  // namespace ioct::hal
