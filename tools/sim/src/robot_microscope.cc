#include "ioct/sim/robot_microscope.h"

#include <cmath>
#include <fstream>
#include <stdexcept>
#include <thread>

#include "ioct/sim/renderer.h"
#include "ioct/sim/tissue_model.h"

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
    for (int a = 0; a < 3; ++a) mount.axis_nodes[static_cast<std::size_t>(a)] = static_cast<int>(nodes[a]);
  }
  mount.Validate();
  return mount;
}

bool ReadRobotTruth(const std::string& path, const std::array<int, 3>& axis_nodes, Eigen::Vector3d* p_R_um,
                    std::string* message) {
  std::ifstream in(path);
  if (!in) {
    *message = "cannot open the robot truth file " + path;
    return false;
  }
  const nlohmann::json truth = nlohmann::json::parse(in, nullptr, false);
  if (truth.is_discarded() || !truth.contains("joints") || !truth["joints"].is_array()) {
    *message = path + ": not a drive simulator truth file (expected {\"joints\": [...]})";
    return false;
  }
  for (std::size_t axis = 0; axis < 3; ++axis) {
    bool found = false;
    for (const auto& joint : truth["joints"]) {
      if (joint.value("node_id", -1) != axis_nodes[axis]) continue;
      const auto position = joint.find("true_position_um");
      if (position == joint.end() || !position->is_number()) break;
      (*p_R_um)[static_cast<Eigen::Index>(axis)] = position->get<double>();
      found = true;
      break;
    }
    if (!found) {
      *message = path + ": no true_position_um for node " + std::to_string(axis_nodes[axis]) + " (axis " +
                 "xyz"[axis] + ")";
      return false;
    }
  }
  return true;
}

void PlaceNeedle(const NeedleMount& mount, const Eigen::Vector3d& p_R_true_um, SceneParameters* scene) {
  const Eigen::Vector3d tip = mount.X_VR * p_R_true_um;
  const Eigen::Vector3d d = mount.X_VR.linear() * mount.needle_direction_R;
  scene->needle.p_VN_um = tip;
  scene->needle.theta_z_rad = std::atan2(d.x(), d.y());
  scene->needle.theta_y_rad = std::asin(std::clamp(d.z(), -1.0, 1.0));
  if (scene->retina.present) {
    const TissueModel model(*scene);
    scene->needle.punctured = tip.z() > model.UndeformedIlmUm(tip.x(), tip.y()) + 5.0;
  }
}

void RobotMicroscopeOptions::Validate() const {
  stream.Validate();
  if (truth_file.empty()) throw std::invalid_argument("RobotMicroscopeOptions: truth_file is required");
  if (idle_period.count() < 1) throw std::invalid_argument("RobotMicroscopeOptions: idle_period must be > 0");
  if (truth_timeout.count() < 1) {
    throw std::invalid_argument("RobotMicroscopeOptions: truth_timeout must be > 0");
  }
}

proto::LinkStatus RunRobotMicroscope(const SceneParameters& scene, const NeedleMount& mount,
                                     const RobotMicroscopeOptions& options, const std::atomic<bool>& stop,
                                     StreamSummary* summary) {
  options.Validate();
  mount.Validate();
  scene.Validate();
  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now();
  *summary = {};
  proto::LinkResult<proto::Connection> connected = ConnectAsMicroscope(options.stream);
  if (!connected.ok()) return connected.status();
  proto::Connection& connection = connected.value();

  host::Volume volume;
  RenderOptions render_options;
  render_options.threads = options.stream.render_threads;
  Eigen::Vector3d last_tip = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  auto last_volume = Clock::now() - options.idle_period;
  auto truth_ok_since = Clock::now();
  std::string why;
  for (int v = 0; !stop.load() && v < options.stream.volume_count;) {
    Eigen::Vector3d p_R;
    const auto sampled = Clock::now();
    if (!ReadRobotTruth(options.truth_file, mount.axis_nodes, &p_R, &why)) {
      if (sampled - truth_ok_since > options.truth_timeout) return {proto::LinkCode::kInvalid, why};
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
      continue;
    }
    truth_ok_since = sampled;
    const bool moved = !((p_R - last_tip).norm() < 0.01);
    if (!moved && sampled - last_volume < options.idle_period) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
      continue;
    }
    last_tip = p_R;
    last_volume = sampled;
    SceneParameters volume_scene = scene;
    volume_scene.seed = scene.seed + static_cast<std::uint64_t>(v);
    PlaceNeedle(mount, p_R, &volume_scene);
    GroundTruth truth;
    RenderVolume(volume_scene, &volume, &truth, render_options);
    const std::vector<int> dropped =
        StreamDroppedBScans(scene.seed, v, scene.geometry.bscan_count, options.stream.drop_bscan_fraction);
    const std::int64_t acquired_ns =
        std::chrono::duration_cast<std::chrono::nanoseconds>(sampled.time_since_epoch()).count();
    const proto::LinkStatus status =
        SendVolume(volume, static_cast<std::uint64_t>(v) + 1, dropped, Clock::now(), acquired_ns,
                   options.stream, &connection, &summary->bscans_sent);
    if (!status.ok()) return status;
    summary->dropped_bscans.push_back(dropped);
    ++summary->volumes_sent;
    ++v;
  }
  summary->seconds = std::chrono::duration<double>(Clock::now() - start).count();
  return proto::LinkStatus::Ok();
}

}  // namespace ioct::sim
