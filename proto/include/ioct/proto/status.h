#pragma once
/// @file Status and Result for expected runtime failures on links (I/O, timeouts, bad bytes).
/// Nothing in the link throws at run time; every call that can fail returns one of these.

#include <string>
#include <utility>
#include <variant>

namespace ioct::proto {

/// Why a link operation did not succeed.
enum class LinkCode {
  kOk,
  kClosed,       ///< the peer closed the connection (orderly end of stream)
  kTimeout,      ///< nothing (or not all of a frame) arrived within the deadline
  kOversize,     ///< the size prefix announced more than the connection's maximum message size
  kBadPrefix,    ///< the varint32 size prefix is malformed (more than 5 bytes, or > 2^32-1)
  kTruncated,    ///< the stream ended inside a frame
  kParse,        ///< the frame's bytes are not a valid message of the expected type
  kInvalid,      ///< the message parsed but fails validation (see motion_validation.h)
  kProtocol,     ///< a message out of order, e.g. anything before Hello
  kVersion,      ///< Hello with a protocol version we do not speak
  kIo,           ///< an operating-system error (errno text in the message)
  kAddress,      ///< an endpoint string that cannot be parsed or resolved
};

/// Stable text for a LinkCode, e.g. "oversize".
const char* LinkCodeName(LinkCode code);

/// The outcome of a link operation: a code and, when not ok, a message saying what was wrong.
class [[nodiscard]] LinkStatus {
 public:
  LinkStatus() = default;
  LinkStatus(LinkCode code, std::string message) : code_(code), message_(std::move(message)) {}
  static LinkStatus Ok() { return {}; }

  bool ok() const { return code_ == LinkCode::kOk; }
  LinkCode code() const { return code_; }
  const std::string& message() const { return message_; }
  /// "oversize: frame of 70000 bytes exceeds the 65536-byte limit of this connection".
  std::string ToString() const;

 private:
  LinkCode code_ = LinkCode::kOk;
  std::string message_;
};

/// A value or the LinkStatus that says why there is none.
template <typename T>
class [[nodiscard]] LinkResult {
 public:
  LinkResult(T value) : data_(std::move(value)) {}                // NOLINT: implicit by design
  LinkResult(LinkStatus status) : data_(std::move(status)) {}     // NOLINT: implicit by design
  bool ok() const { return std::holds_alternative<T>(data_); }
  /// Precondition: ok().
  T& value() { return std::get<T>(data_); }
  const T& value() const { return std::get<T>(data_); }
  /// The failure; LinkStatus::Ok() when ok().
  LinkStatus status() const { return ok() ? LinkStatus::Ok() : std::get<LinkStatus>(data_); }

 private:
  std::variant<T, LinkStatus> data_;
};

}  // namespace ioct::proto
