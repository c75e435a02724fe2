#pragma once
/// @file DriverStatus: the result of a device-protocol operation that can fail at run time (an SDO
/// abort, a timeout, a drive in the wrong state). Fixed-size message buffer: never allocates, so it may
/// be returned from the controller's cyclic path.

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "ioct/hal/fixed_message.h"
#include "ioct/hal/status.h"

namespace ioct::drivers {

enum class DriverCode {
  kOk,
  kTimeout,          ///< the device did not answer in time (SDO response, state change, target reached)
  kSdoAbort,         ///< the server aborted the SDO transfer: abort_code() holds the CiA 301 code
  kProtocol,         ///< an answer that violates the protocol (wrong command specifier, toggle, size)
  kBus,              ///< the bus refused the frame or is bus-off (HAL message in the text)
  kState,            ///< not allowed in the device's current state (e.g. target while not enabled)
  kFault,            ///< the device is in fault (statusword fault bit, EMCY, silent)
  kInvalidArgument,  ///< a value outside its accepted range (non-finite, out of the joint's limits)
  kDevice,           ///< a Modbus device answered with an exception or bad data
};

/// Stable text for a DriverCode, e.g. "sdo-abort".
const char* DriverCodeName(DriverCode code);

class [[nodiscard]] DriverStatus {
 public:
  static constexpr std::size_t kMaxMessageLength = 191;

  DriverStatus() = default;
  DriverStatus(DriverCode code, std::string_view message, std::uint32_t abort_code = 0);
  static DriverStatus Ok() { return {}; }
  [[gnu::format(printf, 2, 3)]] static DriverStatus Format(DriverCode code, const char* format, ...);
  /// kSdoAbort with the abort code and its CiA 301 text, e.g.
  /// "node 3 SDO upload 0x2000:00 aborted: 0x06020000 object does not exist in the object dictionary".
  static DriverStatus SdoAbort(std::uint8_t node_id, const char* transfer, std::uint16_t index,
                               std::uint8_t subindex, std::uint32_t abort_code);
  /// kBus (or kTimeout) wrapping a HAL failure with context.
  static DriverStatus FromHal(const hal::HalStatus& status, const char* context);

  bool ok() const { return code_ == DriverCode::kOk; }
  DriverCode code() const { return code_; }
  /// CiA 301 SDO abort code when code() == kSdoAbort, else 0.
  std::uint32_t abort_code() const { return abort_code_; }
  std::string_view message() const { return message_.view(); }
  /// "sdo-abort: node 3 ..." (allocates).
  std::string ToString() const;

 private:
  DriverCode code_ = DriverCode::kOk;
  std::uint32_t abort_code_ = 0;
  hal::FixedMessage<kMaxMessageLength> message_;
};

}  // namespace ioct::drivers
