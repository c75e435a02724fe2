#pragma once
/// @file Command-line values, parsed one way by every tool and firmware main: the whole text or nothing
/// ("80x", "", " 80" and values outside the accepted range are refused), and an error that names the
/// flag, the value and what is accepted, e.g.
///   --port: "80x" is not accepted; accepted: an integer in [1, 65535]
/// Endpoints have their own parsers with the one syntax "tcp:HOST:PORT": ioct::proto::Endpoint::Parse
/// (links), ParseModbusEndpoint (ioct/hal/libmodbus_port.h), ParseCanEndpoint (ioct/hal/can_endpoint.h).
/// This library (ioct_command_line) depends on the standard library only, so host mains may link it too.

#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string_view>

namespace ioct::hal {

/// A command-line value that is not accepted; what() names the flag, the value and the accepted range.
class CommandLineError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// Parses all of `text` as a decimal floating-point number ("2.5", "-1e3") in [low, high]. NaN and the
/// infinities are refused (they are never inside a finite range). Throws CommandLineError naming `flag`
/// (e.g. "--rate-hz"), `text` and the range when `text` is empty, has anything after the number, does not
/// fit a double or lies outside the range.
double ParseNumber(std::string_view flag, std::string_view text, double low, double high);

/// Parses all of `text` as an integer in [low, high]: decimal ("-12"), or hexadecimal after "0x" or "0X"
/// ("0x6041"). Throws CommandLineError as ParseNumber does, also for an overflow of 64 bits.
std::int64_t ParseInteger(std::string_view flag, std::string_view text, std::int64_t low, std::int64_t high);

/// Parses all of `text` as an unsigned integer in [low, high] (seeds, counts), decimal or hexadecimal
/// after "0x"; a sign is refused. Throws CommandLineError as ParseNumber does.
std::uint64_t ParseUnsigned(std::string_view flag, std::string_view text, std::uint64_t low = 0,
                            std::uint64_t high = std::numeric_limits<std::uint64_t>::max());

/// ParseInteger narrowed to int for an int option: `low` and `high` are ints, so the value fits.
inline int ParseInt(std::string_view flag, std::string_view text, int low, int high) {
  return static_cast<int>(ParseInteger(flag, text, low, high));
}

}  // namespace ioct::hal
