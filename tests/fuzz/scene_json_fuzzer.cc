// libFuzzer target for the microscope simulator's scene JSON (issue 14: the JSON inputs): the file
// given to `ioct-sim render|stream --config` and `ioct-sim microscope --scene-file`, parsed by
// nlohmann-json and applied by ApplySceneJson onto the default scene. Contract (scene_json.h): the
// overrides are applied and the scene is valid, or std::invalid_argument names the key; the JSON
// parser's own errors are caught by the callers (ioct_sim_main.cc) as nlohmann::json::exception. So
// any other exception, a crash or a sanitizer report is a finding, and so is an accepted scene that
// fails Validate() or does not survive SceneToJson -> ApplySceneJson unchanged.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

#include "ioct/sim/scene_json.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  nlohmann::json overrides;
  try {
    overrides = nlohmann::json::parse(data, data + size);
  } catch (const nlohmann::json::exception&) {
    return 0;  // not JSON: the command line reports it
  }
  ioct::sim::SceneParameters scene;
  try {
    ioct::sim::ApplySceneJson(overrides, &scene);
  } catch (const std::invalid_argument&) {
    return 0;  // refused, the key named (scene_json_test.cc checks the messages)
  }
  try {
    scene.Validate();
  } catch (const std::invalid_argument&) {
    std::abort();  // accepted but not valid
  }
  const nlohmann::json written = ioct::sim::SceneToJson(scene);
  ioct::sim::SceneParameters again;
  try {
    ioct::sim::ApplySceneJson(written, &again);
  } catch (const std::invalid_argument&) {
    std::abort();  // a valid scene whose own JSON is refused
  }
  if (ioct::sim::SceneToJson(again) != written) std::abort();
  return 0;
}
