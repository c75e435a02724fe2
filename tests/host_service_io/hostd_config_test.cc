#include "ioct/host/service/hostd_config.h"

#include <doctest/doctest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

namespace ioct::host::service {
namespace {

using nlohmann::json;

const std::string kExample = std::string(IOCT_SOURCE_DIR) + "/host/service/examples/hostd_replay.json";

// The error ParseHostdConfig gives for `document`, or "" when it accepts it.
std::string ErrorOf(const json& document) {
  try {
    (void)ParseHostdConfig(document, "/base");
  } catch (const std::invalid_argument& error) {
    return error.what();
  }
  return "";
}

TEST_CASE("LoadHostdConfig reads the example config with its paths relative to the config's directory") {
  const HostdConfig config = LoadHostdConfig(kExample);
  const std::string examples = std::filesystem::path(kExample).parent_path().string();
  REQUIRE(config.replay.has_value());
  CHECK(config.replay->path == examples + "/volumes");
  CHECK(config.replay->rate_hz == doctest::Approx(2.0));
  CHECK_FALSE(config.replay->once);
  CHECK(config.models.bscan_model == std::string(IOCT_HOST_MODELS_DIR) + "/bscan.onnx");  // the network
  CHECK(config.models.engine == SegmenterEngine::kOpenCvDnn);
  CHECK(config.models.threads == 2);
  CHECK(config.operator_api.listen == "tcp:127.0.0.1:7320");
  CHECK(config.operator_api.state_period == std::chrono::milliseconds(500));
  CHECK_FALSE(config.microscope.has_value());
  CHECK_FALSE(config.controller.has_value());
  CHECK(config.approval.key_file.empty());
  REQUIRE(config.igtl.has_value());  // the 3D Slicer bridge on OpenIGTLink's usual port (docs/slicer.md)
  CHECK(config.igtl->listen == "tcp:127.0.0.1:18944");
  CHECK(config.igtl->string_commands.empty());
  CHECK_NOTHROW(config.Validate());
}

TEST_CASE("ParseHostdConfig gives the documented defaults for an empty document") {
  const HostdConfig config = ParseHostdConfig(json::object(), "");
  CHECK(config.models.projection_model == std::string(IOCT_HOST_MODELS_DIR) + "/projection.onnx");
  CHECK(config.models.bscan_model == std::string(IOCT_HOST_MODELS_DIR) + "/bscan.onnx");
  CHECK(config.models.fit_tip_in_volume);
  CHECK(config.operator_api.max_clients == 4);
  CHECK(config.registration.tip_offset_N_um.isZero());
  CHECK(config.log.file.empty());
  // No volume source: Validate() says which keys would give one.
  CHECK_THROWS_WITH_AS(config.Validate(), doctest::Contains("microscope.endpoint or replay.path"),
                       std::invalid_argument);
}

TEST_CASE("ParseHostdConfig names the key, the value and the accepted range in each error") {
  struct Case {
    json document;
    std::string expected;
  };
  const Case cases[] = {
      {{{"colour", 1}}, "colour: unknown key; accepted in the document: microscope"},
      {{{"replay", {{"path", "x"}, {"speed", 2}}}},
       "replay.speed: unknown key; accepted in replay: path, rate_hz, once"},
      {{{"replay", {{"path", "x"}, {"rate_hz", -1}}}},
       "replay.rate_hz: -1 is not accepted; accepted: a number in (0, 1000]"},
      {{{"replay", {{"path", "x"}, {"rate_hz", 0}}}}, "replay.rate_hz: 0 is not accepted"},
      {{{"replay", {{"path", "x"}, {"rate_hz", "fast"}}}}, "replay.rate_hz: \"fast\" is not accepted"},
      {{{"replay", {{"path", "x"}, {"once", 1}}}}, "replay.once: 1 is not accepted; accepted: true or false"},
      {{{"replay", {{"rate_hz", 2}}}},
       "replay.path: null is not accepted; accepted: a file or directory path"},
      {{{"replay", {{"path", ""}}}}, "replay.path: \"\" is not accepted; accepted: a non-empty string"},
      {{{"replay", 3}}, "replay: 3 is not accepted; accepted: a JSON object"},
      {{{"microscope", {{"endpoint", "http://x"}}}},
       "microscope.endpoint: \"http://x\" is not accepted; accepted: \"tcp:HOST:PORT\""},
      {{{"microscope", {{"endpoint", "tcp:127.0.0.1:7310"}, {"volume_timeout_ms", 5}}}},
       "microscope.volume_timeout_ms: 5 is not accepted; accepted: an integer in [10, 600000]"},
      {{{"microscope", json::object()}}, "microscope.endpoint: null is not accepted"},
      {{{"controller", {{"endpoint", "tcp:nowhere"}}}},
       "controller.endpoint: \"tcp:nowhere\" is not accepted"},
      {{{"controller", {{"endpoint", "tcp:127.0.0.1:7301"}, {"rate", 1}}}},
       "controller.rate: unknown key; accepted in controller: endpoint"},
      {{{"models", {{"engine", "tensorflow"}}}},
       "models.engine: \"tensorflow\" is not accepted; accepted: \"opencv\" or \"libtorch\""},
      {{{"models", {{"device", "tpu"}}}},
       "models.device: \"tpu\" is not accepted; accepted: \"cpu\" or \"cuda\" or \"opencl\""},
      {{{"models", {{"threads", 0}}}}, "models.threads: 0 is not accepted; accepted: an integer in [1, 64]"},
      {{{"models", {{"threads", 2.5}}}}, "models.threads: 2.5 is not accepted"},
      {{{"models", {{"projection_model", 7}}}},
       "models.projection_model: 7 is not accepted; accepted: a non-empty string"},
      {{{"models", {{"bscan_model", ""}}}}, "models.bscan_model: \"\" is not accepted"},
      {{{"models", {{"fit_tip_in_volume", "yes"}}}},
       "models.fit_tip_in_volume: \"yes\" is not accepted; accepted: true or false"},
      {{{"registration", {{"method", "icp"}}}},
       "registration.method: \"icp\" is not accepted; accepted: \"online\""},
      {{{"registration", {{"tip_offset_N_um", {1, 2}}}}},
       "registration.tip_offset_N_um: [1,2] is not accepted; accepted: [x, y, z] in um, each in [-5000, "
       "5000]"},
      {{{"registration", {{"tip_offset_N_um", {1, 2, 6000}}}}},
       "registration.tip_offset_N_um: [1,2,6000] is not accepted"},
      {{{"approval", {{"key_file", 1}}}}, "approval.key_file: 1 is not accepted; accepted: a string"},
      {{{"approval", {{"key", "ab"}}}}, "approval.key: unknown key; accepted in approval: key_file"},
      {{{"operator", {{"listen", "7320"}}}}, "operator.listen: \"7320\" is not accepted"},
      {{{"operator", {{"max_clients", 65}}}},
       "operator.max_clients: 65 is not accepted; accepted: an integer in [1, 64]"},
      {{{"operator", {{"state_period_ms", 1}}}},
       "operator.state_period_ms: 1 is not accepted; accepted: an integer in [10, 60000]"},
      {{{"controller", {{"endpoint", "tcp:127.0.0.1:7301"}, {"motion_timeout_ms", 10}}}},
       "controller.motion_timeout_ms: 10 is not accepted; accepted: an integer in [1000, 3600000]"},
      {{{"controller", {{"endpoint", "tcp:127.0.0.1:7301"}, {"connect_timeout_ms", 0}}}},
       "controller.connect_timeout_ms: 0 is not accepted; accepted: an integer in [1, 60000]"},
      {{{"approval", {{"validity_ms", 61000}}}},
       "approval.validity_ms: 61000 is not accepted; accepted: an integer in [100, 60000]"},
      {{{"operator", {{"target_timeout_ms", 10}}}},
       "operator.target_timeout_ms: 10 is not accepted; accepted: an integer in [1000, 86400000]"},
      {{{"operator", {{"approval_timeout_ms", "1s"}}}},
       "operator.approval_timeout_ms: \"1s\" is not accepted; accepted: an integer in [1000, 86400000]"},
      {{{"navigation", {{"refraction_index_tissue", 0.5}}}},
       "navigation.refraction_index_tissue: 0.5 is not accepted; accepted: a number in [1, 3]"},
      {{{"navigation", {{"volumes_at_rest", 10}}}},
       "navigation.volumes_at_rest: 10 is not accepted; accepted: an integer in [1, 9]"},
      {{{"navigation", {{"correction_threshold_um", -1}}}},
       "navigation.correction_threshold_um: -1 is not accepted; accepted: a number in [0, 1000]"},
      {{{"navigation", {{"staged", 1}}}}, "navigation.staged: 1 is not accepted; accepted: true or false"},
      {{{"navigation", {{"speed", 1}}}},
       "navigation.speed: unknown key; accepted in navigation: refraction_index_above_ilm"},
      {{{"log", {{"file", false}}}}, "log.file: false is not accepted; accepted: a string"},
      {{{"log", {{"level", "debug"}}}}, "log.level: unknown key; accepted in log: file"},
      {json::array(), "the document: [] is not accepted; accepted: a JSON object"},
  };
  for (const Case& c : cases) {
    CAPTURE(c.document.dump());
    CHECK(ErrorOf(c.document).find(c.expected) != std::string::npos);
    CAPTURE(ErrorOf(c.document));
    CHECK_FALSE(ErrorOf(c.document).empty());
  }
}

TEST_CASE("LoadHostdConfig reads the live example config") {
  const HostdConfig config =
      LoadHostdConfig(std::string(IOCT_SOURCE_DIR) + "/host/service/examples/hostd_live.json");
  REQUIRE(config.microscope.has_value());
  REQUIRE(config.controller.has_value());
  CHECK(config.microscope->assembly_timeout == std::chrono::milliseconds(3000));
  CHECK(config.approval.key_file == "/etc/ioct/approval.key");
  CHECK(config.navigation.staged);
  CHECK_NOTHROW(config.Validate());
}

TEST_CASE("ParseHostdConfig reads the live mode's keys into the navigation's options") {
  const HostdConfig config =
      ParseHostdConfig({{"microscope", {{"endpoint", "tcp:127.0.0.1:7310"}, {"volume_timeout_ms", 8000}}},
                        {"controller", {{"endpoint", "tcp:127.0.0.1:7301"}, {"motion_timeout_ms", 60000}}},
                        {"approval", {{"key_file", "approval.key"}, {"validity_ms", 5000}}},
                        {"operator", {{"target_timeout_ms", 20000}, {"approval_timeout_ms", 30000}}},
                        {"registration", {{"tip_offset_N_um", {10, 0, -5}}}},
                        {"navigation",
                         {{"refraction_index_above_ilm", 1.336},
                          {"require_subretinal_target", false},
                          {"correction_threshold_um", 8},
                          {"staged", false},
                          {"volumes_at_rest", 5}}}},
                       "/base");
  CHECK_NOTHROW(config.Validate());
  CHECK(config.microscope->volume_timeout == std::chrono::milliseconds(8000));
  CHECK(config.controller->motion_timeout == std::chrono::milliseconds(60000));
  CHECK(config.controller->connect_timeout == std::chrono::milliseconds(2000));
  CHECK(config.approval.key_file == "/base/approval.key");
  CHECK(config.approval.validity == std::chrono::milliseconds(5000));
  CHECK(config.operator_api.target_timeout == std::chrono::milliseconds(20000));
  CHECK(config.operator_api.approval_timeout == std::chrono::milliseconds(30000));
  const NavigationOptions options = config.navigation.Options(config.registration.tip_offset_N_um);
  CHECK(options.planner.refraction.index_above_ilm == doctest::Approx(1.336));
  CHECK(options.planner.refraction.index_tissue == doctest::Approx(1.38));  // the default
  CHECK_FALSE(options.safety.require_subretinal_target);
  CHECK(options.correction.threshold_um == doctest::Approx(8.0));
  CHECK_FALSE(options.staged);
  CHECK(options.stop_before_contact);
  CHECK(options.volumes_at_rest == 5);
  CHECK(options.tip_offset_N_um.isApprox(Eigen::Vector3d(10.0, 0.0, -5.0)));
  // The defaults are the demo's: staged, stops before contact, fused odometry, 3 volumes at rest.
  const NavigationOptions defaults = NavigationConfig{}.Options(Eigen::Vector3d::Zero());
  CHECK(defaults.staged);
  CHECK(defaults.fuse_odometry);
  CHECK(defaults.volumes_at_rest == 3);
  CHECK(defaults.safety.require_subretinal_target);
}

TEST_CASE("HostdConfig::Validate wants one volume source and a key file with a controller") {
  HostdConfig both = ParseHostdConfig(
      {{"microscope", {{"endpoint", "tcp:127.0.0.1:7310"}}}, {"replay", {{"path", "v"}}}}, "");
  CHECK_THROWS_WITH_AS(both.Validate(), doctest::Contains("both set; accepted: one volume source"),
                       std::invalid_argument);
  HostdConfig keyless = ParseHostdConfig(
      {{"replay", {{"path", "v"}}}, {"controller", {{"endpoint", "tcp:127.0.0.1:7301"}}}}, "");
  CHECK_THROWS_WITH_AS(keyless.Validate(), doctest::Contains("approval.key_file: missing"),
                       std::invalid_argument);
  keyless.approval.key_file = "/etc/ioct/approval.key";
  CHECK_NOTHROW(keyless.Validate());
}

TEST_CASE("ParseHostdConfig keeps absolute paths and resolves relative ones against the base directory") {
  const HostdConfig config = ParseHostdConfig({{"replay", {{"path", "/data/scans"}}},
                                               {"approval", {{"key_file", "keys/approval.key"}}},
                                               {"models", {{"projection_model", "../m/p.onnx"}}},
                                               {"log", {{"file", "hostd.log"}}}},
                                              "/etc/ioct");
  CHECK(config.replay->path == "/data/scans");
  CHECK(config.approval.key_file == "/etc/ioct/keys/approval.key");
  CHECK(config.models.projection_model == "/etc/m/p.onnx");
  CHECK(config.log.file == "/etc/ioct/hostd.log");
  CHECK(config.models.ProjectionOptions().model_path == "/etc/m/p.onnx");
  CHECK(config.models.BScanOptions().model_path == config.models.bscan_model);
}

TEST_CASE("LoadHostdConfig names the file for a missing file, bad JSON and a bad key") {
  CHECK_THROWS_WITH_AS(LoadHostdConfig("/nonexistent/hostd.json"),
                       doctest::Contains("/nonexistent/hostd.json: cannot open"), std::invalid_argument);
  const std::string path = (std::filesystem::temp_directory_path() / "ioct_hostd_config_test.json").string();
  { std::ofstream(path) << "{\"replay\": {\"path\": \"x\",}"; }
  CHECK_THROWS_WITH_AS(LoadHostdConfig(path), doctest::Contains("not valid JSON"), std::invalid_argument);
  // Found by ioct-fuzz-hostd-config: nlohmann's number overflow is an out_of_range, not a parse_error, and
  // escaped as such (ioct-hostd said "error:" and exited 1, not 2 naming the file).
  { std::ofstream(path) << "{\"replay\": {\"path\": \"x\", \"rate_hz\": 1e999}}"; }
  CHECK_THROWS_WITH_AS(LoadHostdConfig(path), doctest::Contains((path + ": not valid JSON").c_str()),
                       std::invalid_argument);
  { std::ofstream(path) << "{\"replay\": {\"path\": \"x\", \"rate_hz\": 5000}}"; }
  const std::string expected = path + ": replay.rate_hz: 5000";
  CHECK_THROWS_WITH_AS(LoadHostdConfig(path), doctest::Contains(expected.c_str()), std::invalid_argument);
  std::filesystem::remove(path);
}

TEST_CASE("ParseHostdConfig reads the igtl section and names the key and the accepted range in each error") {
  const HostdConfig none = ParseHostdConfig(json::object(), "");
  CHECK_FALSE(none.igtl.has_value());
  const HostdConfig config = ParseHostdConfig(
      {{"igtl",
        {{"listen", "tcp:127.0.0.1:18944"}, {"image_downsample", 4}, {"string_commands", {"abort"}}}}},
      "");
  REQUIRE(config.igtl.has_value());
  CHECK(config.igtl->listen == "tcp:127.0.0.1:18944");
  CHECK(config.igtl->max_clients == 4);
  CHECK(config.igtl->image_downsample == 4);
  CHECK(config.igtl->send_queue_mib == 512);
  CHECK(config.igtl->string_commands == std::vector<std::string>{"abort"});
  struct Case {
    json document;
    std::string expected;
  };
  const json listen = {{"listen", "tcp:127.0.0.1:0"}};
  auto with = [&](const char* key, json value) {
    json igtl = listen;
    igtl[key] = std::move(value);
    return json{{"igtl", igtl}};
  };
  const Case cases[] = {
      {{{"igtl", json::object()}}, "igtl.listen: null is not accepted; accepted: \"tcp:HOST:PORT\""},
      {{{"igtl", {{"listen", "unix:/tmp/x"}}}},
       "igtl.listen: \"unix:/tmp/x\" is not accepted; accepted: \"tcp:HOST:PORT\""},
      {with("max_clients", 0), "igtl.max_clients: 0 is not accepted; accepted: an integer in [1, 64]"},
      {with("image_downsample", 17),
       "igtl.image_downsample: 17 is not accepted; accepted: an integer in [1, 16]"},
      {with("send_queue_mib", 0),
       "igtl.send_queue_mib: 0 is not accepted; accepted: an integer in [1, 16384]"},
      {with("string_commands", {"move"}),
       "igtl.string_commands: [\"move\"] is not accepted; accepted: an array of \"abort\", \"reject_plan\", "
       "\"approve_plan\""},
      {with("string_commands", {"abort", "abort"}),
       "igtl.string_commands: [\"abort\",\"abort\"] is not accepted"},
      {with("string_commands", "abort"), "igtl.string_commands: \"abort\" is not accepted"},
      {with("port", 1), "igtl.port: unknown key; accepted in igtl: listen, max_clients, image_downsample"},
  };
  for (const Case& c : cases) {
    CAPTURE(c.document.dump());
    CAPTURE(ErrorOf(c.document));
    CHECK(ErrorOf(c.document).find(c.expected) != std::string::npos);
  }
}

}  // namespace
}  // namespace ioct::host::service
