#include "ioct/host/operator_script.h"

#include <cmath>
#include <stdexcept>

namespace ioct::host {

namespace {

[[noreturn]] void Bad(std::size_t index, const std::string& what) {
  throw std::invalid_argument("ParseOperatorScript: action " + std::to_string(index) + ": " + what);
}

double Number(const nlohmann::json& object, const char* key, std::size_t index) {
  if (!object.contains(key) || !object[key].is_number())
    Bad(index, std::string("\"") + key + "\" must be a number");
  const double value = object[key].get<double>();
  if (!std::isfinite(value)) Bad(index, std::string("\"") + key + "\" must be finite");
  return value;
}

}  // namespace

std::vector<OperatorAction> ParseOperatorScript(const nlohmann::json& script) {
  if (!script.is_object() || !script.contains("actions") || !script["actions"].is_array()) {
    throw std::invalid_argument("ParseOperatorScript: expected an object with an \"actions\" array");
  }
  std::vector<OperatorAction> actions;
  std::size_t index = 0;
  for (const auto& entry : script["actions"]) {
    if (!entry.is_object() || entry.size() != 1) {
      Bad(index, "expected an object with exactly one of \"target\", \"approve\", \"abort\"");
    }
    OperatorAction action;
    if (entry.contains("target")) {
      const auto& target = entry["target"];
      if (!target.is_object()) Bad(index, "\"target\" must be an object");
      action.kind = OperatorAction::Kind::kTarget;
      action.target_xy_V_um = {Number(target, "x_um", index), Number(target, "y_um", index)};
      const bool absolute = target.contains("z_um");
      const bool relative = target.contains("above_rpe_um");
      if (absolute == relative) Bad(index, "\"target\" needs exactly one of \"z_um\" and \"above_rpe_um\"");
      if (absolute) action.target_z_V_um = Number(target, "z_um", index);
      if (relative) {
        action.above_rpe_um = Number(target, "above_rpe_um", index);
        if (*action.above_rpe_um < 0.0) Bad(index, "\"above_rpe_um\" must be >= 0");
      }
    } else if (entry.contains("approve")) {
      if (!entry["approve"].is_boolean()) Bad(index, "\"approve\" must be true or false");
      action.kind =
          entry["approve"].get<bool>() ? OperatorAction::Kind::kApprove : OperatorAction::Kind::kReject;
    } else if (entry.contains("abort")) {
      if (!entry["abort"].is_string()) Bad(index, "\"abort\" must be a string (the reason)");
      action.kind = OperatorAction::Kind::kAbort;
      action.reason = entry["abort"].get<std::string>();
    } else {
      Bad(index, "unknown action " + entry.begin().key() + "; expected \"target\", \"approve\" or \"abort\"");
    }
    actions.push_back(std::move(action));
    ++index;
  }
  return actions;
}

std::optional<Eigen::Vector3d> ResolveTarget(const OperatorAction& action, const LayerMap& layers,
                                             const RefractionOptions& refraction) {
  if (action.kind != OperatorAction::Kind::kTarget) return std::nullopt;
  const Eigen::Vector2d& xy = action.target_xy_V_um;
  if (action.target_z_V_um) return Eigen::Vector3d(xy.x(), xy.y(), *action.target_z_V_um);
  const auto depths = layers.DepthsAt(xy);
  if (!depths || !action.above_rpe_um) return std::nullopt;
  // Geometric distance above the RPE -> optical path inside the tissue.
  const double z = depths->rpe_depth_um - *action.above_rpe_um * refraction.index_tissue;
  return Eigen::Vector3d(xy.x(), xy.y(), z);
}

std::optional<OperatorAction> ScriptedOperator::Next() {
  if (position_ >= actions_.size()) return std::nullopt;
  return actions_[position_++];
}

}  // namespace ioct::host
