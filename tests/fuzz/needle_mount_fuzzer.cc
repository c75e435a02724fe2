// libFuzzer target for the simulated robot's needle mount JSON (issue 14: the JSON inputs): the file
// given to `ioct-sim microscope --mount-file`, parsed by nlohmann-json and read by NeedleMountFromJson.
// Contract (needle_mount.h): a mount that Validate()s, or std::invalid_argument naming the key; the JSON
// parser's own errors the caller turns into std::invalid_argument (ReadJsonFile in ioct_sim_main.cc).
// So any other exception, a crash or a sanitizer report (a double cast to int out of range included) is
// a finding, and so is an accepted mount that is not valid, whose axis nodes are not the ids written in
// the file, or that does not come back unchanged through NeedleMountToJson -> NeedleMountFromJson.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "ioct/sim/needle_mount.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  // Without exceptions: a parse error (number overflow included) gives a discarded value.
  const nlohmann::json json = nlohmann::json::parse(data, data + size, nullptr, /*allow_exceptions=*/false);
  if (json.is_discarded()) return 0;  // not JSON: the command line reports it
  ioct::sim::NeedleMount mount;
  try {
    mount = ioct::sim::NeedleMountFromJson(json);
  } catch (const std::invalid_argument&) {
    return 0;  // refused, the key named (needle_mount_test.cc checks the messages)
  }
  // The node ids are the numbers in the file, not a truncation of them (1.9 is no node id).
  if (json.contains("axis_nodes")) {
    for (std::size_t a = 0; a < 3; ++a) {
      if (json["axis_nodes"][a].get<double>() != static_cast<double>(mount.axis_nodes[a])) std::abort();
    }
  }
  ioct::sim::NeedleMount again;
  try {
    mount.Validate();                                                             // accepted means valid
    again = ioct::sim::NeedleMountFromJson(ioct::sim::NeedleMountToJson(mount));  // its own JSON too
  } catch (const std::invalid_argument&) {
    std::abort();
  }
  if (!(again.X_VR.matrix() == mount.X_VR.matrix()) || again.needle_direction_R != mount.needle_direction_R ||
      again.axis_nodes != mount.axis_nodes) {
    std::abort();  // not unchanged through NeedleMountToJson and back
  }
  return 0;
}
