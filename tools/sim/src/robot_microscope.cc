#include "ioct/sim/robot_microscope.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <stdexcept>
#include <thread>

#include "ioct/sim/renderer.h"
#include "ioct/sim/tissue_model.h"

namespace ioct::sim {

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
