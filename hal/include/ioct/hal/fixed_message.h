#pragma once
/// @file FixedMessage: a status message in a fixed buffer, so statuses that carry one never allocate and
/// may be created, copied and returned in the controller's cyclic path. Shared by hal::HalStatus and
/// drivers::DriverStatus.

#include <algorithm>
#include <array>
#include <cstdarg>
#include <cstddef>
#include <cstdio>
#include <string>
#include <string_view>

namespace ioct::hal {

/// Up to `kMaxLength` characters of text; longer text is truncated. Trivially copyable.
template <std::size_t kMaxLength>
class FixedMessage {
 public:
  static constexpr std::size_t kMaxMessageLength = kMaxLength;

  void Assign(std::string_view text) {
    length_ = std::min(text.size(), kMaxLength);
    std::copy_n(text.data(), length_, buffer_.data());
    buffer_[length_] = '\0';
  }

  /// vsnprintf into the buffer (truncating); empty on a format error.
  void VFormat(const char* format, std::va_list arguments) {
    const int written = std::vsnprintf(buffer_.data(), buffer_.size(), format, arguments);
    length_ = written < 0 ? 0 : std::min(static_cast<std::size_t>(written), kMaxLength);
    buffer_[length_] = '\0';
  }

  std::string_view view() const { return {buffer_.data(), length_}; }

 private:
  std::size_t length_ = 0;
  std::array<char, kMaxLength + 1> buffer_{};
};

/// "code: message", or just "code" when the message is empty (allocates: not for the cyclic path).
inline std::string StatusText(const char* code_name, std::string_view message) {
  std::string text = code_name;
  if (!message.empty()) {
    text += ": ";
    text.append(message);
  }
  return text;
}

}  // namespace ioct::hal
