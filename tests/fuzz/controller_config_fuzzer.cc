// libFuzzer target for the motion controller's JSON configuration (issue 14: the JSON configs): a file
// an operator edits by hand, read at start-up by ParseControllerConfig. Contract: a configuration is
// either returned valid (Validate() passes again, the limits it promises hold) or refused with
// std::invalid_argument naming the key; any other exception, a crash or a sanitizer report is a finding.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <stdexcept>
#include <string>

#include "ioct/firmware/controller_config.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  ioct::firmware::ControllerConfig config;
  try {
    config = ioct::firmware::ParseControllerConfig(text);
  } catch (const std::invalid_argument&) {
    return 0;  // refused, with the key named (the unit tests check the messages)
  }
  try {
    config.Validate();
  } catch (const std::invalid_argument&) {
    std::abort();  // returned but not valid
  }
  if (config.joints.empty() || !(config.period.count() > 0) ||
      !std::isfinite(config.max_contact_speed_um_per_s)) {
    std::abort();
  }
  return 0;
}
