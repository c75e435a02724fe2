#include "ioct/host/service/hostd_config.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "ioct/host/intensity_bscan_classifier.h"
#include "ioct/host/service/igtl_bridge.h"
#include "ioct/proto/connection.h"

namespace ioct::host::service {
namespace {

using nlohmann::json;

// One JSON object of the config with its dotted name; every key read is remembered so that Finish() can
// refuse the ones nobody asked for.
class Section {
 public:
  Section(const json& object, std::string name) : object_(object), name_(std::move(name)) {
    if (!object_.is_object()) Fail(name_.empty() ? "the document" : name_, object_, "a JSON object");
  }

  bool Has(const std::string& key) {
    if (std::find(known_.begin(), known_.end(), key) == known_.end()) known_.push_back(key);
    return object_.contains(key) && !object_[key].is_null();
  }

  std::string Key(const std::string& key) const { return name_.empty() ? key : name_ + "." + key; }

  [[noreturn]] static void Fail(const std::string& key, const json& value, const std::string& accepted) {
    throw std::invalid_argument(key + ": " + value.dump() + " is not accepted; accepted: " + accepted);
  }

  std::string Text(const std::string& key, const std::string& fallback, bool allow_empty = false) {
    if (!Has(key)) return fallback;
    const json& value = object_[key];
    if (!value.is_string() || (!allow_empty && value.get<std::string>().empty()))
      Fail(Key(key), value, allow_empty ? "a string" : "a non-empty string");
    return value.get<std::string>();
  }

  // A number in (low, high] (low_open) or [low, high].
  double Number(const std::string& key, double fallback, double low, double high, bool low_open) {
    if (!Has(key)) return fallback;
    const json& value = object_[key];
    const bool in_range = value.is_number() && std::isfinite(value.get<double>()) &&
                          (low_open ? value.get<double>() > low : value.get<double>() >= low) &&
                          value.get<double>() <= high;
    if (!in_range) {
      std::ostringstream accepted;
      accepted << "a number in " << (low_open ? "(" : "[") << low << ", " << high << "]";
      Fail(Key(key), value, accepted.str());
    }
    return value.get<double>();
  }

  int Integer(const std::string& key, int fallback, int low, int high) {
    if (!Has(key)) return fallback;
    const json& value = object_[key];
    if (!value.is_number_integer() || value.get<long long>() < low || value.get<long long>() > high)
      Fail(Key(key), value, "an integer in [" + std::to_string(low) + ", " + std::to_string(high) + "]");
    return static_cast<int>(value.get<long long>());
  }

  // A duration in whole milliseconds, an integer in [low_ms, high_ms]; the key's name ends in _ms.
  std::chrono::milliseconds Milliseconds(const std::string& key, std::chrono::milliseconds fallback,
                                         int low_ms, int high_ms) {
    return std::chrono::milliseconds(Integer(key, static_cast<int>(fallback.count()), low_ms, high_ms));
  }

  bool Boolean(const std::string& key, bool fallback) {
    if (!Has(key)) return fallback;
    const json& value = object_[key];
    if (!value.is_boolean()) Fail(Key(key), value, "true or false");
    return value.get<bool>();
  }

  // One of `choices` (strings).
  std::string Choice(const std::string& key, const std::string& fallback,
                     std::initializer_list<const char*> choices) {
    if (!Has(key)) return fallback;
    const json& value = object_[key];
    std::string accepted;
    for (const char* choice : choices) {
      if (value.is_string() && value.get<std::string>() == choice) return choice;
      accepted += (accepted.empty() ? "" : " or ") + std::string("\"") + choice + "\"";
    }
    Fail(Key(key), value, accepted);
  }

  // An endpoint string ("tcp:HOST:PORT" or "unix:PATH"), checked by the link's own parser.
  std::string EndpointText(const std::string& key, const std::string& fallback) {
    if (!Has(key) && fallback.empty()) return "";
    const std::string text = Text(key, fallback);
    const auto parsed = ioct::proto::Endpoint::Parse(text);
    if (!parsed.ok())
      Fail(Key(key), json(text), "\"tcp:HOST:PORT\" or \"unix:PATH\" (" + parsed.status().message() + ")");
    return text;
  }

  // A nested object; `present` false when the key is absent or null.
  Section Child(const std::string& key) {
    Has(key);
    return Section(object_.contains(key) && !object_[key].is_null() ? object_[key] : kEmpty, Key(key));
  }

  // Refuses keys that were never asked for, naming them and the accepted ones.
  void Finish() const {
    for (const auto& [key, value] : object_.items()) {
      if (std::find(known_.begin(), known_.end(), key) != known_.end()) continue;
      std::string accepted;
      for (const std::string& k : known_) accepted += (accepted.empty() ? "" : ", ") + k;
      throw std::invalid_argument(Key(key) + ": unknown key; accepted in " +
                                  (name_.empty() ? "the document" : name_) + ": " + accepted);
    }
  }

  const json& object() const { return object_; }

 private:
  static inline const json kEmpty = json::object();
  const json& object_;
  std::string name_;
  std::vector<std::string> known_;
};

std::string Resolve(const std::string& path, const std::string& base_directory) {
  if (path.empty() || base_directory.empty() || path == kClassicalBScanModel) return path;
  const std::filesystem::path p(path);
  return p.is_absolute() ? path : (std::filesystem::path(base_directory) / p).lexically_normal().string();
}

MicroscopeConfig ParseMicroscope(Section section) {
  MicroscopeConfig config;
  config.endpoint = section.EndpointText("endpoint", "");
  if (config.endpoint.empty()) Section::Fail(section.Key("endpoint"), json(nullptr), "an endpoint string");
  config.volume_timeout = section.Milliseconds("volume_timeout_ms", config.volume_timeout, 10, 600000);
  config.assembly_timeout = section.Milliseconds("assembly_timeout_ms", config.assembly_timeout, 10, 600000);
  section.Finish();
  return config;
}

ControllerConfig ParseController(Section section) {
  ControllerConfig config;
  config.endpoint = section.EndpointText("endpoint", "");
  if (config.endpoint.empty()) Section::Fail(section.Key("endpoint"), json(nullptr), "an endpoint string");
  config.connect_timeout = section.Milliseconds("connect_timeout_ms", config.connect_timeout, 1, 60000);
  config.motion_timeout = section.Milliseconds("motion_timeout_ms", config.motion_timeout, 1000, 3600000);
  section.Finish();
  return config;
}

NavigationConfig ParseNavigation(Section section) {
  NavigationConfig config;
  config.refraction.index_above_ilm =
      section.Number("refraction_index_above_ilm", config.refraction.index_above_ilm, 1.0, 3.0, false);
  config.refraction.index_tissue =
      section.Number("refraction_index_tissue", config.refraction.index_tissue, 1.0, 3.0, false);
  config.require_subretinal_target =
      section.Boolean("require_subretinal_target", config.require_subretinal_target);
  config.correction_threshold_um =
      section.Number("correction_threshold_um", config.correction_threshold_um, 0.0, 1000.0, false);
  config.staged = section.Boolean("staged", config.staged);
  config.stop_before_contact = section.Boolean("stop_before_contact", config.stop_before_contact);
  config.fuse_odometry = section.Boolean("fuse_odometry", config.fuse_odometry);
  config.volumes_at_rest = section.Integer("volumes_at_rest", config.volumes_at_rest, 1, 9);
  section.Finish();
  return config;
}

ModelsConfig ParseModels(Section section, const std::string& base) {
  ModelsConfig config;
  const std::string engine = section.Choice("engine", "opencv", {"opencv", "libtorch"});
  config.engine = engine == "opencv" ? SegmenterEngine::kOpenCvDnn : SegmenterEngine::kLibTorch;
  const std::string device = section.Choice("device", "cpu", {"cpu", "cuda", "opencl"});
  config.device = device == "cpu"    ? SegmenterDevice::kCpu
                  : device == "cuda" ? SegmenterDevice::kCuda
                                     : SegmenterDevice::kOpenCl;
  config.threads = section.Integer("threads", 2, 1, 64);
  const std::string extension = config.engine == SegmenterEngine::kOpenCvDnn ? ".onnx" : ".pt";
  const std::string models = IOCT_HOST_MODELS_DIR;
  config.projection_model =
      Resolve(section.Text("projection_model", models + "/projection" + extension), base);
  config.bscan_model = Resolve(section.Text("bscan_model", models + "/bscan" + extension), base);
  config.fit_tip_in_volume = section.Boolean("fit_tip_in_volume", true);
  section.Finish();
  return config;
}

RegistrationConfig ParseRegistration(Section section) {
  RegistrationConfig config;
  section.Choice("method", "online", {"online"});
  if (section.Has("tip_offset_N_um")) {
    const json& value = section.object()["tip_offset_N_um"];
    constexpr double kMaxOffsetUm = 5000.0;
    bool ok = value.is_array() && value.size() == 3;
    for (std::size_t n = 0; ok && n < 3; ++n)
      ok = value[n].is_number() && std::isfinite(value[n].get<double>()) &&
           std::abs(value[n].get<double>()) <= kMaxOffsetUm;
    if (!ok) Section::Fail(section.Key("tip_offset_N_um"), value, "[x, y, z] in um, each in [-5000, 5000]");
    config.tip_offset_N_um = {value[0].get<double>(), value[1].get<double>(), value[2].get<double>()};
  }
  section.Finish();
  return config;
}

ApprovalConfig ParseApproval(Section section, const std::string& base) {
  ApprovalConfig config;
  config.key_file = Resolve(section.Text("key_file", "", true), base);  // "": none (no controller)
  config.validity = section.Milliseconds("validity_ms", config.validity, 100, 60000);
  section.Finish();
  return config;
}

OperatorConfig ParseOperator(Section section) {
  OperatorConfig config;
  config.listen = section.EndpointText("listen", config.listen);
  config.max_clients = section.Integer("max_clients", config.max_clients, 1, 64);
  config.state_period = section.Milliseconds("state_period_ms", config.state_period, 10, 60000);
  config.target_timeout = section.Milliseconds("target_timeout_ms", config.target_timeout, 1000, 86400000);
  config.approval_timeout =
      section.Milliseconds("approval_timeout_ms", config.approval_timeout, 1000, 86400000);
  section.Finish();
  return config;
}

ReplayConfig ParseReplay(Section section, const std::string& base) {
  ReplayConfig config;
  config.path = Resolve(section.Text("path", ""), base);
  if (config.path.empty()) Section::Fail(section.Key("path"), json(nullptr), "a file or directory path");
  config.rate_hz = section.Number("rate_hz", config.rate_hz, 0.0, 1000.0, true);
  config.once = section.Boolean("once", false);
  section.Finish();
  return config;
}

IgtlConfig ParseIgtl(Section section) {
  IgtlConfig config;
  config.listen = section.EndpointText("listen", "");
  const auto parsed = ioct::proto::Endpoint::Parse(config.listen);
  if (config.listen.empty() || !parsed.ok() || parsed.value().kind != ioct::proto::Endpoint::Kind::kTcp)
    Section::Fail(section.Key("listen"), config.listen.empty() ? json(nullptr) : json(config.listen),
                  "\"tcp:HOST:PORT\" (3D Slicer connects over TCP)");
  config.max_clients = section.Integer("max_clients", config.max_clients, 1, 64);
  config.image_downsample = section.Integer("image_downsample", config.image_downsample, 1, 16);
  config.send_queue_mib = section.Integer("send_queue_mib", config.send_queue_mib, 1, 16384);
  if (section.Has("string_commands")) {
    const json& value = section.object()["string_commands"];
    const std::string accepted =
        "an array of \"abort\", \"reject_plan\", \"approve_plan\" (each at most once)";
    if (!value.is_array()) Section::Fail(section.Key("string_commands"), value, accepted);
    for (const json& item : value) {
      const bool known =
          item.is_string() &&
          std::find_if(std::begin(igtl::kStringCommands), std::end(igtl::kStringCommands),
                       [&](const char* c) { return item == c; }) != std::end(igtl::kStringCommands);
      if (!known || std::find(config.string_commands.begin(), config.string_commands.end(),
                              item.get<std::string>()) != config.string_commands.end())
        Section::Fail(section.Key("string_commands"), value, accepted);
      config.string_commands.push_back(item.get<std::string>());
    }
  }
  section.Finish();
  return config;
}

}  // namespace

SegmenterOptions ModelsConfig::ProjectionOptions() const {
  SegmenterOptions options;
  options.model_path = projection_model;
  options.engine = engine;
  options.device = device;
  options.threads = threads;
  return options;
}

SegmenterOptions ModelsConfig::BScanOptions() const {
  SegmenterOptions options = ProjectionOptions();
  options.model_path = bscan_model;
  return options;
}

void HostdConfig::Validate() const {
  if (microscope && replay)
    throw std::invalid_argument("microscope and replay: both set; accepted: one volume source");
  if (!microscope && !replay)
    throw std::invalid_argument(
        "microscope, replay: neither set; accepted: microscope.endpoint or replay.path "
        "(or --replay PATH)");
  if (controller && approval.key_file.empty())
    throw std::invalid_argument(
        "approval.key_file: missing; accepted: the key file shared with the controller "
        "(required with controller.endpoint)");
}

HostdConfig ParseHostdConfig(const nlohmann::json& document, const std::string& base_directory) {
  Section root(document, "");
  HostdConfig config;
  if (root.Has("microscope")) config.microscope = ParseMicroscope(root.Child("microscope"));
  if (root.Has("controller")) config.controller = ParseController(root.Child("controller"));
  config.models = ParseModels(root.Child("models"), base_directory);
  config.navigation = ParseNavigation(root.Child("navigation"));
  config.registration = ParseRegistration(root.Child("registration"));
  config.approval = ParseApproval(root.Child("approval"), base_directory);
  config.operator_api = ParseOperator(root.Child("operator"));
  if (root.Has("replay")) config.replay = ParseReplay(root.Child("replay"), base_directory);
  if (root.Has("igtl")) config.igtl = ParseIgtl(root.Child("igtl"));
  {
    Section log = root.Child("log");
    config.log.file = Resolve(log.Text("file", "", true), base_directory);
    log.Finish();
  }
  root.Finish();
  return config;
}

HostdConfig LoadHostdConfig(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::invalid_argument("config " + path + ": cannot open for reading");
  json document;
  try {
    document = json::parse(in);
  } catch (const json::exception& error) {  // parse_error, and out_of_range for a number like 1e999
    throw std::invalid_argument("config " + path + ": not valid JSON: " + error.what());
  }
  try {
    return ParseHostdConfig(document, std::filesystem::path(path).parent_path().string());
  } catch (const std::invalid_argument& error) {
    throw std::invalid_argument("config " + path + ": " + error.what());
  }
}

}  // namespace ioct::host::service
