#include "ioct/firmware/controller_config.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <stdexcept>

#include "ioct/firmware/bus_load.h"
#include "ioct/proto/check.h"

namespace ioct::firmware {
namespace {

using nlohmann::json;

std::string Num(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

[[noreturn]] void Refuse(const std::string& message) {
  throw std::invalid_argument("ControllerConfig::Validate: " + message);
}

void CheckRange(const std::string& key, double value, double low, double high, bool low_open) {
  const bool ok = std::isfinite(value) && (low_open ? value > low : value >= low) && value <= high;
  if (!ok)
    Refuse(key + " = " + Num(value) + "; accepted " + (low_open ? "(" : "[") + Num(low) + ", " + Num(high) +
           "]");
}

const char* kPhaseKeys[kMovingPhaseCount] = {"FREE_SPACE", "APPROACH", "INSERTION", "RETRACT"};

Axis ParseAxis(const std::string& text, const std::string& key) {
  if (text == "x") return Axis::kX;
  if (text == "y") return Axis::kY;
  if (text == "z") return Axis::kZ;
  if (text == "roll" || text == "tilt") {
    throw std::invalid_argument(key + " = \"" + text +
                                "\": roll/tilt joints are configured off in this build; accepted x, y, z");
  }
  throw std::invalid_argument(key + " = \"" + text + "\"; accepted \"x\", \"y\", \"z\"");
}

// Typed access that names the key on a type mismatch.
template <typename T>
T Get(const json& object, const std::string& key, const std::string& path) {
  try {
    return object.at(key).get<T>();
  } catch (const json::exception& error) {
    throw std::invalid_argument("ParseControllerConfig: " + path + key + ": " + error.what());
  }
}

Vec3 GetVec3(const json& object, const std::string& key) {
  const json& value = object.at(key);
  if (!value.is_array() || value.size() != 3 || !value[0].is_number() || !value[1].is_number() ||
      !value[2].is_number()) {
    throw std::invalid_argument("ParseControllerConfig: " + key + " must be an array of 3 numbers (um)");
  }
  return {value[0].get<double>(), value[1].get<double>(), value[2].get<double>()};
}

void RefuseUnknownKeys(const json& object, const std::set<std::string>& known, const std::string& where) {
  for (const auto& item : object.items()) {
    if (!known.contains(item.key())) {
      std::string accepted;
      for (const std::string& key : known) accepted += (accepted.empty() ? "" : ", ") + key;
      throw std::invalid_argument("ParseControllerConfig: unknown key '" + where + item.key() +
                                  "'; accepted keys: " + accepted);
    }
  }
}

}  // namespace

void ControllerConfig::Validate() const {
  if (joints.size() != 3) {
    Refuse("joints has " + std::to_string(joints.size()) +
           " entries; accepted exactly 3 (one per axis x, y, z)");
  }
  std::set<int> axes;
  std::set<int> nodes;
  for (std::size_t i = 0; i < joints.size(); ++i) {
    const JointConfig& joint = joints[i];
    const std::string key = "joints[" + std::to_string(i) + "].";
    if (!axes.insert(static_cast<int>(joint.axis)).second)
      Refuse(key + "axis repeats an axis; each of x, y, z once");
    if (joint.node_id < 1 || joint.node_id > 127) {
      Refuse(key + "node_id = " + std::to_string(joint.node_id) + "; accepted [1, 127]");
    }
    if (!nodes.insert(joint.node_id).second)
      Refuse(key + "node_id = " + std::to_string(joint.node_id) + " repeats");
    const double magnitude = std::abs(joint.counts_per_um);
    if (!std::isfinite(joint.counts_per_um) || magnitude < 1e-6 || magnitude > 1e6) {
      Refuse(key + "counts_per_um = " + Num(joint.counts_per_um) + "; accepted |value| in [1e-06, 1e+06]");
    }
    CheckRange(key + "min_position_um", joint.min_position_um, -1e6, 1e6, false);
    CheckRange(key + "max_position_um", joint.max_position_um, -1e6, 1e6, false);
    if (joint.min_position_um >= joint.max_position_um) {
      Refuse(key + "min_position_um = " + Num(joint.min_position_um) +
             " must be < max_position_um = " + Num(joint.max_position_um));
    }
  }
  const char* axis_names[3] = {"x", "y", "z"};
  for (int a = 0; a < 3; ++a) {
    CheckRange(std::string("tip_offset_R_um.") + axis_names[a], tip_offset_R_um[a], -1e6, 1e6, false);
    CheckRange(std::string("workspace_min_R_um.") + axis_names[a], workspace_min_R_um[a], -1e6, 1e6, false);
    CheckRange(std::string("workspace_max_R_um.") + axis_names[a], workspace_max_R_um[a], -1e6, 1e6, false);
    if (workspace_min_R_um[a] >= workspace_max_R_um[a]) {
      Refuse(std::string("workspace_min_R_um.") + axis_names[a] + " = " + Num(workspace_min_R_um[a]) +
             " must be < workspace_max_R_um." + axis_names[a] + " = " + Num(workspace_max_R_um[a]));
    }
  }
  for (std::size_t p = 0; p < kMovingPhaseCount; ++p) {
    const std::string key = std::string("phase_limits.") + kPhaseKeys[p] + ".";
    CheckRange(key + "max_speed_um_per_s", phase_limits[p].max_speed_um_per_s, 0.0, 1e5, true);
    CheckRange(key + "max_accel_um_per_s2", phase_limits[p].max_accel_um_per_s2, 0.0, 1e7, true);
  }
  CheckRange("max_contact_speed_um_per_s", max_contact_speed_um_per_s, 0.0, 1e4, true);
  CheckRange("period_us", static_cast<double>(period.count()), 250, 100'000, false);
  const std::uint32_t bitrates[] = {125'000, 250'000, 500'000, 800'000, 1'000'000};
  bool bitrate_ok = false;
  for (std::uint32_t b : bitrates) bitrate_ok = bitrate_ok || b == can_bitrate_bit_per_s;
  if (!bitrate_ok) {
    Refuse("can_bitrate_bit_per_s = " + std::to_string(can_bitrate_bit_per_s) +
           "; accepted 125000, 250000, 500000, 800000, 1000000");
  }
  CheckRange("heartbeat_timeout_ms", static_cast<double>(heartbeat_timeout.count()), 10, 10'000, false);
  if (std::chrono::microseconds(heartbeat_timeout) < 3 * period) {
    Refuse("heartbeat_timeout_ms = " + std::to_string(heartbeat_timeout.count()) +
           " must be at least 3 cycle periods (" + std::to_string(3 * period.count()) + " us)");
  }
  CheckRange("following_error_limit_um", following_error_limit_um, 0.0, 10'000.0, true);
  CheckRange("plan_start_tolerance_um", plan_start_tolerance_um, 0.0, 1000.0, true);
  CheckRange("stop_decel_um_per_s2", stop_decel_um_per_s2, 0.0, 1e7, true);
  CheckRange("state_period_ms", static_cast<double>(state_period.count()), 5, 1000, false);
  if (std::chrono::microseconds(state_period) < period) {
    Refuse("state_period_ms = " + std::to_string(state_period.count()) +
           " is shorter than period_us = " + std::to_string(period.count()));
  }
  CheckRange("drive_heartbeat_period_ms", static_cast<double>(drive_heartbeat_period.count()), 10, 1000,
             false);
  CheckRange("controller_node_id", controller_node_id, 1, 127, false);
  if (nodes.contains(controller_node_id)) {
    Refuse("controller_node_id = " + std::to_string(controller_node_id) +
           " is also a joint's node_id; the controller needs a node id of its own");
  }
  CheckRange("controller_heartbeat_period_ms", static_cast<double>(controller_heartbeat_period.count()), 1,
             1000, false);
  if (std::chrono::microseconds(controller_heartbeat_period) < period) {
    Refuse("controller_heartbeat_period_ms = " + std::to_string(controller_heartbeat_period.count()) +
           " is shorter than period_us = " + std::to_string(period.count()) +
           " (the cyclic loop sends the heartbeat)");
  }
  CheckRange("drive_supervision_timeout_ms", static_cast<double>(drive_supervision_timeout.count()),
             static_cast<double>(3 * controller_heartbeat_period.count()), 10'000, false);
  if (drive_rpdo_timeout.count() != 0) {
    // The RPDOs go out once per cycle: the deadline must leave room for two late or lost ones.
    const auto three_cycles_ms = (3 * period.count() + 999) / 1000;
    if (drive_rpdo_timeout.count() < three_cycles_ms || drive_rpdo_timeout.count() > 10'000) {
      Refuse("drive_rpdo_timeout_ms = " + std::to_string(drive_rpdo_timeout.count()) + "; accepted 0 (not " +
             "configured) or [" + std::to_string(three_cycles_ms) + ", 10000] (at least 3 cycle periods)");
    }
  }
  CheckRange("tpdo_timeout_cycles", tpdo_timeout_cycles, 2, 100, false);
  CheckRange("fault_reset_timeout_ms", static_cast<double>(fault_reset_timeout.count()), 10, 10'000, false);
  CheckRange("max_approval_validity_ms", static_cast<double>(max_approval_validity.count()), 100, 600'000,
             false);
  CheckRange("session_idle_timeout_ms", static_cast<double>(session_idle_timeout.count()), 100, 60'000, false);
  if (session_idle_timeout < heartbeat_timeout) {
    Refuse("session_idle_timeout_ms = " + std::to_string(session_idle_timeout.count()) +
           " is shorter than heartbeat_timeout_ms = " + std::to_string(heartbeat_timeout.count()));
  }
  CheckRange("safety_io_max_age_ms", static_cast<double>(safety_io_max_age.count()), 20, 500, false);
  if (std::chrono::microseconds(safety_io_max_age) < 2 * period) {
    Refuse("safety_io_max_age_ms = " + std::to_string(safety_io_max_age.count()) +
           " must be at least 2 cycle periods (" + std::to_string(2 * period.count()) + " us)");
  }

  const BusLoad load = ComputeBusLoad({.joint_count = static_cast<int>(joints.size()),
                                       .period = period,
                                       .bitrate_bit_per_s = can_bitrate_bit_per_s,
                                       .drive_heartbeat_period = drive_heartbeat_period,
                                       .controller_heartbeat_period = controller_heartbeat_period});
  if (load.load > kMaxBusLoad) {
    Refuse("bus load " + Num(100.0 * load.load) + " % (" + std::to_string(load.frames_per_cycle) +
           " frames, " + std::to_string(load.bits_per_cycle) + " bits per cycle of period_us = " +
           std::to_string(period.count()) + " at " + std::to_string(can_bitrate_bit_per_s) +
           " bit/s) exceeds the accepted 70 %; lengthen period_us or raise can_bitrate_bit_per_s");
  }
}

const PhaseLimits& ControllerConfig::Limits(Phase phase) const {
  IOCT_CHECK(phase != Phase::kHold, "HOLD has no motion limits");
  return phase_limits[PhaseIndex(phase)];
}

void ControllerConfig::TipToJoints(const Vec3& p_R_um, double* q_um) const {
  for (std::size_t i = 0; i < joints.size(); ++i) {
    const int a = static_cast<int>(joints[i].axis);
    q_um[i] = p_R_um[a] - tip_offset_R_um[a];
  }
}

Vec3 ControllerConfig::JointsToTip(const double* q_um) const {
  Vec3 p_R_um = tip_offset_R_um;
  for (std::size_t i = 0; i < joints.size(); ++i) p_R_um[static_cast<int>(joints[i].axis)] += q_um[i];
  return p_R_um;
}

ControllerConfig DefaultControllerConfig() {
  ControllerConfig config;
  const char* names[3] = {"x", "y", "z"};
  for (int i = 0; i < 3; ++i) {
    JointConfig joint;
    joint.name = names[i];
    joint.axis = static_cast<Axis>(i);
    joint.node_id = static_cast<std::uint8_t>(i + 1);
    config.joints.push_back(joint);
  }
  config.phase_limits[PhaseIndex(Phase::kFreeSpace)] = {2000.0, 10'000.0};
  config.phase_limits[PhaseIndex(Phase::kApproach)] = {500.0, 5000.0};
  config.phase_limits[PhaseIndex(Phase::kInsertion)] = {200.0, 2000.0};
  config.phase_limits[PhaseIndex(Phase::kRetract)] = {1000.0, 5000.0};
  return config;
}

ControllerConfig ParseControllerConfig(const std::string& json_text) {
  json root;
  try {
    root = json::parse(json_text);
  } catch (const json::exception& error) {  // parse_error, and out_of_range for a number beyond double
    throw std::invalid_argument(std::string("ParseControllerConfig: not valid JSON: ") + error.what());
  }
  if (!root.is_object())
    throw std::invalid_argument("ParseControllerConfig: the top level must be an object");
  RefuseUnknownKeys(
      root,
      {"joints", "tip_offset_R_um", "workspace_min_R_um", "workspace_max_R_um", "phase_limits",
       "max_contact_speed_um_per_s", "period_us", "can_bitrate_bit_per_s", "heartbeat_timeout_ms",
       "following_error_limit_um", "plan_start_tolerance_um", "stop_decel_um_per_s2", "state_period_ms",
       "drive_heartbeat_period_ms", "controller_node_id", "controller_heartbeat_period_ms",
       "drive_supervision_timeout_ms", "drive_rpdo_timeout_ms", "tpdo_timeout_cycles",
       "fault_reset_timeout_ms", "max_approval_validity_ms", "session_idle_timeout_ms",
       "safety_io_max_age_ms", "approval_key_file"},
      "");
  ControllerConfig config = DefaultControllerConfig();
  if (root.contains("joints")) {
    const json& joints = root.at("joints");
    if (!joints.is_array()) throw std::invalid_argument("ParseControllerConfig: joints must be an array");
    config.joints.clear();
    for (std::size_t i = 0; i < joints.size(); ++i) {
      const std::string path = "joints[" + std::to_string(i) + "].";
      const json& item = joints[i];
      RefuseUnknownKeys(
          item, {"name", "axis", "node_id", "counts_per_um", "min_position_um", "max_position_um"}, path);
      JointConfig joint;
      joint.axis = ParseAxis(Get<std::string>(item, "axis", path), path + "axis");
      joint.name =
          item.contains("name") ? Get<std::string>(item, "name", path) : Get<std::string>(item, "axis", path);
      const int node_id = Get<int>(item, "node_id", path);
      if (node_id < 1 || node_id > 127) {
        throw std::invalid_argument("ParseControllerConfig: " + path +
                                    "node_id = " + std::to_string(node_id) + "; accepted [1, 127]");
      }
      joint.node_id = static_cast<std::uint8_t>(node_id);
      joint.counts_per_um = Get<double>(item, "counts_per_um", path);
      joint.min_position_um = Get<double>(item, "min_position_um", path);
      joint.max_position_um = Get<double>(item, "max_position_um", path);
      config.joints.push_back(joint);
    }
  }
  if (root.contains("tip_offset_R_um")) config.tip_offset_R_um = GetVec3(root, "tip_offset_R_um");
  if (root.contains("workspace_min_R_um")) config.workspace_min_R_um = GetVec3(root, "workspace_min_R_um");
  if (root.contains("workspace_max_R_um")) config.workspace_max_R_um = GetVec3(root, "workspace_max_R_um");
  if (root.contains("phase_limits")) {
    const json& limits = root.at("phase_limits");
    RefuseUnknownKeys(limits, {"FREE_SPACE", "APPROACH", "INSERTION", "RETRACT"}, "phase_limits.");
    for (std::size_t p = 0; p < kMovingPhaseCount; ++p) {
      if (!limits.contains(kPhaseKeys[p])) continue;
      const std::string path = std::string("phase_limits.") + kPhaseKeys[p] + ".";
      const json& item = limits.at(kPhaseKeys[p]);
      RefuseUnknownKeys(item, {"max_speed_um_per_s", "max_accel_um_per_s2"}, path);
      config.phase_limits[p].max_speed_um_per_s = Get<double>(item, "max_speed_um_per_s", path);
      config.phase_limits[p].max_accel_um_per_s2 = Get<double>(item, "max_accel_um_per_s2", path);
    }
  }
  auto number = [&](const char* key, auto& field) {
    if (root.contains(key)) field = Get<std::remove_reference_t<decltype(field)>>(root, key, "");
  };
  number("max_contact_speed_um_per_s", config.max_contact_speed_um_per_s);
  number("can_bitrate_bit_per_s", config.can_bitrate_bit_per_s);
  number("following_error_limit_um", config.following_error_limit_um);
  number("plan_start_tolerance_um", config.plan_start_tolerance_um);
  number("stop_decel_um_per_s2", config.stop_decel_um_per_s2);
  number("tpdo_timeout_cycles", config.tpdo_timeout_cycles);
  if (root.contains("controller_node_id")) {
    const int node_id = Get<int>(root, "controller_node_id", "");
    if (node_id < 1 || node_id > 127) {
      throw std::invalid_argument("ParseControllerConfig: controller_node_id = " + std::to_string(node_id) +
                                  "; accepted [1, 127]");
    }
    config.controller_node_id = static_cast<std::uint8_t>(node_id);
  }
  if (root.contains("period_us"))
    config.period = std::chrono::microseconds(Get<std::int64_t>(root, "period_us", ""));
  auto milliseconds = [&](const char* key, std::chrono::milliseconds& out) {
    if (root.contains(key)) out = std::chrono::milliseconds(Get<std::int64_t>(root, key, ""));
  };
  milliseconds("heartbeat_timeout_ms", config.heartbeat_timeout);
  milliseconds("state_period_ms", config.state_period);
  milliseconds("drive_heartbeat_period_ms", config.drive_heartbeat_period);
  milliseconds("controller_heartbeat_period_ms", config.controller_heartbeat_period);
  milliseconds("drive_supervision_timeout_ms", config.drive_supervision_timeout);
  milliseconds("drive_rpdo_timeout_ms", config.drive_rpdo_timeout);
  milliseconds("fault_reset_timeout_ms", config.fault_reset_timeout);
  milliseconds("max_approval_validity_ms", config.max_approval_validity);
  milliseconds("session_idle_timeout_ms", config.session_idle_timeout);
  milliseconds("safety_io_max_age_ms", config.safety_io_max_age);
  if (root.contains("approval_key_file"))
    config.approval_key_file = Get<std::string>(root, "approval_key_file", "");
  config.Validate();
  return config;
}

ControllerConfig LoadControllerConfig(const std::string& path) {
  std::ifstream in(path);
  if (!in)
    throw std::runtime_error("LoadControllerConfig: cannot read the configuration file '" + path + "'");
  std::ostringstream text;
  text << in.rdbuf();
  ControllerConfig config;
  try {
    config = ParseControllerConfig(text.str());
  } catch (const std::invalid_argument& error) {
    throw std::invalid_argument("LoadControllerConfig('" + path + "'): " + error.what());
  }
  if (!config.approval_key_file.empty() && std::filesystem::path(config.approval_key_file).is_relative()) {
    config.approval_key_file =
        (std::filesystem::path(path).parent_path() / config.approval_key_file).lexically_normal().string();
  }
  return config;
}

}  // namespace ioct::firmware
