// libFuzzer target for the operator script JSON (issue 14: the JSON inputs): `ioct-console --script`
// and the demo's scripted surgeon, parsed by nlohmann-json and read by ParseOperatorScript, whose
// targets become motion. Contract (operator_script.h): a list of actions, or std::invalid_argument
// naming the action; nlohmann's own parse errors are the caller's. Checks: no other exception, crash
// or sanitizer report; every target accepted has finite coordinates and exactly one of an absolute
// depth and a height above the RPE (>= 0), and resolves (ResolveTarget) to a finite point or to none.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <vector>

#include "ioct/host/operator_script.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  nlohmann::json script;
  try {
    script = nlohmann::json::parse(data, data + size);
  } catch (const nlohmann::json::exception&) {
    return 0;
  }
  std::vector<ioct::host::OperatorAction> actions;
  try {
    actions = ioct::host::ParseOperatorScript(script);
  } catch (const std::invalid_argument&) {
    return 0;
  }
  const ioct::host::LayerMap no_layers;  // no segmented layers: a relative target resolves to none
  const ioct::host::RefractionOptions refraction;
  for (const ioct::host::OperatorAction& action : actions) {
    if (action.kind != ioct::host::OperatorAction::Kind::kTarget) continue;
    if (!std::isfinite(action.target_xy_V_um.x()) || !std::isfinite(action.target_xy_V_um.y())) std::abort();
    if (action.target_z_V_um.has_value() == action.above_rpe_um.has_value()) std::abort();
    if (action.target_z_V_um && !std::isfinite(*action.target_z_V_um)) std::abort();
    if (action.above_rpe_um && !(*action.above_rpe_um >= 0.0 && std::isfinite(*action.above_rpe_um)))
      std::abort();
    const auto p_VT = ioct::host::ResolveTarget(action, no_layers, refraction);
    if (p_VT && !p_VT->allFinite()) std::abort();
    if (action.above_rpe_um && p_VT) std::abort();
  }
  return 0;
}
