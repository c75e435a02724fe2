#include "ioct/hal/status.h"

#include <doctest/doctest.h>

#include <string>

using ioct::hal::HalCode;
using ioct::hal::HalStatus;

TEST_CASE("HalStatus is ok by default and names its code when not") {
  CHECK(HalStatus().ok());
  CHECK(HalStatus::Ok().message().empty());
  const HalStatus status(HalCode::kTimeout, "no frame within 10 ms");
  CHECK_FALSE(status.ok());
  CHECK(status.ToString() == "timeout: no frame within 10 ms");
}

TEST_CASE("HalStatus truncates long messages to its fixed buffer") {
  const std::string long_text(500, 'x');
  const HalStatus status(HalCode::kIo, long_text);
  CHECK(status.message().size() == HalStatus::kMaxMessageLength);
  const HalStatus formatted = HalStatus::Format(HalCode::kIo, "%s", long_text.c_str());
  CHECK(formatted.message().size() == HalStatus::kMaxMessageLength);
}

TEST_CASE("HalStatus::Format formats values into the message") {
  const HalStatus status = HalStatus::Format(HalCode::kBusOff, "node %d at %.1f", 3, 2.5);
  CHECK(status.code() == HalCode::kBusOff);
  CHECK(status.message() == "node 3 at 2.5");
  CHECK(std::string(ioct::hal::HalCodeName(HalCode::kWouldBlock)) == "would-block");
}
