#include "ioct/firmware/canopen_joint_bus.h"

#include <doctest/doctest.h>

#include "ioct/hal/mock_can_bus.h"

using namespace ioct::firmware;

namespace {

// TPDO1 of a CiA 402 drive: statusword (LE) + position actual in counts (LE).
ioct::hal::CanFrame Tpdo1(std::uint8_t node, std::uint16_t statusword, std::int32_t counts, TimePoint time) {
  ioct::hal::CanFrame frame;
  frame.id = 0x180u + node;
  frame.dlc = 6;
  frame.data[0] = static_cast<std::uint8_t>(statusword & 0xff);
  frame.data[1] = static_cast<std::uint8_t>(statusword >> 8);
  const auto value = static_cast<std::uint32_t>(counts);
  for (int i = 0; i < 4; ++i) frame.data[2 + i] = static_cast<std::uint8_t>(value >> (8 * i));
  frame.timestamp = time;
  return frame;
}

constexpr std::uint16_t kOperationEnabled = 0x0237;  // ready, switched on, enabled, voltage, quick stop off

}  // namespace

TEST_CASE("CanopenJointBus sends one RPDO1 per drive and then the SYNC in each tick") {
  ioct::hal::MockCanBus can;
  const ControllerConfig config = DefaultControllerConfig();
  CanopenJointBus bus(config, can);
  CHECK(bus.joint_count() == 3);
  JointFeedback feedback[3];
  bus.Read(TimePoint{} + std::chrono::seconds(1), feedback);
  const double q[3] = {1.0, 2.0, 3.0};
  bus.Write(JointPower::kEnabled, q);
  REQUIRE(can.sent().size() == 4);
  CHECK(can.sent()[0].id == 0x201);
  CHECK(can.sent()[1].id == 0x202);
  CHECK(can.sent()[2].id == 0x203);
  CHECK(can.sent()[3].id == 0x080);
  CHECK(can.sent()[0].dlc == 6);
}

TEST_CASE("CanopenJointBus reports positions in um and the enabled state from TPDO1") {
  ioct::hal::MockCanBus can;
  const ControllerConfig config = DefaultControllerConfig();  // 10 counts per um
  CanopenJointBus bus(config, can);
  const TimePoint now = TimePoint{} + std::chrono::seconds(1);
  JointFeedback feedback[3];
  bus.Read(now, feedback);
  CHECK_FALSE(feedback[0].has_position);
  can.Inject(Tpdo1(1, kOperationEnabled, 12345, now));
  can.Inject(Tpdo1(2, kOperationEnabled, -50, now));
  can.Inject(Tpdo1(3, 0x0250, 0, now));  // switch on disabled
  bus.Read(now + std::chrono::milliseconds(2), feedback);
  CHECK(feedback[0].has_position);
  CHECK(feedback[0].position_um == doctest::Approx(1234.5));
  CHECK(feedback[1].position_um == doctest::Approx(-5.0));
  CHECK(feedback[0].enabled);
  CHECK_FALSE(feedback[2].enabled);
  CHECK(feedback[0].fault == FaultCode::kNone);
}

TEST_CASE("CanopenJointBus reports a drive in fault and a bus-off controller") {
  ioct::hal::MockCanBus can;
  CanopenJointBus bus(DefaultControllerConfig(), can);
  const TimePoint now = TimePoint{} + std::chrono::seconds(1);
  JointFeedback feedback[3];
  bus.Read(now, feedback);
  can.Inject(Tpdo1(2, 0x0218, 0, now));  // statusword: fault
  bus.Read(now + std::chrono::milliseconds(2), feedback);
  CHECK(feedback[1].fault == FaultCode::kDriveFault);
  CHECK_FALSE(bus.bus_off());
  can.SetState(ioct::hal::CanBusState::kBusOff);
  bus.Read(now + std::chrono::milliseconds(4), feedback);
  CHECK(bus.bus_off());
}

TEST_CASE("CanopenJointBus latches a lost TPDO after the configured number of cycles") {
  ioct::hal::MockCanBus can;
  ControllerConfig config = DefaultControllerConfig();
  config.tpdo_timeout_cycles = 5;  // 10 ms at 2 ms
  CanopenJointBus bus(config, can);
  const TimePoint start = TimePoint{} + std::chrono::seconds(1);
  JointFeedback feedback[3];
  bus.Read(start, feedback);
  bus.Read(start + std::chrono::milliseconds(8), feedback);
  CHECK(feedback[0].fault == FaultCode::kNone);
  bus.Read(start + std::chrono::milliseconds(30), feedback);
  CHECK(feedback[0].fault == FaultCode::kTpdoLost);
}

TEST_CASE("Every latched drive fault maps to a controller fault code") {
  using ioct::drivers::DriveFault;
  CHECK(FaultCodeOf(DriveFault::kNone) == FaultCode::kNone);
  CHECK(FaultCodeOf(DriveFault::kEmcy) == FaultCode::kDriveFault);
  CHECK(FaultCodeOf(DriveFault::kNmtState) == FaultCode::kDriveFault);
  CHECK(FaultCodeOf(DriveFault::kHeartbeatLost) == FaultCode::kDriveSilent);
  CHECK(FaultCodeOf(DriveFault::kTpdoLost) == FaultCode::kTpdoLost);
  CHECK(FaultCodeOf(DriveFault::kFollowingError) == FaultCode::kFollowingError);
}

TEST_CASE("DriveConfigFor carries scaling, limits and supervision times from the controller configuration") {
  ControllerConfig config = DefaultControllerConfig();
  config.joints[1].counts_per_um = -4.0;
  const ioct::drivers::Cia402DriveConfig drive = DriveConfigFor(config, 1);
  CHECK(drive.node_id == 2);
  CHECK(drive.scaling.counts_per_um == -4.0);
  CHECK(drive.tpdo_timeout == std::chrono::microseconds(20000));
  CHECK(drive.heartbeat_timeout == std::chrono::milliseconds(150));
  CHECK(drive.following_error_window_um == doctest::Approx(200.0));
}
