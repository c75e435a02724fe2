#include "ioct/firmware/controller_config.h"

#include <doctest/doctest.h>

#include <fstream>
#include <stdexcept>

using namespace ioct::firmware;

namespace {
const char* kMinimal = R"({
  "joints": [
    {"axis": "x", "node_id": 1, "counts_per_um": 10, "min_position_um": -1000, "max_position_um": 1000},
    {"axis": "y", "node_id": 2, "counts_per_um": 10, "min_position_um": -1000, "max_position_um": 1000},
    {"axis": "z", "node_id": 3, "counts_per_um": -4, "min_position_um": -500, "max_position_um": 2000}
  ],
  "tip_offset_R_um": [10, 20, 30],
  "phase_limits": {"INSERTION": {"max_speed_um_per_s": 150, "max_accel_um_per_s2": 1000}},
  "period_us": 2000,
  "approval_key_file": "key.hex"
})";
}  // namespace

TEST_CASE("The default configuration is valid and runs at 500 Hz") {
  const ControllerConfig config = DefaultControllerConfig();
  CHECK_NOTHROW(config.Validate());
  CHECK(config.period == std::chrono::microseconds(2000));
}

TEST_CASE("ParseControllerConfig reads joints, offsets and per-phase limits") {
  const ControllerConfig config = ParseControllerConfig(kMinimal);
  REQUIRE(config.joints.size() == 3);
  CHECK(config.joints[2].counts_per_um == -4.0);
  CHECK(config.joints[2].name == "z");
  CHECK(config.tip_offset_R_um == Vec3(10, 20, 30));
  CHECK(config.Limits(Phase::kInsertion).max_speed_um_per_s == 150.0);
  CHECK(config.Limits(Phase::kFreeSpace).max_speed_um_per_s == 2000.0);  // default kept
  CHECK(config.approval_key_file == "key.hex");
}

TEST_CASE("Tip and joint positions differ by the tip offset along each axis") {
  const ControllerConfig config = ParseControllerConfig(kMinimal);
  double q[3];
  config.TipToJoints(Vec3(110, 220, 330), q);
  CHECK(q[0] == 100.0);
  CHECK(q[1] == 200.0);
  CHECK(q[2] == 300.0);
  CHECK(config.JointsToTip(q) == Vec3(110, 220, 330));
}

TEST_CASE("Validate names the field and the accepted range") {
  ControllerConfig config = DefaultControllerConfig();
  config.joints[1].node_id = 0;
  CHECK_THROWS_WITH_AS(config.Validate(), doctest::Contains("joints[1].node_id = 0; accepted [1, 127]"),
                       std::invalid_argument);
  config = DefaultControllerConfig();
  config.joints[0].min_position_um = 5;
  config.joints[0].max_position_um = 5;
  CHECK_THROWS_WITH_AS(config.Validate(), doctest::Contains("joints[0].min_position_um"),
                       std::invalid_argument);
  config = DefaultControllerConfig();
  config.phase_limits[PhaseIndex(Phase::kApproach)].max_speed_um_per_s = -1;
  CHECK_THROWS_WITH_AS(config.Validate(), doctest::Contains("phase_limits.APPROACH.max_speed_um_per_s = -1"),
                       std::invalid_argument);
  config = DefaultControllerConfig();
  config.can_bitrate_bit_per_s = 300000;
  CHECK_THROWS_WITH_AS(config.Validate(), doctest::Contains("125000, 250000, 500000, 800000, 1000000"),
                       std::invalid_argument);
  config = DefaultControllerConfig();
  config.joints[2].axis = Axis::kX;
  CHECK_THROWS_WITH_AS(config.Validate(), doctest::Contains("axis"), std::invalid_argument);
  config = DefaultControllerConfig();
  config.heartbeat_timeout = std::chrono::milliseconds(5);
  CHECK_THROWS_WITH_AS(config.Validate(), doctest::Contains("heartbeat_timeout_ms = 5"),
                       std::invalid_argument);
}

TEST_CASE("The drive-side supervision keys parse and default to node 127, 20 ms heartbeats, 100 ms") {
  const ControllerConfig defaults = ParseControllerConfig(kMinimal);
  CHECK(defaults.controller_node_id == 127);
  CHECK(defaults.controller_heartbeat_period == std::chrono::milliseconds(20));
  CHECK(defaults.drive_supervision_timeout == std::chrono::milliseconds(100));
  const ControllerConfig config = ParseControllerConfig(
      R"({"controller_node_id": 100, "controller_heartbeat_period_ms": 10, "drive_supervision_timeout_ms": 50})");
  CHECK(config.controller_node_id == 100);
  CHECK(config.controller_heartbeat_period == std::chrono::milliseconds(10));
  CHECK(config.drive_supervision_timeout == std::chrono::milliseconds(50));
  CHECK_THROWS_WITH_AS(ParseControllerConfig(R"({"controller_node_id": 0})"),
                       doctest::Contains("controller_node_id = 0; accepted [1, 127]"), std::invalid_argument);
}

TEST_CASE("Validate refuses a controller node id of a joint and a supervision time under 3 heartbeats") {
  ControllerConfig config = DefaultControllerConfig();
  config.controller_node_id = 2;
  CHECK_THROWS_WITH_AS(config.Validate(),
                       doctest::Contains("controller_node_id = 2 is also a joint's node_id"),
                       std::invalid_argument);
  config = DefaultControllerConfig();
  config.drive_supervision_timeout = std::chrono::milliseconds(59);  // heartbeats every 20 ms
  CHECK_THROWS_WITH_AS(config.Validate(),
                       doctest::Contains("drive_supervision_timeout_ms = 59; accepted [60, 10000]"),
                       std::invalid_argument);
  config.drive_supervision_timeout = std::chrono::milliseconds(60);
  CHECK_NOTHROW(config.Validate());
  config = DefaultControllerConfig();
  config.controller_heartbeat_period = std::chrono::milliseconds(1);  // shorter than the 2 ms cycle
  CHECK_THROWS_WITH_AS(config.Validate(), doctest::Contains("controller_heartbeat_period_ms = 1 is shorter"),
                       std::invalid_argument);
  config.controller_heartbeat_period = std::chrono::milliseconds(1001);
  CHECK_THROWS_WITH_AS(config.Validate(), doctest::Contains("controller_heartbeat_period_ms = 1001"),
                       std::invalid_argument);
}

TEST_CASE("safety_io_max_age_ms defaults to 30 ms, is read from JSON and is refused outside its range") {
  CHECK(DefaultControllerConfig().safety_io_max_age == std::chrono::milliseconds(30));
  CHECK(ParseControllerConfig(R"({"safety_io_max_age_ms": 50})").safety_io_max_age ==
        std::chrono::milliseconds(50));
  CHECK_THROWS_WITH_AS(ParseControllerConfig(R"({"safety_io_max_age_ms": 10})"),
                       doctest::Contains("safety_io_max_age_ms = 10; accepted [20, 500]"),
                       std::invalid_argument);
  CHECK_THROWS_WITH_AS(ParseControllerConfig(R"({"safety_io_max_age_ms": 501})"),
                       doctest::Contains("safety_io_max_age_ms = 501; accepted [20, 500]"),
                       std::invalid_argument);
  ControllerConfig config = DefaultControllerConfig();
  config.period = std::chrono::microseconds(20'000);  // 50 Hz: 30 ms is less than two cycles
  CHECK_THROWS_WITH_AS(config.Validate(),
                       doctest::Contains("safety_io_max_age_ms = 30 must be at least 2 cycle periods"),
                       std::invalid_argument);
}

TEST_CASE("Validate refuses a bus load above 70 percent and says how to fix it") {
  ControllerConfig config = DefaultControllerConfig();
  config.period = std::chrono::microseconds(1000);  // 3 joints at 1 kHz: about 75 %
  CHECK_THROWS_WITH_AS(config.Validate(), doctest::Contains("exceeds the accepted 70 %"),
                       std::invalid_argument);
  config.can_bitrate_bit_per_s = 500'000;
  config.period = std::chrono::microseconds(4000);
  CHECK_NOTHROW(config.Validate());
}

TEST_CASE("ParseControllerConfig refuses unknown keys, wrong types and roll/tilt joints") {
  CHECK_THROWS_WITH_AS(ParseControllerConfig(R"({"period_ms": 2})"),
                       doctest::Contains("unknown key 'period_ms'"), std::invalid_argument);
  CHECK_THROWS_WITH_AS(ParseControllerConfig(R"({"period_us": "fast"})"), doctest::Contains("period_us"),
                       std::invalid_argument);
  CHECK_THROWS_WITH_AS(ParseControllerConfig(R"({"joints": [{"axis": "roll", "node_id": 4, "counts_per_um": 1,
                       "min_position_um": 0, "max_position_um": 1}]})"),
                       doctest::Contains("configured off"), std::invalid_argument);
  CHECK_THROWS_AS(ParseControllerConfig("{not json"), std::invalid_argument);
  CHECK_THROWS_WITH_AS(ParseControllerConfig(R"({"tip_offset_R_um": [1, 2]})"),
                       doctest::Contains("3 numbers"), std::invalid_argument);
}

TEST_CASE("LoadControllerConfig resolves the key file against the configuration's folder") {
  const std::string path = std::string(IOCT_BINARY_DIR) + "/controller_config_test.json";
  std::ofstream(path) << kMinimal;
  const ControllerConfig config = LoadControllerConfig(path);
  CHECK(config.approval_key_file == std::string(IOCT_BINARY_DIR) + "/key.hex");
  CHECK_THROWS_AS(LoadControllerConfig("/nonexistent/controller.json"), std::runtime_error);
}

TEST_CASE("ParseControllerConfig refuses text that is no JSON, or holds a number beyond double, as invalid") {
  // Found by ioct-fuzz-controller-config: nlohmann's out_of_range for 212933377E760 escaped the parser
  // (an operator's typo terminated the controller at start-up instead of naming the problem).
  CHECK_THROWS_WITH_AS(ParseControllerConfig("212933377E760"), doctest::Contains("not valid JSON"),
                       std::invalid_argument);
  CHECK_THROWS_WITH_AS(ParseControllerConfig(R"({"period_us": 1e999})"), doctest::Contains("not valid JSON"),
                       std::invalid_argument);
  CHECK_THROWS_WITH_AS(ParseControllerConfig("{\"joints\": ["), doctest::Contains("not valid JSON"),
                       std::invalid_argument);
}

TEST_CASE("drive_rpdo_timeout_ms defaults to 100 ms and accepts 0 or 3 cycle periods to 10000 ms") {
  CHECK(ParseControllerConfig(kMinimal).drive_rpdo_timeout == std::chrono::milliseconds(100));
  CHECK(ParseControllerConfig(R"({"drive_rpdo_timeout_ms": 0})").drive_rpdo_timeout ==
        std::chrono::milliseconds(0));
  CHECK(ParseControllerConfig(R"({"drive_rpdo_timeout_ms": 6})").drive_rpdo_timeout ==
        std::chrono::milliseconds(6));  // 3 cycles of the default 2 ms
  CHECK_THROWS_WITH_AS(
      ParseControllerConfig(R"({"drive_rpdo_timeout_ms": 5})"),
      doctest::Contains("drive_rpdo_timeout_ms = 5; accepted 0 (not configured) or [6, 10000]"),
      std::invalid_argument);
  CHECK_THROWS_WITH_AS(ParseControllerConfig(R"({"drive_rpdo_timeout_ms": 10001})"),
                       doctest::Contains("drive_rpdo_timeout_ms = 10001"), std::invalid_argument);
  CHECK_THROWS_WITH_AS(ParseControllerConfig(R"({"drive_rpdo_timeout_ms": -1})"),
                       doctest::Contains("drive_rpdo_timeout_ms = -1"), std::invalid_argument);
  // 3 cycles of 2.5 ms round up to 8 ms.
  CHECK_THROWS_WITH_AS(ParseControllerConfig(R"({"period_us": 2500, "drive_rpdo_timeout_ms": 7})"),
                       doctest::Contains("[8, 10000]"), std::invalid_argument);
}
