#pragma once
/// @file The scripted operator: the surgeon's decisions (targets, approvals, aborts) read from JSON, so
/// tests and the demo drive the same workflow the console does. Format (keys carry units):
///   {"actions": [
///     {"target": {"x_um": 1300, "y_um": 1400, "z_um": 900}},           // absolute, V, optical depth
///     {"target": {"x_um": 1300, "y_um": 1400, "above_rpe_um": 15}},    // geometric um above the RPE
///     {"approve": true},                                               // or false: reject the plan
///     {"abort": "reason"}
///   ]}
/// Frames and units: V = volume frame, um, z optical; above_rpe_um is geometric (refraction.h).

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "ioct/host/layer_profile.h"
#include "ioct/host/refraction.h"

namespace ioct::host {

/// One decision of the operator.
struct OperatorAction {
  enum class Kind { kTarget, kApprove, kReject, kAbort };
  Kind kind = Kind::kApprove;
  Eigen::Vector2d target_xy_V_um = Eigen::Vector2d::Zero();  ///< kTarget
  std::optional<double> target_z_V_um;                       ///< kTarget, absolute optical depth
  std::optional<double> above_rpe_um;                        ///< kTarget, relative to the RPE (geometric)
  std::string reason;                                        ///< kAbort
};

/// Parses the JSON above. Throws std::invalid_argument naming the action index, the key and what is
/// accepted (configuration-time input).
std::vector<OperatorAction> ParseOperatorScript(const nlohmann::json& script);

/// The target point in V (optical) of a kTarget action: absolute z as given, or the RPE under (x, y)
/// minus above_rpe_um converted to optical depth in tissue. nullopt when the layers are unknown there.
std::optional<Eigen::Vector3d> ResolveTarget(const OperatorAction& action, const LayerMap& layers,
                                             const RefractionOptions& refraction);

/// Plays the actions in order. Not thread-safe.
class ScriptedOperator {
 public:
  explicit ScriptedOperator(std::vector<OperatorAction> actions) : actions_(std::move(actions)) {}
  /// The next action, nullopt when the script is exhausted.
  std::optional<OperatorAction> Next();
  std::size_t remaining() const { return actions_.size() - position_; }

 private:
  std::vector<OperatorAction> actions_;
  std::size_t position_ = 0;
};

}  // namespace ioct::host
