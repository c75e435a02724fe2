// libFuzzer target for ioct-hostd's JSON configuration (issue 14: the JSON configs; hostd_config.h): a
// file an operator edits by hand, read at start-up by LoadHostdConfig (the bytes are the file). Contract:
// a configuration whose every value lies in its documented range, or std::invalid_argument naming the
// file and the key (a JSON syntax error included); Validate() afterwards may refuse with
// std::invalid_argument too (the command line can still add the replay). Any other exception, a crash, a
// sanitizer report or an accepted value out of its range is a finding.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <stdexcept>
#include <string>

#include "ioct/host/service/hostd_config.h"
#include "ioct/proto/connection.h"
#include "memory_file.h"

namespace {

void Expect(bool condition) {
  if (!condition) std::abort();
}

bool EndpointParses(const std::string& text) { return ioct::proto::Endpoint::Parse(text).ok(); }

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace ioct::host::service;
  HostdConfig config;
  try {
    config = LoadHostdConfig(ioct::fuzz::MemoryFileWith(data, size));
  } catch (const std::invalid_argument&) {
    return 0;  // refused, naming the key (hostd_config_test.cc checks the messages)
  }
  if (config.microscope) {
    Expect(EndpointParses(config.microscope->endpoint));
    Expect(config.microscope->volume_timeout.count() >= 10 &&
           config.microscope->volume_timeout.count() <= 600000);
  }
  if (config.controller) Expect(EndpointParses(config.controller->endpoint));
  Expect(config.models.threads >= 1 && config.models.threads <= 64);
  Expect(!config.models.projection_model.empty() && !config.models.bscan_model.empty());
  for (int i = 0; i < 3; ++i) {
    const double offset = config.registration.tip_offset_N_um[i];
    Expect(std::isfinite(offset) && std::abs(offset) <= 5000.0);
  }
  Expect(EndpointParses(config.operator_api.listen));
  Expect(config.operator_api.max_clients >= 1 && config.operator_api.max_clients <= 64);
  Expect(config.operator_api.state_period.count() >= 10 && config.operator_api.state_period.count() <= 60000);
  if (config.replay) {
    Expect(!config.replay->path.empty());
    Expect(std::isfinite(config.replay->rate_hz) && config.replay->rate_hz > 0.0 &&
           config.replay->rate_hz <= 1000.0);
  }
  if (config.igtl) {
    const auto listen = ioct::proto::Endpoint::Parse(config.igtl->listen);
    Expect(listen.ok() && listen.value().kind == ioct::proto::Endpoint::Kind::kTcp);
    Expect(config.igtl->max_clients >= 1 && config.igtl->max_clients <= 64);
    Expect(config.igtl->image_downsample >= 1 && config.igtl->image_downsample <= 16);
    Expect(config.igtl->send_queue_mib >= 1 && config.igtl->send_queue_mib <= 16384);
    auto commands = config.igtl->string_commands;
    std::sort(commands.begin(), commands.end());
    Expect(std::adjacent_find(commands.begin(), commands.end()) == commands.end());
    for (const std::string& command : commands)
      Expect(command == "abort" || command == "reject_plan" || command == "approve_plan");
  }
  try {
    config.Validate();
  } catch (const std::invalid_argument&) {
    // a volume source or the key file missing: the command line may still give them
  }
  return 0;
}
