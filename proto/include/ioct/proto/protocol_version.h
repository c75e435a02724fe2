#pragma once
/// @file The wire protocol version every Hello carries (docs/protocol.md).

#include <cstdint>

namespace ioct::proto {

/// Bumped on any incompatible change of proto/ioct/v1. Peers with another version are rejected.
inline constexpr std::uint32_t kProtocolVersion = 1;

}  // namespace ioct::proto
