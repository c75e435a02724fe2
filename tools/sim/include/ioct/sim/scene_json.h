#pragma once
/// @file SceneParameters <-> JSON (nlohmann-json). Keys are the member names, units in the names
/// (e.g. {"needle": {"p_VN_um": [1250, 1250, 900], "theta_y_rad": 0.3}}); enums are strings
/// ("air"/"tissue", "metal"/"glass", "rayleigh"/"gamma", "zero"/"repeat", "uint8"/"uint16").

#include <nlohmann/json.hpp>

#include "ioct/sim/scene_parameters.h"

namespace ioct::sim {

/// The complete scene as JSON (every field).
nlohmann::json SceneToJson(const SceneParameters& scene);

/// Overrides the fields of `scene` named in `overrides` (an object mirroring SceneToJson; nested
/// objects merge, arrays replace; each element of "layers"/"vessels" starts from the defaults).
/// Throws std::invalid_argument naming the key path for an unknown key ("needle.tip_um: unknown key")
/// or a value of the wrong type, and whatever SceneParameters::Validate throws for the result.
void ApplySceneJson(const nlohmann::json& overrides, SceneParameters* scene);

}  // namespace ioct::sim
