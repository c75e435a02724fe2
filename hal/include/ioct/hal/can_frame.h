#pragma once
/// @file CanFrame: one classic CAN 2.0 frame (11- or 29-bit identifier, 0..8 data bytes, remote and
/// error frames) with the time it was received, and the bus state of ISO 11898-1 fault confinement.

#include <array>
#include <chrono>
#include <cstdint>

namespace ioct::hal {

/// Time on the monotonic clock (CLOCK_MONOTONIC, the clock of std::chrono::steady_clock on Linux).
using TimePoint = std::chrono::steady_clock::time_point;

/// A classic CAN frame. Aggregate; no heap. `dlc` is the number of valid bytes in `data` (0..8).
struct CanFrame {
  static constexpr std::uint32_t kMaxStandardId = 0x7FF;
  static constexpr std::uint32_t kMaxExtendedId = 0x1FFFFFFF;

  std::uint32_t id = 0;   ///< arbitration id: 11 bits, or 29 bits when `extended`
  bool extended = false;  ///< 29-bit identifier (CAN 2.0B)
  bool remote = false;    ///< remote transmission request (no data)
  bool error = false;     ///< error frame reported by the controller (see ErrorClass)
  std::uint8_t dlc = 0;   ///< data length code, 0..8
  std::array<std::uint8_t, 8> data{};
  TimePoint timestamp{};  ///< receive time (monotonic); for sent frames, the time of Send

  /// True when id, dlc and flags are consistent (id in range for the id kind, dlc <= 8). An error
  /// frame's id holds error classes (CAN_ERR_*, up to 29 bits).
  bool Valid() const { return dlc <= 8 && id <= ((extended || error) ? kMaxExtendedId : kMaxStandardId); }
};

/// Frame equality on content (id, flags, dlc, the first dlc bytes); timestamps are ignored.
bool SameContent(const CanFrame& a, const CanFrame& b);

/// ISO 11898-1 fault confinement state of the local controller.
enum class CanBusState {
  kErrorActive,   ///< normal operation (error counters < 128)
  kErrorPassive,  ///< an error counter >= 128: still sending, but something on the bus is wrong
  kBusOff,        ///< transmit error counter > 255: the controller has left the bus
};

/// "error-active", "error-passive", "bus-off".
const char* CanBusStateName(CanBusState state);

/// Error-frame classes (Linux can/error.h CAN_ERR_* bits, carried in the error frame's id).
namespace can_error {
inline constexpr std::uint32_t kTxTimeout = 0x001;
inline constexpr std::uint32_t kLostArbitration = 0x002;
inline constexpr std::uint32_t kController = 0x004;  ///< data[1]: CAN_ERR_CRTL_* (passive, warning)
inline constexpr std::uint32_t kProtocol = 0x008;
inline constexpr std::uint32_t kTransceiver = 0x010;
inline constexpr std::uint32_t kNoAck = 0x020;
inline constexpr std::uint32_t kBusOff = 0x040;
inline constexpr std::uint32_t kBusError = 0x080;
inline constexpr std::uint32_t kRestarted = 0x100;
/// data[1] bits of a kController error frame.
inline constexpr std::uint8_t kControllerRxPassive = 0x10;
inline constexpr std::uint8_t kControllerTxPassive = 0x20;
inline constexpr std::uint8_t kControllerActive = 0x40;
}  // namespace can_error

/// The bus state an error frame announces, or `current` when it does not announce a change.
CanBusState BusStateAfterErrorFrame(const CanFrame& error_frame, CanBusState current);

}  // namespace ioct::hal
