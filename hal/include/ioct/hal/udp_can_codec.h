#pragma once
/// @file The python-can udp_multicast wire format: one msgpack map per frame, as python-can 4.1's
/// can.interfaces.udp_multicast.utils.pack_message writes it (msgpack.packb(as_dict, use_bin_type=True)):
///   {"timestamp": float64 s, "arbitration_id": int, "is_extended_id": bool, "is_remote_frame": bool,
///    "is_error_frame": bool, "channel": nil|str, "dlc": int, "data": bin, "is_fd": bool,
///    "bitrate_switch": bool, "error_state_indicator": bool}
/// Encoding writes exactly these eleven keys in this order; decoding accepts any key order, ignores
/// unknown keys, and rejects CAN FD frames (is_fd true), more than 8 data bytes, or bad types.
/// Allocation-free: the encoder writes into the caller's buffer, the decoder reads in place.

#include <cstddef>
#include <cstdint>
#include <span>

#include "ioct/hal/can_frame.h"
#include "ioct/hal/status.h"

namespace ioct::hal {

/// Upper bound of an encoded frame in bytes (keys + values + an 8-byte payload).
inline constexpr std::size_t kMaxUdpCanDatagramBytes = 256;

/// Encodes `frame` into `out`; `wall_time_s` becomes "timestamp" (python-can's receivers replace it by
/// their own receive time). Returns the number of bytes written, or 0 when `out` is too small.
/// Precondition: frame.Valid().
std::size_t EncodeUdpCanFrame(const CanFrame& frame, double wall_time_s, std::span<char> out);

/// Decodes one datagram into `frame` (timestamp left unchanged). Returns kMalformed saying what is wrong
/// for anything that is not a python-can classic-CAN message map; kUnsupported for a CAN FD frame.
HalStatus DecodeUdpCanFrame(std::span<const std::uint8_t> datagram, CanFrame& frame);

}  // namespace ioct::hal
