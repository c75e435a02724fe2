#pragma once
/// @file NeedleMount: how the needle hangs on the simulated robot (the hidden mount of the closed-loop
/// demo, `ioct-sim microscope --mount-file`), and its JSON form.
///
/// Frames and units: R = robot base (a Cartesian stage), V = the simulator's volume frame, GEOMETRIC
/// depth (scene_parameters.h); um.

#include <Eigen/Geometry>
#include <array>
#include <nlohmann/json.hpp>

namespace ioct::sim {

/// How the needle hangs on the robot. Validate() throws std::invalid_argument naming the field.
struct NeedleMount {
  Eigen::Isometry3d X_VR = Eigen::Isometry3d::Identity();  ///< robot base in V; rotation orthonormal
  Eigen::Vector3d needle_direction_R{0.0, 1.0, 0.0};       ///< towards the tip, unit, pitch 0..pi/4 in V
  std::array<int, 3> axis_nodes{1, 2, 3};                  ///< CANopen node ids of the x, y, z joints
  void Validate() const;
};

/// {"X_VR": 4x4 row-major (16 numbers), "needle_direction_R": [x, y, z], "axis_nodes": [1, 2, 3]}.
nlohmann::json NeedleMountToJson(const NeedleMount& mount);
/// Inverse of NeedleMountToJson; throws std::invalid_argument naming the key and what is accepted.
NeedleMount NeedleMountFromJson(const nlohmann::json& json);

}  // namespace ioct::sim
