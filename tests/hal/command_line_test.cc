#include "ioct/hal/command_line.h"

#include <doctest/doctest.h>

#include <cstdint>
#include <limits>
#include <string>

using namespace ioct::hal;

namespace {

// The message of the CommandLineError `parse` throws; FAILs when it throws nothing.
template <typename Parse>
std::string Refusal(Parse parse) {
  try {
    (void)parse();
  } catch (const CommandLineError& error) {
    return error.what();
  }
  FAIL("no CommandLineError");
  return "";
}

}  // namespace

TEST_CASE("ParseNumber reads whole decimal numbers inside the range") {
  CHECK(ParseNumber("--rate-hz", "2.5", 0.0, 10.0) == 2.5);
  CHECK(ParseNumber("--x-um", "-1e3", -1e4, 0.0) == -1000.0);
  CHECK(ParseNumber("--x-um", "0", 0.0, 0.0) == 0.0);  // both ends are inside
  CHECK(ParseNumber("--x-um", "10", 0.0, 10.0) == 10.0);
}

TEST_CASE("ParseNumber refuses trailing text, empty text, signs and spaces it does not read whole") {
  for (const char* text : {"80x", "", " 80", "80 ", "+80", "1,5", "x", "0x10", "1e"}) {
    CAPTURE(text);
    const std::string message = Refusal([&] { return ParseNumber("--port", text, 0.0, 100.0); });
    CHECK(message == "--port: \"" + std::string(text) + "\" is not accepted; accepted: a number in [0, 100]");
  }
}

TEST_CASE("ParseNumber refuses NaN, infinities, overflow and values outside the range, naming the flag") {
  for (const char* text : {"nan", "inf", "-inf", "1e999"}) {
    CAPTURE(text);
    CHECK(Refusal([&] { return ParseNumber("--lag-ms", text, -1e300, 1e300); }).starts_with("--lag-ms: \""));
  }
  CHECK(Refusal([&] { return ParseNumber("--lost-fraction", "0.95", 0.0, 0.9); }) ==
        "--lost-fraction: \"0.95\" is not accepted; accepted: a number in [0, 0.9]");
  CHECK(Refusal([&] { return ParseNumber("--speed-um-per-s", "-1", 1.0, 5000.0); }) ==
        "--speed-um-per-s: \"-1\" is not accepted; accepted: a number in [1, 5000]");
}

TEST_CASE("ParseInteger reads decimal and 0x hexadecimal integers, negatives included") {
  CHECK(ParseInteger("--node", "127", 1, 127) == 127);
  CHECK(ParseInteger("--offset", "-12", -100, 100) == -12);
  CHECK(ParseInteger("INDEX", "0x6041", 0, 0xFFFF) == 0x6041);
  CHECK(ParseInteger("INDEX", "0XfF", 0, 0xFFFF) == 255);
  CHECK(ParseInteger("--v", "-9223372036854775808", std::numeric_limits<std::int64_t>::min(), 0) ==
        std::numeric_limits<std::int64_t>::min());
  CHECK(ParseInt("--rt-priority", "80", 1, 99) == 80);
}

TEST_CASE("ParseInteger refuses \"80x\", empty text, fractions, overflow and values outside the range") {
  for (const char* text : {"80x", "", "8.0", "1e2", "--1", "-+1", "0x", "0x-1", "+1", " 1"}) {
    CAPTURE(text);
    CHECK(Refusal([&] { return ParseInteger("--port", text, -100000, 100000); }) ==
          "--port: \"" + std::string(text) + "\" is not accepted; accepted: an integer in [-100000, 100000]");
  }
  CHECK(Refusal([&] {
          return ParseInteger("--seed", "9223372036854775808", 0, std::numeric_limits<std::int64_t>::max());
        }).starts_with("--seed: \"9223372036854775808\" is not accepted"));
  CHECK(Refusal([&] { return ParseInt("--port", "65536", 1, 65535); }) ==
        "--port: \"65536\" is not accepted; accepted: an integer in [1, 65535]");
  CHECK(Refusal([&] { return ParseInt("--port", "0", 1, 65535); }) ==
        "--port: \"0\" is not accepted; accepted: an integer in [1, 65535]");
}

TEST_CASE("ParseUnsigned reads the whole 64-bit range and refuses signs and overflow") {
  CHECK(ParseUnsigned("--seed", "18446744073709551615") == std::numeric_limits<std::uint64_t>::max());
  CHECK(ParseUnsigned("--seed", "0x10") == 16);
  CHECK(ParseUnsigned("--count", "3", 1, 5) == 3);
  for (const char* text : {"-1", "18446744073709551616", "", "7up"}) {
    CAPTURE(text);
    CHECK(Refusal([&] { return ParseUnsigned("--seed", text); }) ==
          "--seed: \"" + std::string(text) +
              "\" is not accepted; accepted: an integer in [0, 18446744073709551615]");
  }
  CHECK(Refusal([&] { return ParseUnsigned("--count", "6", 1, 5); }) ==
        "--count: \"6\" is not accepted; accepted: an integer in [1, 5]");
}

TEST_CASE("CommandLineError is an std::invalid_argument, so mains that catch those report it") {
  CHECK_THROWS_AS((void)ParseInt("--port", "80x", 1, 65535), std::invalid_argument);
}
