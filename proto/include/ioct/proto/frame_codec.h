#pragma once
/// @file Length-delimited framing: each message is preceded by its size as a varint32, exactly as
/// protobuf's delimited format (google::protobuf::util::SerializeDelimitedToOstream) writes it.
/// The decoder checks the announced size against a per-connection maximum before allocating anything.

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "ioct/proto/status.h"

namespace google::protobuf {
class MessageLite;
}

namespace ioct::proto {

/// Maximum message sizes per kind of connection (bytes).
inline constexpr std::size_t kMaxBScanMessageBytes = 16u << 20;   ///< microscope -> host
inline constexpr std::size_t kMaxMotionMessageBytes = 64u << 10;  ///< host <-> controller
inline constexpr std::size_t kMaxOperatorStreamBytes = 16u << 20;   ///< host -> operator (state, images)
inline constexpr std::size_t kMaxOperatorCommandBytes = 64u << 10;  ///< operator -> host (commands)

/// Appends the varint32 size prefix and the serialised message to `out`.
/// Fails (kOversize) when the message is larger than `max_message_bytes`.
LinkStatus EncodeFrame(const google::protobuf::MessageLite& message, std::size_t max_message_bytes,
                       std::string* out);

/// Incremental decoder of a byte stream into frames. Feed it whatever arrived (any split, one byte at a
/// time is fine); take complete frames with Next(). After an error the decoder stays failed: the
/// connection must be closed. Not thread-safe.
class FrameDecoder {
 public:
  /// `max_message_bytes`: frames announcing more than this fail with kOversize before any allocation.
  explicit FrameDecoder(std::size_t max_message_bytes);

  /// Appends received bytes. Does nothing once failed.
  void Feed(std::span<const std::uint8_t> bytes);

  /// Outcome of Next().
  enum class Step { kFrame, kNeedMore, kError };
  /// Extracts the next complete frame's payload into `payload` (reused, no reallocation when it has the
  /// capacity). kError: status() says why (kOversize, kBadPrefix).
  Step Next(std::string* payload);

  /// True when a complete frame is buffered, so Next() would return kFrame. Consumes nothing.
  bool HasFrame() const;

  /// The error after Next() returned kError; ok otherwise.
  const LinkStatus& status() const { return status_; }
  /// Bytes fed but not yet returned as frames (a partial frame at end of stream means kTruncated).
  std::size_t buffered_bytes() const { return buffer_.size() - read_offset_; }
  std::size_t max_message_bytes() const { return max_message_bytes_; }

 private:
  // Reads the size prefix at the read position without consuming it. kFrame: a whole frame is there.
  Step Peek(std::size_t* payload_bytes, std::size_t* prefix_bytes, LinkStatus* error) const;

  std::size_t max_message_bytes_;
  std::vector<std::uint8_t> buffer_;
  std::size_t read_offset_ = 0;
  LinkStatus status_;
};

}  // namespace ioct::proto
