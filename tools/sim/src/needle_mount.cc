#include "ioct/sim/needle_mount.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace ioct::sim {

namespace {

[[noreturn]] void Reject(const std::string& what) { throw std::invalid_argument("NeedleMount: " + what); }

}  // namespace

void NeedleMount::Validate() const {
  const Eigen::Matrix3d R = X_VR.linear();
  if (!X_VR.matrix().allFinite() || !(R.transpose() * R).isIdentity(1e-6) || R.determinant() < 0.0) {
    Reject("X_VR has no proper rotation (R^T R = I, det R = +1 expected)");
  }
  if (!needle_direction_R.allFinite() || std::abs(needle_direction_R.norm() - 1.0) > 1e-6) {
    Reject("needle_direction_R must be a unit vector");
  }
  const double pitch = std::asin(std::clamp((R * needle_direction_R).z(), -1.0, 1.0));
  if (pitch < 0.0 || pitch > std::atan(1.0) + 1e-9) {
    Reject("the needle's pitch in V is " + std::to_string(pitch) + " rad; the simulator renders 0 .. pi/4");
  }
  for (int node : axis_nodes) {
    if (node < 1 || node > 127) Reject("axis node " + std::to_string(node) + "; expected 1 .. 127");
  }
  if (axis_nodes[0] == axis_nodes[1] || axis_nodes[1] == axis_nodes[2] || axis_nodes[0] == axis_nodes[2]) {
    Reject("axis_nodes must be three different node ids");
  }
}

nlohmann::json NeedleMountToJson(const NeedleMount& mount) {
  nlohmann::json X = nlohmann::json::array();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) X.push_back(mount.X_VR.matrix()(r, c));
  return {{"X_VR", X},
          {"needle_direction_R",
           {mount.needle_direction_R.x(), mount.needle_direction_R.y(), mount.needle_direction_R.z()}},
          {"axis_nodes", mount.axis_nodes}};
}

NeedleMount NeedleMountFromJson(const nlohmann::json& json) {
  NeedleMount mount;
  if (!json.is_object()) Reject("expected a JSON object with X_VR, needle_direction_R, axis_nodes");
  for (const auto& [key, value] : json.items()) {
    if (key != "X_VR" && key != "needle_direction_R" && key != "axis_nodes") Reject(key + ": unknown key");
  }
  auto numbers = [&](const char* key, std::size_t count) {
    if (!json.contains(key)) Reject(std::string(key) + ": missing");
    const nlohmann::json& v = json.at(key);
    if (!v.is_array() || v.size() != count) {
      Reject(std::string(key) + ": expected an array of " + std::to_string(count) + " numbers");
    }
    std::vector<double> out;
    for (const auto& e : v) {
      if (!e.is_number()) Reject(std::string(key) + ": expected numbers");
      out.push_back(e.get<double>());
    }
    return out;
  };
  const std::vector<double> X = numbers("X_VR", 16);
  Eigen::Matrix4d matrix;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) matrix(r, c) = X[static_cast<std::size_t>(4 * r + c)];
  if (!matrix.row(3).isApprox(Eigen::RowVector4d(0, 0, 0, 1))) Reject("X_VR: last row must be 0 0 0 1");
  mount.X_VR.matrix() = matrix;
  const std::vector<double> d = numbers("needle_direction_R", 3);
  mount.needle_direction_R = {d[0], d[1], d[2]};
  if (json.contains("axis_nodes")) {
    const std::vector<double> nodes = numbers("axis_nodes", 3);
    for (std::size_t a = 0; a < 3; ++a) {
      // Checked before the cast: a double outside int's range is undefined behaviour, and 1.9 is no node.
      if (!(nodes[a] >= 1.0 && nodes[a] <= 127.0) || std::floor(nodes[a]) != nodes[a]) {
        Reject("axis_nodes: " + nlohmann::json(nodes[a]).dump() +
               " is not a node id; expected whole numbers 1 .. 127");
      }
      mount.axis_nodes[a] = static_cast<int>(nodes[a]);
    }
  }
  mount.Validate();
  return mount;
}

}  // namespace ioct::sim
