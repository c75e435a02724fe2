#include "ioct/hal/command_line.h"

#include <charconv>
#include <string>
#include <system_error>

namespace ioct::hal {
namespace {

// The shortest text that reads back as `value` ("0.5", "1e+06", "65535").
template <typename T>
std::string Shortest(T value) {
  char buffer[64];
  const auto [end, error] = std::to_chars(buffer, buffer + sizeof buffer, value);
  return error == std::errc() ? std::string(buffer, end) : std::string("?");
}

template <typename T>
[[noreturn]] void Refuse(std::string_view flag, std::string_view text, const char* kind, T low, T high) {
  throw CommandLineError(std::string(flag) + ": \"" + std::string(text) + "\" is not accepted; accepted: " +
                         kind + " in [" + Shortest(low) + ", " + Shortest(high) + "]");
}

// Whole-text integer parse: decimal, or hexadecimal after 0x/0X. False on anything else or overflow.
template <typename T>
bool WholeInteger(std::string_view text, T& value) {
  int base = 10;
  std::string_view digits = text;
  const bool negative = digits.starts_with('-');
  if (negative) digits.remove_prefix(1);
  if (digits.starts_with("0x") || digits.starts_with("0X")) {
    base = 16;
    digits.remove_prefix(2);
  }
  // from_chars takes no sign after the base prefix and no second sign: a leading '-' or '+' left in
  // `digits` makes the text invalid.
  if (digits.empty() || digits.front() == '-' || digits.front() == '+') return false;
  if (negative && !std::numeric_limits<T>::is_signed) return false;
  if (!negative) {
    const auto [end, error] = std::from_chars(digits.data(), digits.data() + digits.size(), value, base);
    return error == std::errc() && end == digits.data() + digits.size();
  }
  // Negative: parse the magnitude unsigned so that the most negative value is accepted.
  std::uint64_t magnitude = 0;
  const auto [end, error] = std::from_chars(digits.data(), digits.data() + digits.size(), magnitude, base);
  if (error != std::errc() || end != digits.data() + digits.size()) return false;
  constexpr auto kMostNegative = static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max()) + 1;
  if (magnitude > kMostNegative) return false;
  value = magnitude == kMostNegative ? std::numeric_limits<T>::min() : -static_cast<T>(magnitude);
  return true;
}

}  // namespace

double ParseNumber(std::string_view flag, std::string_view text, double low, double high) {
  double value = 0.0;
  const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (text.empty() || error != std::errc() || end != text.data() + text.size() ||
      !(value >= low && value <= high)) {
    Refuse(flag, text, "a number", low, high);
  }
  return value;
}

std::int64_t ParseInteger(std::string_view flag, std::string_view text, std::int64_t low, std::int64_t high) {
  std::int64_t value = 0;
  if (!WholeInteger(text, value) || value < low || value > high) Refuse(flag, text, "an integer", low, high);
  return value;
}

std::uint64_t ParseUnsigned(std::string_view flag, std::string_view text, std::uint64_t low,
                            std::uint64_t high) {
  std::uint64_t value = 0;
  if (!WholeInteger(text, value) || value < low || value > high) Refuse(flag, text, "an integer", low, high);
  return value;
}

}  // namespace ioct::hal
