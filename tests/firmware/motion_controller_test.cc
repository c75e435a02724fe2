#include "ioct/firmware/motion_controller.h"

#include <doctest/doctest.h>

#include <memory>
#include <vector>

#include "ioct/firmware/mock_joint_bus.h"

namespace {

using namespace ioct::firmware;
using std::chrono::milliseconds;

constexpr milliseconds kIoPollInterval{10};  // as SafetyIoPoller (kSafetyIoPollInterval)

// A controller on a mock bus with a stepped clock, and helpers to talk to it through its channels. With
// SafetyIoSource::kModule it also plays the I/O thread: Safety() sends a sample at once, and every
// kSafetyIoPollInterval the rig sends the current inputs again, stamped with the time, until StallIo().
struct Rig {
  ControllerConfig config = DefaultControllerConfig();
  std::unique_ptr<ControllerChannels> channels = std::make_unique<ControllerChannels>();
  std::unique_ptr<MockJointBus> bus;
  std::unique_ptr<MotionController> controller;
  TimePoint now = TimePoint{} + std::chrono::seconds(10);
  std::vector<ControllerEvent> events;
  SafetyInputs inputs;           // what the simulated I/O thread reads from the module
  bool io_running = false;       // the simulated I/O thread sends samples
  TimePoint last_sample_time{};  // when it last did

  explicit Rig(SafetyIoSource safety_io = SafetyIoSource::kSimulated, int lag_ticks = 1) {
    config.heartbeat_timeout = milliseconds(100);
    const double q0[3] = {100.0, -200.0, 300.0};
    bus = std::make_unique<MockJointBus>(3, q0, lag_ticks);
    controller = std::make_unique<MotionController>(config, *bus, *channels, safety_io);
  }
  void Tick(int count = 1) {
    for (int i = 0; i < count; ++i) {
      now += config.period;
      if (io_running && now - last_sample_time >= kIoPollInterval) SendSample();
      controller->Tick(now);
      ControllerEvent event;
      while (channels->events.TryPop(&event)) events.push_back(event);
    }
  }
  void Send(HostCommand::Kind kind, std::uint64_t fault_reset_challenge = 0) {
    HostCommand command;
    command.kind = kind;
    command.aborts_before = channels->aborts.load();
    command.fault_reset_challenge = fault_reset_challenge;
    REQUIRE(channels->commands.TryPush(command));
  }
  void SendPlan(const PlanSegments& plan) {
    HostCommand command;
    command.kind = HostCommand::Kind::kStartPlan;
    command.aborts_before = channels->aborts.load();
    command.plan = plan;
    REQUIRE(channels->commands.TryPush(command));
  }
  // The operator's reset (HostLink verified its signature).
  void Reset(std::uint64_t challenge) { Send(HostCommand::Kind::kFaultReset, challenge); }
  void Abort() { channels->aborts.fetch_add(1); }
  const ControllerEvent* Last(ControllerEvent::Kind kind) const {
    for (auto e = events.rbegin(); e != events.rend(); ++e) {
      if (e->kind == kind) return &*e;
    }
    return nullptr;
  }
  // The module's inputs change: the I/O thread reads them now (a sample before the next tick).
  void Safety(bool estop, bool pedal, bool valid = true) {
    inputs = SafetyInputs{.valid = valid, .estop_active = estop, .pedal_pressed = pedal};
    io_running = true;
    SendSample();
  }
  void SendSample() {
    inputs.sample_time = now;
    last_sample_time = now;
    REQUIRE(channels->safety.TryPush(inputs));
  }
  // The I/O thread stops sending (stuck in a Modbus call, starved): its last sample stays in the controller.
  void StallIo() { io_running = false; }
  bool Saw(ControllerEvent::Kind kind) const {
    for (const ControllerEvent& e : events) {
      if (e.kind == kind) return true;
    }
    return false;
  }
  bool Reports(FaultCode code) const {
    const StateSnapshot& s = controller->snapshot();
    for (std::size_t i = 0; i < s.fault_count; ++i) {
      if (s.faults[i].code == code) return true;
    }
    return false;
  }
  // A one-segment plan from the current setpoint, `dz_um` along +z.
  PlanSegments Line(std::uint64_t id, double dz_um, double speed = 500.0, double accel = 5000.0,
                    Phase phase = Phase::kFreeSpace) const {
    PlanSegments plan;
    plan.plan_id = id;
    plan.segment_count = 1;
    Segment& s = plan.segments[0];
    s.sequence_number = 1;
    s.phase = phase;
    s.start_R_um = controller->setpoint_R_um();
    s.end_R_um = s.start_R_um + Vec3(0, 0, dz_um);
    s.max_speed_um_per_s = speed;
    s.max_accel_um_per_s2 = accel;
    return plan;
  }
  // Runs until the plan is done or `max_ticks` passed.
  int RunUntilIdle(int max_ticks = 100000) {
    int ticks = 0;
    do {
      Tick();
      ++ticks;
    } while (controller->busy() && ticks < max_ticks);
    return ticks;
  }
};

}  // namespace

TEST_CASE("MotionController enables the drives and then holds the measured position") {
  Rig rig;
  rig.Tick();
  CHECK(rig.controller->operating_state() == OperatingState::kDisabled);
  CHECK(rig.bus->last_power() == JointPower::kEnabled);
  rig.Tick(2);
  CHECK(rig.controller->operating_state() == OperatingState::kEnabled);
  CHECK(rig.controller->setpoint_R_um().isApprox(Vec3(100.0, -200.0, 300.0)));
  CHECK(rig.bus->last_setpoint_um(2) == doctest::Approx(300.0));
}

TEST_CASE("MotionController runs an accepted plan exactly to its end point and reports completion") {
  Rig rig;
  rig.Tick(3);
  const PlanSegments plan = rig.Line(7, 1500.0);
  rig.SendPlan(plan);
  rig.RunUntilIdle();
  CHECK(rig.Saw(ControllerEvent::Kind::kPlanStarted));
  CHECK(rig.Saw(ControllerEvent::Kind::kPlanCompleted));
  CHECK(rig.controller->setpoint_R_um() == plan.segments[0].end_R_um);
  rig.Tick(2);
  CHECK(rig.bus->position_um(2) == doctest::Approx(1800.0));
  CHECK(rig.controller->snapshot().plans_completed == 1);
  CHECK(rig.controller->operating_state() == OperatingState::kEnabled);
}

TEST_CASE("MotionController refuses a plan that does not start at the current setpoint") {
  Rig rig;
  rig.Tick(3);
  PlanSegments plan = rig.Line(8, 100.0);
  plan.segments[0].start_R_um += Vec3(50.0, 0, 0);
  plan.segments[0].end_R_um += Vec3(50.0, 0, 0);
  rig.SendPlan(plan);
  rig.Tick();
  REQUIRE(rig.Saw(ControllerEvent::Kind::kPlanRejected));
  CHECK(rig.events.back().reason == ControllerEvent::Reason::kStartMismatch);
  CHECK(rig.events.back().value == doctest::Approx(50.0));
  CHECK_FALSE(rig.controller->busy());
}

TEST_CASE("MotionController refuses a second plan while busy and any plan while disabled") {
  Rig rig;
  rig.SendPlan(rig.Line(1, 100.0));
  rig.Tick();
  CHECK(rig.events.back().reason == ControllerEvent::Reason::kNotEnabled);
  rig.Tick(3);
  rig.SendPlan(rig.Line(2, 1000.0));
  rig.Tick();
  rig.SendPlan(rig.Line(3, 1000.0));
  rig.Tick();
  CHECK(rig.events.back().kind == ControllerEvent::Kind::kPlanRejected);
  CHECK(rig.events.back().reason == ControllerEvent::Reason::kBusy);
  CHECK(rig.events.back().plan_id == 3);
}

TEST_CASE("The heartbeat watchdog starts a controlled stop within two periods of the timeout, then holds") {
  Rig rig;
  rig.Tick(3);
  rig.Send(HostCommand::Kind::kSessionStarted);
  rig.SendPlan(rig.Line(9, 5000.0, 1000.0, 5000.0));
  rig.Tick();
  // Heartbeats every 20 ms for 0.5 s: moving at full speed.
  for (int i = 0; i < 25; ++i) {
    rig.Send(HostCommand::Kind::kHeartbeat);
    rig.Tick(10);
  }
  const TimePoint last_heartbeat = rig.now - 10 * rig.config.period;
  REQUIRE(rig.controller->busy());
  double previous_z = rig.controller->setpoint_R_um().z();
  double speed_at_detection = -1.0;
  TimePoint detected{};
  for (int i = 0; i < 500 && speed_at_detection < 0.0; ++i) {
    rig.Tick();
    const double z = rig.controller->setpoint_R_um().z();
    if (rig.Reports(FaultCode::kHeartbeatLost)) {
      detected = rig.now;
      speed_at_detection = (z - previous_z) / 0.002;
    }
    previous_z = z;
  }
  REQUIRE(speed_at_detection >= 0.0);
  CHECK(detected - last_heartbeat <= rig.config.heartbeat_timeout + 2 * rig.config.period);
  CHECK(rig.controller->operating_state() == OperatingState::kFault);
  // Decelerates at stop_decel (10000 um/s^2) at least: from 1000 um/s stopped within 0.1 s + a period.
  double speed = speed_at_detection;
  int ticks = 0;
  while (speed > 0.0 && ticks < 200) {
    rig.Tick();
    const double z = rig.controller->setpoint_R_um().z();
    const double new_speed = (z - previous_z) / 0.002;
    CHECK(new_speed <= speed + 1e-6);
    speed = new_speed;
    previous_z = z;
    ++ticks;
  }
  CHECK(ticks <= 51);
  CHECK_FALSE(rig.controller->busy());
  CHECK(rig.Saw(ControllerEvent::Kind::kPlanAborted));
  const Vec3 held = rig.controller->setpoint_R_um();
  rig.Tick(100);
  CHECK(rig.controller->setpoint_R_um() == held);
  CHECK(rig.bus->last_power() == JointPower::kEnabled);  // holding, drives still enabled
}

TEST_CASE("A new host session (Hello) never clears a latched heartbeat fault") {
  Rig rig;
  rig.Tick(3);
  rig.Send(HostCommand::Kind::kSessionStarted);
  rig.Tick(100);  // 200 ms without heartbeats
  REQUIRE(rig.Reports(FaultCode::kHeartbeatLost));
  rig.Send(HostCommand::Kind::kSessionStarted);
  rig.Send(HostCommand::Kind::kHeartbeat);
  rig.Tick();
  CHECK(rig.Reports(FaultCode::kHeartbeatLost));
  CHECK(rig.controller->operating_state() == OperatingState::kFault);
  rig.SendPlan(rig.Line(10, 10.0));
  rig.Tick();
  CHECK(rig.events.back().kind == ControllerEvent::Kind::kPlanRejected);
  CHECK(rig.events.back().reason == ControllerEvent::Reason::kNotEnabled);
}

TEST_CASE("Each drive-side fault quick-stops every joint and is reported with its node id") {
  const FaultCode faults[] = {FaultCode::kDriveFault, FaultCode::kTpdoLost, FaultCode::kDriveSilent};
  for (FaultCode fault : faults) {
    CAPTURE(std::string(FaultCodeName(fault)));
    Rig rig;
    rig.Tick(3);
    rig.SendPlan(rig.Line(11, 3000.0));
    rig.Tick(100);
    REQUIRE(rig.controller->busy());
    rig.bus->InjectFault(1, fault);
    rig.Tick();
    CHECK(rig.bus->last_power() == JointPower::kQuickStop);
    CHECK(rig.controller->operating_state() == OperatingState::kFault);
    CHECK_FALSE(rig.controller->busy());
    REQUIRE(rig.Reports(fault));
    CHECK(rig.controller->snapshot().faults[0].node_id == 2);
    CHECK(rig.Saw(ControllerEvent::Kind::kFaultRaised));
    CHECK(rig.Saw(ControllerEvent::Kind::kPlanAborted));
  }
}

TEST_CASE("A new host session (Hello) never clears a latched drive fault, bus-off or following error") {
  // Issue 14: a client without the approval key connected, sent a bare Hello, and DRIVE_FAULT cleared.
  const FaultCode faults[] = {FaultCode::kDriveFault, FaultCode::kTpdoLost, FaultCode::kDriveSilent,
                              FaultCode::kBusOff, FaultCode::kFollowingError};
  for (FaultCode fault : faults) {
    CAPTURE(std::string(FaultCodeName(fault)));
    Rig rig;
    rig.Tick(3);
    rig.Send(HostCommand::Kind::kSessionStarted);
    rig.Tick();
    if (fault == FaultCode::kBusOff) {
      rig.bus->SetBusOff(true);
    } else if (fault == FaultCode::kFollowingError) {
      rig.bus->SetMeasuredOffset(0, 500.0);
    } else {
      rig.bus->InjectFault(0, fault);
    }
    rig.Tick(5);
    REQUIRE(rig.Reports(fault));
    REQUIRE(rig.controller->operating_state() == OperatingState::kFault);
    // The cause goes away; then a new host says Hello and keeps the session alive.
    rig.bus->SetBusOff(false);
    rig.bus->SetMeasuredOffset(0, 0.0);
    rig.bus->InjectFault(0, FaultCode::kNone);
    rig.Send(HostCommand::Kind::kSessionStarted);
    for (int i = 0; i < 25; ++i) {
      rig.Send(HostCommand::Kind::kHeartbeat);
      rig.Tick(10);
    }
    CHECK(rig.Reports(fault));
    CHECK(rig.controller->operating_state() == OperatingState::kFault);
    CHECK(rig.bus->last_power() == JointPower::kQuickStop);
    CHECK(rig.bus->reset_count() == 0);
  }
}

TEST_CASE("Bus-off quick-stops every joint and is reported") {
  Rig rig;
  rig.Tick(3);
  rig.SendPlan(rig.Line(12, 3000.0));
  rig.Tick(50);
  rig.bus->SetBusOff(true);
  rig.Tick();
  CHECK(rig.Reports(FaultCode::kBusOff));
  CHECK(rig.controller->operating_state() == OperatingState::kFault);
  CHECK_FALSE(rig.controller->busy());
}

TEST_CASE("A following error above the limit latches a fault naming the joint and the values") {
  Rig rig;
  rig.Tick(3);
  rig.bus->SetMeasuredOffset(0, 99.0);
  rig.Tick(5);
  CHECK_FALSE(rig.Reports(FaultCode::kFollowingError));
  rig.bus->SetMeasuredOffset(0, 101.0);
  rig.Tick();
  REQUIRE(rig.Reports(FaultCode::kFollowingError));
  const FaultRecord& record = rig.controller->snapshot().faults[0];
  CHECK(record.node_id == 1);
  CHECK(record.value == doctest::Approx(101.0));
  CHECK(record.limit == doctest::Approx(100.0));
  CHECK(rig.bus->last_power() == JointPower::kQuickStop);
}

TEST_CASE("The E-stop disables the drives in the same tick and stays latched after it is released") {
  // ISO 13850: releasing the E-stop device does not restart anything; only a deliberate reset does.
  Rig rig(SafetyIoSource::kModule);
  rig.Safety(false, true);
  rig.Tick(3);
  rig.SendPlan(rig.Line(13, 3000.0));
  rig.Tick(50);
  REQUIRE(rig.controller->busy());
  rig.Safety(true, true);
  rig.Tick();
  CHECK(rig.bus->last_power() == JointPower::kDisabled);
  CHECK(rig.controller->operating_state() == OperatingState::kDisabled);
  CHECK(rig.Reports(FaultCode::kEmergencyStop));
  CHECK_FALSE(rig.controller->busy());
  rig.Safety(false, true);
  rig.Tick(500);  // one second after the release
  CHECK(rig.controller->operating_state() == OperatingState::kDisabled);
  CHECK(rig.bus->last_power() == JointPower::kDisabled);
  CHECK(rig.Reports(FaultCode::kEmergencyStop));
  CHECK_FALSE(rig.controller->busy());
}

TEST_CASE("A silent safety I/O module counts as an E-stop") {
  Rig rig(SafetyIoSource::kModule);
  rig.Safety(false, true, /*valid=*/false);
  rig.Tick(3);
  CHECK(rig.Reports(FaultCode::kIoLost));
  CHECK(rig.bus->last_power() == JointPower::kDisabled);
}

TEST_CASE("Safety I/O lost after it answered stays latched when it answers again") {
  Rig rig(SafetyIoSource::kModule);
  rig.Safety(false, true);
  rig.Tick(3);
  REQUIRE(rig.controller->operating_state() == OperatingState::kEnabled);
  rig.Safety(false, true, /*valid=*/false);
  rig.Tick();
  REQUIRE(rig.Reports(FaultCode::kIoLost));
  rig.Safety(false, true);
  rig.Tick(100);
  CHECK(rig.Reports(FaultCode::kIoLost));
  CHECK(rig.bus->last_power() == JointPower::kDisabled);
  CHECK(rig.controller->operating_state() == OperatingState::kDisabled);
}

TEST_CASE(
    "A sample older than safety_io_max_age stops the motion and latches IO_LOST, though it said "
    "pedal pressed") {
  // Issue 14: samples carried no time, so a stalled I/O thread left "pedal pressed" in force.
  Rig rig(SafetyIoSource::kModule);
  REQUIRE(rig.config.safety_io_max_age == milliseconds(30));  // the default
  rig.Safety(false, true);
  rig.Tick(3);
  rig.SendPlan(rig.Line(60, 3000.0));
  rig.Tick(50);
  REQUIRE(rig.controller->busy());
  // The I/O thread stalls; its last sample said E-stop released, pedal pressed.
  rig.StallIo();
  const TimePoint last_sample = rig.last_sample_time;
  while (rig.now + rig.config.period - last_sample <= rig.config.safety_io_max_age) {
    rig.Tick();  // a sample exactly 30 ms old is still trusted
    REQUIRE(rig.controller->busy());
    REQUIRE(rig.bus->last_power() == JointPower::kEnabled);
  }
  const Vec3 before = rig.controller->setpoint_R_um();
  rig.Tick();  // the first tick that sees it older than 30 ms
  CHECK(rig.now - last_sample > rig.config.safety_io_max_age);
  CHECK(rig.bus->last_power() == JointPower::kDisabled);
  CHECK(rig.controller->operating_state() == OperatingState::kDisabled);
  CHECK_FALSE(rig.controller->busy());
  REQUIRE(rig.Reports(FaultCode::kIoLost));
  const FaultRecord& record = rig.controller->snapshot().faults[0];
  CHECK(record.value == doctest::Approx(32.0));  // the sample's age, ms
  CHECK(record.limit == doctest::Approx(30.0));
  const ControllerEvent* aborted = rig.Last(ControllerEvent::Kind::kPlanAborted);
  REQUIRE(aborted != nullptr);
  CHECK(aborted->fault.code == FaultCode::kIoLost);
  rig.Tick(10);
  CHECK((rig.controller->setpoint_R_um() - before).norm() < 5.0);  // held where it was measured

  // Fresh samples again: still latched until the operator's reset, which restarts nothing.
  rig.Safety(false, true);
  rig.Tick(500);
  CHECK(rig.Reports(FaultCode::kIoLost));
  CHECK(rig.bus->last_power() == JointPower::kDisabled);
  rig.Reset(7);
  rig.Tick(5);
  CHECK(rig.Last(ControllerEvent::Kind::kFaultResetDone) != nullptr);
  CHECK(rig.controller->operating_state() == OperatingState::kEnabled);
  CHECK(rig.controller->snapshot().fault_count == 0);
  CHECK_FALSE(rig.controller->busy());
}

TEST_CASE("Fresh safety samples keep a plan running to its end") {
  Rig rig(SafetyIoSource::kModule);
  rig.Safety(false, true);  // then one sample every 10 ms, each up to 10 ms old at a tick
  rig.Tick(3);
  const PlanSegments plan = rig.Line(61, 2000.0);
  rig.SendPlan(plan);
  rig.RunUntilIdle();
  CHECK(rig.controller->setpoint_R_um() == plan.segments[0].end_R_um);
  CHECK(rig.Saw(ControllerEvent::Kind::kPlanCompleted));
  CHECK(rig.controller->snapshot().fault_count == 0);
}

TEST_CASE("A fault reset is refused while the safety samples are stale") {
  Rig rig(SafetyIoSource::kModule);
  rig.Safety(false, true);
  rig.Tick(3);
  rig.StallIo();
  rig.Tick(20);
  REQUIRE(rig.Reports(FaultCode::kIoLost));
  rig.Reset(3);
  rig.Tick();
  const ControllerEvent* refused = rig.Last(ControllerEvent::Kind::kFaultResetRefused);
  REQUIRE(refused != nullptr);
  CHECK(refused->reason == ControllerEvent::Reason::kIoLost);
  CHECK(rig.Reports(FaultCode::kIoLost));
}

TEST_CASE("A safety sample without a time, or from another clock, is stale") {
  Rig rig(SafetyIoSource::kModule);
  REQUIRE(rig.channels->safety.TryPush(
      SafetyInputs{.valid = true, .estop_active = false, .pedal_pressed = true}));
  rig.Tick(3);
  CHECK(rig.Reports(FaultCode::kIoLost));
  CHECK(rig.bus->last_power() == JointPower::kDisabled);
}

TEST_CASE("Releasing the pedal pauses the motion and pressing it resumes to the end point") {
  Rig rig(SafetyIoSource::kModule);
  rig.Safety(false, true);
  rig.Tick(3);
  const PlanSegments plan = rig.Line(14, 2000.0);
  rig.SendPlan(plan);
  rig.Tick(200);
  rig.Safety(false, false);
  rig.Tick(100);
  CHECK(rig.controller->operating_state() == OperatingState::kPaused);
  const Vec3 held = rig.controller->setpoint_R_um();
  rig.Tick(50);
  CHECK(rig.controller->setpoint_R_um() == held);
  CHECK(rig.controller->busy());
  rig.Safety(false, true);
  rig.RunUntilIdle();
  CHECK(rig.controller->setpoint_R_um() == plan.segments[0].end_R_um);
  CHECK(rig.Saw(ControllerEvent::Kind::kPlanCompleted));
}

TEST_CASE("Contact detected before the expected point switches to the contact speed at once") {
  Rig rig;
  rig.Tick(3);
  PlanSegments plan = rig.Line(15, 2000.0, 400.0, 2000.0, Phase::kApproach);
  plan.segments[0].contact_arc_length_um = 1500.0;
  plan.segments[0].contact_speed_um_per_s = 50.0;
  rig.SendPlan(plan);
  rig.Tick(300);  // 0.6 s: cruising at 400 um/s
  double previous_z = rig.controller->setpoint_R_um().z();
  rig.bus->SetContact(true);
  rig.Tick();
  double z = rig.controller->setpoint_R_um().z();
  CHECK((z - previous_z) / 0.002 < 400.0);  // braking already in the detecting tick
  rig.Tick(200);
  previous_z = rig.controller->setpoint_R_um().z();
  rig.Tick();
  z = rig.controller->setpoint_R_um().z();
  CHECK((z - previous_z) / 0.002 <= 50.0 + 1e-6);
  CHECK(rig.controller->snapshot().contact_detected);
  rig.RunUntilIdle();
  CHECK(rig.controller->setpoint_R_um() == plan.segments[0].end_R_um);
}

TEST_CASE("Abort stops under control and drops the plan without a fault") {
  Rig rig;
  rig.Tick(3);
  rig.SendPlan(rig.Line(16, 3000.0));
  rig.Tick(200);
  rig.Abort();
  const int ticks = rig.RunUntilIdle(1000);
  CHECK(ticks <= 60);
  CHECK(rig.Saw(ControllerEvent::Kind::kPlanAborted));
  CHECK(rig.controller->operating_state() == OperatingState::kEnabled);
  CHECK(rig.controller->snapshot().fault_count == 0);
}

TEST_CASE("An Abort acts between the commands queued before and after it, never on a later plan") {
  Rig rig;
  rig.Tick(3);
  rig.SendPlan(rig.Line(17, 3000.0));
  rig.Abort();  // after plan 17: stops it
  CHECK(rig.RunUntilIdle(100) < 100);
  REQUIRE(rig.Last(ControllerEvent::Kind::kPlanAborted) != nullptr);
  CHECK(rig.Last(ControllerEvent::Kind::kPlanAborted)->plan_id == 17);
  rig.SendPlan(rig.Line(18, 100.0));  // queued after the Abort: runs to its end
  rig.Tick();
  rig.RunUntilIdle();
  REQUIRE(rig.Last(ControllerEvent::Kind::kPlanCompleted) != nullptr);
  CHECK(rig.Last(ControllerEvent::Kind::kPlanCompleted)->plan_id == 18);
}

TEST_CASE("A fault reset clears a latched drive fault and enables the drives, but never restarts the plan") {
  Rig rig;
  rig.Tick(3);
  rig.Send(HostCommand::Kind::kSessionStarted);
  rig.SendPlan(rig.Line(19, 3000.0));
  rig.Send(HostCommand::Kind::kHeartbeat);
  rig.Tick(50);
  REQUIRE(rig.controller->busy());
  rig.bus->InjectFault(1, FaultCode::kDriveFault);
  rig.Tick();
  REQUIRE(rig.Reports(FaultCode::kDriveFault));
  rig.Send(HostCommand::Kind::kHeartbeat);
  rig.Tick(20);
  CHECK(rig.bus->reset_count() == 0);
  rig.Reset(0xfeed);
  rig.Send(HostCommand::Kind::kHeartbeat);
  rig.Tick();
  CHECK(rig.bus->reset_count() == 1);  // CiA 402 fault reset, once, on the command
  const ControllerEvent* done = rig.Last(ControllerEvent::Kind::kFaultResetDone);
  REQUIRE(done != nullptr);
  CHECK(done->fault_reset_challenge == 0xfeed);
  rig.Send(HostCommand::Kind::kHeartbeat);
  rig.Tick(5);
  CHECK(rig.controller->operating_state() == OperatingState::kEnabled);
  CHECK(rig.controller->snapshot().fault_count == 0);
  CHECK_FALSE(rig.controller->busy());  // ENABLED and idle: the stopped plan is gone
  const Vec3 held = rig.controller->setpoint_R_um();
  rig.Send(HostCommand::Kind::kHeartbeat);
  rig.Tick(50);
  CHECK(rig.controller->setpoint_R_um() == held);
  rig.SendPlan(rig.Line(20, 10.0));  // a new approved plan runs
  rig.Send(HostCommand::Kind::kHeartbeat);
  rig.Tick(100);
  REQUIRE(rig.Last(ControllerEvent::Kind::kPlanCompleted) != nullptr);
  CHECK(rig.Last(ControllerEvent::Kind::kPlanCompleted)->plan_id == 20);
}

TEST_CASE("A fault reset while the E-stop is pressed is refused, and after its release a reset enables") {
  Rig rig(SafetyIoSource::kModule);
  rig.Safety(false, true);
  rig.Tick(3);
  rig.Safety(true, true);
  rig.Tick();
  rig.Reset(1);
  rig.Tick(5);
  const ControllerEvent* refused = rig.Last(ControllerEvent::Kind::kFaultResetRefused);
  REQUIRE(refused != nullptr);
  CHECK(refused->reason == ControllerEvent::Reason::kEmergencyStopActive);
  CHECK(refused->fault_reset_challenge == 1);
  CHECK(rig.bus->reset_count() == 0);
  rig.Safety(false, true);
  rig.Tick(5);
  CHECK(rig.Reports(FaultCode::kEmergencyStop));
  CHECK(rig.bus->last_power() == JointPower::kDisabled);
  rig.Reset(2);
  rig.Tick(5);
  CHECK(rig.Last(ControllerEvent::Kind::kFaultResetDone) != nullptr);
  CHECK_FALSE(rig.Reports(FaultCode::kEmergencyStop));
  CHECK(rig.controller->operating_state() == OperatingState::kEnabled);
  CHECK_FALSE(rig.controller->busy());
}

TEST_CASE("A drive not enabled within fault_reset_timeout of a reset latches FAULT_RESET_FAILED") {
  Rig rig;
  rig.Tick(3);
  rig.bus->InjectFault(2, FaultCode::kDriveFault);
  rig.bus->SetStuckInFault(2, true);
  rig.Tick();
  REQUIRE(rig.Reports(FaultCode::kDriveFault));
  rig.Reset(3);
  const TimePoint reset_at = rig.now + rig.config.period;
  TimePoint latched_at{};
  for (int i = 0; i < 400 && latched_at == TimePoint{}; ++i) {
    rig.Tick();
    if (rig.Reports(FaultCode::kFaultResetFailed)) latched_at = rig.now;
    if (latched_at == TimePoint{}) CHECK(rig.controller->operating_state() == OperatingState::kDisabled);
  }
  REQUIRE(latched_at != TimePoint{});
  CHECK(latched_at - reset_at >= rig.config.fault_reset_timeout);
  CHECK(latched_at - reset_at <= rig.config.fault_reset_timeout + rig.config.period);
  const FaultRecord& record = rig.controller->snapshot().faults[0];
  CHECK(record.node_id == 3);
  CHECK(record.limit == doctest::Approx(500.0));
  rig.Tick();
  CHECK(rig.controller->operating_state() == OperatingState::kFault);
  CHECK(rig.bus->last_power() == JointPower::kQuickStop);
  rig.Tick(500);
  CHECK(rig.bus->reset_count() == 1);  // no further reset without a new command
}

TEST_CASE("The host's session ending during a plan stops it under control and latches SESSION_ENDED") {
  Rig rig;
  rig.Tick(3);
  rig.Send(HostCommand::Kind::kSessionStarted);
  rig.SendPlan(rig.Line(21, 3000.0));
  for (int i = 0; i < 10; ++i) {
    rig.Send(HostCommand::Kind::kHeartbeat);
    rig.Tick(10);
  }
  REQUIRE(rig.controller->busy());
  rig.Send(HostCommand::Kind::kSessionEnded);
  const int ticks = rig.RunUntilIdle(1000);
  CHECK(ticks <= 60);  // 500 um/s at 10000 um/s^2: 50 ms
  CHECK(rig.Reports(FaultCode::kSessionEnded));
  CHECK(rig.controller->operating_state() == OperatingState::kFault);
  CHECK(rig.bus->last_power() == JointPower::kEnabled);  // holding, drives enabled
  rig.Send(HostCommand::Kind::kSessionStarted);          // a new host's Hello does not clear it
  rig.Send(HostCommand::Kind::kHeartbeat);
  rig.Tick(10);
  CHECK(rig.Reports(FaultCode::kSessionEnded));
}

TEST_CASE("MotionController publishes a state snapshot every state period") {
  Rig rig;
  rig.Tick(100);  // 200 ms at 2 ms, state every 20 ms
  StateSnapshot state;
  int count = 0;
  while (rig.channels->states.TryPop(&state)) ++count;
  CHECK(count == 10);
  CHECK(state.joint_count == 3);
}
