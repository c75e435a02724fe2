#include "ioct/firmware/canopen_joint_bus.h"

#include <doctest/doctest.h>

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "ioct/drivers/cia402.h"
#include "ioct/drivers/emcy.h"
#include "ioct/firmware/motion_controller.h"
#include "ioct/firmware/state_message.h"
#include "ioct/hal/mock_can_bus.h"
#include "ioct/hal/mock_clock.h"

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

ioct::hal::CanFrame Emcy(std::uint8_t node, std::uint16_t error_code, std::uint8_t error_register) {
  ioct::drivers::EmcyMessage emcy;
  emcy.node_id = node;
  emcy.error_code = error_code;
  emcy.error_register = error_register;
  return ioct::drivers::MakeEmcyFrame(emcy);
}

// The motion controller on a CanopenJointBus over a mock CAN bus: three drives that answer every SYNC
// with their TPDO1 (statusword `statusword[node]`), so only the controller's own code is under test.
struct ControllerOnMockCan {
  ioct::hal::MockCanBus can;
  ControllerConfig config = DefaultControllerConfig();
  std::unique_ptr<ControllerChannels> channels = std::make_unique<ControllerChannels>();
  CanopenJointBus bus{config, can};
  MotionController controller{config, bus, *channels, SafetyIoSource::kSimulated};
  std::array<std::uint16_t, 4> statusword{0, kOperationEnabled, kOperationEnabled, kOperationEnabled};
  TimePoint now = TimePoint{} + std::chrono::seconds(1);

  ControllerOnMockCan() {
    can.SetResponder([this](const ioct::hal::CanFrame& sent, ioct::hal::MockCanBus& b) {
      if (sent.id != 0x080) return;
      for (std::uint8_t node = 1; node <= 3; ++node) b.Inject(Tpdo1(node, statusword[node], 0, now));
    });
  }
  void Tick(int count = 1) {
    for (int i = 0; i < count; ++i) {
      now += config.period;
      controller.Tick(now);
    }
  }
  // The faults as the host sees them in ControllerState.
  ioct::v1::ControllerState HostState() const {
    ioct::v1::ControllerState state;
    ToControllerState(controller.snapshot(), config, &state);
    return state;
  }
};

// One fault of the host's ControllerState: DRIVE_FAULT of `node` with `emcy_error_code`, its message
// containing `text`.
void CheckDriveFault(const ioct::v1::Fault& fault, std::uint32_t node, std::uint32_t emcy_error_code,
                     const std::string& text) {
  CHECK(fault.code() == "DRIVE_FAULT");
  CHECK(fault.node_id() == node);
  CHECK(fault.emcy_error_code() == emcy_error_code);
  CHECK_MESSAGE(fault.message().find(text) != std::string::npos, fault.message());
}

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
  REQUIRE(can.sent().size() == 5);
  CHECK(can.sent()[0].id == 0x201);
  CHECK(can.sent()[1].id == 0x202);
  CHECK(can.sent()[2].id == 0x203);
  CHECK(can.sent()[3].id == 0x080);
  CHECK(can.sent()[0].dlc == 6);
  // After the SYNC the controller's heartbeat, which the drives supervise: node 127, operational.
  CHECK(can.sent()[4].id == 0x77F);
  CHECK(can.sent()[4].dlc == 1);
  CHECK(can.sent()[4].data[0] == 0x05);
}

TEST_CASE("CanopenJointBus sends its heartbeat every controller_heartbeat_period_ms, not every tick") {
  ioct::hal::MockCanBus can;
  const ControllerConfig config = DefaultControllerConfig();  // 2 ms cycle, heartbeat every 20 ms
  CanopenJointBus bus(config, can);
  JointFeedback feedback[3];
  const double q[3] = {0.0, 0.0, 0.0};
  TimePoint now = TimePoint{} + std::chrono::seconds(1);
  for (int tick = 0; tick < 50; ++tick) {  // 100 ms
    bus.Read(now, feedback);
    bus.Write(JointPower::kDisabled, q);
    now += std::chrono::milliseconds(2);
  }
  int heartbeats = 0;
  for (const auto& frame : can.sent()) heartbeats += frame.id == 0x77F;
  CHECK(heartbeats == 5);
}

TEST_CASE("CanopenJointBus::Shutdown stops the drives, then ends their supervision over SDO") {
  ioct::hal::MockCanBus can;
  ioct::hal::MockClock clock(TimePoint{} + std::chrono::seconds(1));
  const ControllerConfig config = DefaultControllerConfig();
  CanopenJointBus bus(config, can);
  // Drives that answer each SYNC with their TPDO1: enabled until they see the quick stop command
  // (controlword 0x0002), then switch on disabled; and every SDO download with success.
  std::array<bool, 4> stopped{};
  can.SetResponder([&](const ioct::hal::CanFrame& sent, ioct::hal::MockCanBus& b) {
    if (sent.id >= 0x201 && sent.id <= 0x203 && (sent.data[0] & 0x0F) == 0x02)
      stopped[sent.id - 0x200] = true;
    if (sent.id == 0x080) {
      for (std::uint8_t node = 1; node <= 3; ++node)
        b.Inject(Tpdo1(node, stopped[node] ? 0x0250 : kOperationEnabled, 0, clock.Now()));
    }
    if (sent.id >= 0x601 && sent.id <= 0x603 && (sent.data[0] & 0xE0) == 0x20) {
      ioct::hal::CanFrame answer;
      answer.id = sent.id - 0x80;
      answer.dlc = 8;
      answer.data = {0x60, sent.data[1], sent.data[2], sent.data[3], 0, 0, 0, 0};
      b.Inject(answer);
    }
  });
  JointFeedback feedback[3];
  const double q[3] = {0.0, 0.0, 0.0};
  bus.Read(clock.Now(), feedback);
  bus.Write(JointPower::kEnabled, q);  // the last tick of the loop: the drives report enabled
  const ioct::drivers::DriverStatus status = bus.Shutdown(clock);
  REQUIRE_MESSAGE(status.ok(), status.ToString());
  CHECK(stopped[1]);
  CHECK(stopped[3]);
  // Then, per drive, 0x1400:05 = 0 (the RPDO deadline, 2 bytes) and 0x1016:01 = 0 (4 bytes), in that
  // order: expedited downloads, values zero.
  std::vector<std::uint32_t> released;
  const std::array<std::uint8_t, 8> rpdo_deadline_off = {0x2B, 0x00, 0x14, 0x05, 0, 0, 0, 0};
  const std::array<std::uint8_t, 8> heartbeat_off = {0x23, 0x16, 0x10, 0x01, 0, 0, 0, 0};
  for (const auto& frame : can.sent()) {
    if (frame.id >= 0x601 && frame.id <= 0x603) {
      const bool first_of_node = released.size() % 2 == 0;
      CHECK(frame.data == (first_of_node ? rpdo_deadline_off : heartbeat_off));
      released.push_back(frame.id);
    }
  }
  CHECK(released == std::vector<std::uint32_t>{0x601, 0x601, 0x602, 0x602, 0x603, 0x603});
  int heartbeats = 0;
  for (const auto& frame : can.sent()) heartbeats += frame.id == 0x77F;
  CHECK(heartbeats >= 1);
}

TEST_CASE("CanopenJointBus::Shutdown reports drives that stay powered after the stop timeout") {
  ioct::hal::MockCanBus can;
  ioct::hal::MockClock clock(TimePoint{} + std::chrono::seconds(1));
  CanopenJointBus bus(DefaultControllerConfig(), can);
  can.SetResponder([&](const ioct::hal::CanFrame& sent, ioct::hal::MockCanBus& b) {
    if (sent.id == 0x080) b.Inject(Tpdo1(1, kOperationEnabled, 0, clock.Now()));  // ignores the quick stop
  });
  JointFeedback feedback[3];
  const double q[3] = {0.0, 0.0, 0.0};
  bus.Read(clock.Now(), feedback);
  bus.Write(JointPower::kEnabled, q);
  const ioct::drivers::DriverStatus status = bus.Shutdown(clock, std::chrono::milliseconds(50));
  CHECK(status.code() == ioct::drivers::DriverCode::kTimeout);
  CHECK(std::string(status.message()).find("1 drive(s) still powered 50 ms after the quick stop") !=
        std::string::npos);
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

TEST_CASE("CanopenJointBus reports a drive in fault with the code of its EMCY, and a bus-off controller") {
  ioct::hal::MockCanBus can;
  CanopenJointBus bus(DefaultControllerConfig(), can);
  const TimePoint now = TimePoint{} + std::chrono::seconds(1);
  JointFeedback feedback[3];
  bus.Read(now, feedback);
  can.Inject(Tpdo1(2, 0x0218, 0, now));  // statusword: fault
  can.Inject(Emcy(3, ioct::drivers::emcy_code::kRpdoTimeout, 0x11));
  bus.Read(now + std::chrono::milliseconds(2), feedback);
  CHECK(feedback[1].fault == FaultCode::kDriveFault);
  CHECK(feedback[1].emcy_error_code == 0);  // no EMCY from node 2
  CHECK(feedback[2].fault == FaultCode::kDriveFault);
  CHECK(feedback[2].emcy_error_code == 0x8250);
  CHECK(feedback[0].emcy_error_code == 0);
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
  // The drive's supervision of the controller: node 127's heartbeat within 100 ms, else quick stop.
  CHECK(drive.master_node_id == 127);
  CHECK(drive.master_heartbeat_timeout == std::chrono::milliseconds(100));
  CHECK(drive.abort_connection_option == ioct::drivers::AbortConnectionOption::kQuickStop);
  // And of its RPDOs: RPDO1 within 100 ms (0x1400:05), else the same quick stop.
  CHECK(drive.rpdo_timeout == std::chrono::milliseconds(100));
  config.drive_rpdo_timeout = std::chrono::milliseconds(0);
  CHECK(DriveConfigFor(config, 1).rpdo_timeout == std::chrono::milliseconds(0));
}

TEST_CASE("A drive's EMCY 0x8250 reaches the host as DRIVE_FAULT naming 0x8250 and RPDO timeout") {
  ControllerOnMockCan rig;
  rig.Tick(10);
  REQUIRE(rig.HostState().faults_size() == 0);
  rig.can.Inject(Emcy(2, ioct::drivers::emcy_code::kRpdoTimeout, 0x11));
  rig.Tick();
  const ioct::v1::ControllerState state = rig.HostState();
  REQUIRE(state.faults_size() == 1);
  CheckDriveFault(state.faults(0), 2, 0x8250,
                  "drive on node 2 reported EMCY 0x8250 (RPDO timeout): all joints quick-stopped");
  // The drive's error reset (EMCY 0x0000, its RPDOs came back) does not take the reason away.
  rig.can.Inject(Emcy(2, ioct::drivers::emcy_code::kNoError, 0x00));
  rig.Tick(5);
  REQUIRE(rig.HostState().faults_size() == 1);
  CHECK(rig.HostState().faults(0).emcy_error_code() == 0x8250);
}

TEST_CASE("The host can tell a drive's heartbeat EMCY 0x8130 from a drive fault without an EMCY") {
  ControllerOnMockCan rig;
  rig.Tick(10);
  rig.can.Inject(Emcy(1, ioct::drivers::emcy_code::kLifeGuardHeartbeat, 0x11));
  rig.statusword[3] = 0x0218;  // node 3: statusword fault, no EMCY
  rig.Tick(2);                 // its TPDO1 answers this tick's SYNC: read in the next
  const ioct::v1::ControllerState state = rig.HostState();
  REQUIRE(state.faults_size() == 2);
  CheckDriveFault(state.faults(0), 1, 0x8130, "EMCY 0x8130 (life guard error or heartbeat error)");
  CheckDriveFault(state.faults(1), 3, 0,
                  "drive on node 3 reported a fault or left operation (no EMCY): all joints quick-stopped");
}

TEST_CASE("A drive fault latched from the statusword gains the code of the EMCY that follows it") {
  ControllerOnMockCan rig;
  rig.Tick(10);
  rig.statusword[2] = 0x0218;  // fault bit first, as a drive's TPDO may overtake its EMCY
  rig.Tick(2);
  REQUIRE(rig.HostState().faults_size() == 1);
  CHECK(rig.HostState().faults(0).emcy_error_code() == 0);
  rig.can.Inject(Emcy(2, ioct::drivers::emcy_code::kOverCurrent, 0x03));
  rig.Tick();
  const ioct::v1::ControllerState state = rig.HostState();
  REQUIRE(state.faults_size() == 1);
  CheckDriveFault(state.faults(0), 2, 0x2310, "EMCY 0x2310 (continuous over-current)");
  // The log hears of it too: the fault's event, then its update naming the code.
  std::vector<ControllerEvent> events;
  for (ControllerEvent event; rig.channels->events.TryPop(&event);) events.push_back(event);
  int raised = 0, updated = 0;
  for (const ControllerEvent& event : events) {
    if (event.kind == ControllerEvent::Kind::kFaultRaised) ++raised;
    if (event.kind != ControllerEvent::Kind::kFaultUpdated) continue;
    ++updated;
    CHECK(event.fault.emcy_error_code == 0x2310);
    const std::string text = DescribeEvent(event);
    CHECK_MESSAGE(text.find("its EMCY arrived after it") != std::string::npos, text);
    CHECK_MESSAGE(text.find("EMCY 0x2310 (continuous over-current)") != std::string::npos, text);
  }
  CHECK(raised == 1);
  CHECK(updated == 1);
}

TEST_CASE("A following error the drive detects itself is reported without figures it does not have") {
  ControllerOnMockCan rig;
  rig.Tick(10);
  rig.statusword[1] = kOperationEnabled | ioct::drivers::statusword::kFollowingError;
  rig.Tick(2);
  const ioct::v1::ControllerState state = rig.HostState();
  REQUIRE(state.faults_size() >= 1);
  CHECK(state.faults(0).code() == "FOLLOWING_ERROR");
  CHECK(state.faults(0).node_id() == 1);
  const std::string& message = state.faults(0).message();
  CHECK_MESSAGE(message.find("beyond the drive's own window (0x6065)") != std::string::npos, message);
  CHECK_MESSAGE(message.find("0 um") == std::string::npos, message);
}
