// The cyclic path must never allocate (DESIGN.md, firmware; STYLE.md, tests). This executable links
// tests/allocation_guard.cc, the counting operator new/delete; a guard counts every allocation made while
// it is alive, and the test fails on any. It drives the tick through every branch: enabling, a plan of
// several segments, contact, pedal pause/resume, abort, heartbeat loss, each drive fault, bus-off, E-stop,
// state publication, and the cyclic loop with its statistics on a simulated clock.

#include <doctest/doctest.h>

#include <cstddef>
#include <memory>

#include "allocation_guard.h"
#include "ioct/firmware/cyclic_loop.h"
#include "ioct/firmware/mock_joint_bus.h"
#include "ioct/firmware/motion_controller.h"
#include "ioct/hal/simulated_clock.h"

namespace {

using namespace ioct::firmware;

PlanSegments ThreeSegmentPlan(const Vec3& start) {
  PlanSegments plan;
  plan.plan_id = 1;
  plan.segment_count = 3;
  Segment& lateral = plan.segments[0];
  lateral.sequence_number = 1;
  lateral.phase = Phase::kFreeSpace;
  lateral.start_R_um = start;
  lateral.end_R_um = start + Vec3(300, 200, 0);
  lateral.max_speed_um_per_s = 1000;
  lateral.max_accel_um_per_s2 = 10000;
  Segment& approach = plan.segments[1];
  approach.sequence_number = 2;
  approach.phase = Phase::kApproach;
  approach.start_R_um = lateral.end_R_um;
  approach.end_R_um = lateral.end_R_um + Vec3(0, 0, 400);
  approach.max_speed_um_per_s = 400;
  approach.max_accel_um_per_s2 = 4000;
  approach.contact_arc_length_um = 300;
  approach.contact_speed_um_per_s = 50;
  Segment& hold = plan.segments[2];
  hold.sequence_number = 3;
  hold.phase = Phase::kHold;
  hold.start_R_um = hold.end_R_um = approach.end_R_um;
  hold.hold_duration = std::chrono::milliseconds(40);
  return plan;
}

}  // namespace

TEST_CASE("The allocation guard counts allocations (self-test)") {
  std::size_t allocations = 0;
  {
    ioct::testing::AllocationGuard guard;
    auto leak_check = std::make_unique<int>(3);
    (void)leak_check;
    allocations = guard.count();
  }
  CHECK(allocations == 1);
}

TEST_CASE("MotionController::Tick never allocates on any path") {
  ControllerConfig config = DefaultControllerConfig();
  config.heartbeat_timeout = std::chrono::milliseconds(50);
  auto channels = std::make_unique<ControllerChannels>();
  const double q0[3] = {0.0, 0.0, 0.0};
  MockJointBus bus(3, q0);
  MotionController controller(config, bus, *channels, SafetyIoSource::kModule);
  auto command = std::make_unique<HostCommand>();
  TimePoint now = TimePoint{} + std::chrono::seconds(1);
  StateSnapshot state;
  ControllerEvent event;
  long ticks = 0;
  SafetyInputs io{.valid = true, .estop_active = false, .pedal_pressed = true};  // the module's inputs
  bool io_running = true;  // the I/O thread sends a time-stamped sample every tick
  auto tick = [&](int count) {
    for (int i = 0; i < count; ++i) {
      now += config.period;
      if (io_running) {
        io.sample_time = now;
        (void)channels->safety.TryPush(io);
      }
      controller.Tick(now);
      ++ticks;
      while (channels->states.TryPop(&state)) {
      }
      while (channels->events.TryPop(&event)) {
      }
    }
  };
  auto send = [&](HostCommand::Kind kind) {
    command->kind = kind;
    (void)channels->commands.TryPush(*command);
  };
  auto reset = [&] {  // the operator's fault reset, with the heartbeat of a live session
    send(HostCommand::Kind::kFaultReset);
    send(HostCommand::Kind::kHeartbeat);
  };
  const SafetyInputs safe = io;
  const SafetyInputs pedal_up{.valid = true, .estop_active = false, .pedal_pressed = false};
  const SafetyInputs estop{.valid = true, .estop_active = true, .pedal_pressed = true};
  command->plan = ThreeSegmentPlan(Vec3::Zero());
  std::size_t allocations = 0;
  {
    ioct::testing::AllocationGuard guard;
    tick(3);
    send(HostCommand::Kind::kSessionStarted);
    command->kind = HostCommand::Kind::kStartPlan;
    (void)channels->commands.TryPush(*command);
    for (int i = 0; i < 40; ++i) {
      send(HostCommand::Kind::kHeartbeat);
      tick(5);
    }
    io = pedal_up;  // pause
    for (int i = 0; i < 12; ++i) {
      send(HostCommand::Kind::kHeartbeat);
      tick(5);
    }
    io = safe;  // resume; runs to the end (contact point passed on the way)
    for (int i = 0; i < 500; ++i) {
      send(HostCommand::Kind::kHeartbeat);
      tick(5);
    }
    tick(100);  // heartbeat lost: controlled stop, hold
    reset();
    command->plan = ThreeSegmentPlan(controller.setpoint_R_um());
    command->plan.plan_id = 2;
    command->kind = HostCommand::Kind::kStartPlan;
    (void)channels->commands.TryPush(*command);
    tick(200);
    bus.SetContact(true);  // early contact during the approach
    tick(20);
    bus.SetContact(false);
    channels->aborts.fetch_add(1);
    tick(60);
    bus.InjectFault(0, FaultCode::kDriveFault);
    tick(5);
    reset();
    bus.InjectFault(2, FaultCode::kTpdoLost);
    tick(5);
    reset();
    bus.SetBusOff(true);
    tick(5);
    bus.SetBusOff(false);
    reset();
    bus.SetMeasuredOffset(1, 500.0);
    tick(5);
    bus.SetMeasuredOffset(1, 0.0);
    reset();
    io = estop;
    tick(5);
    reset();  // refused: the E-stop is still pressed
    tick(5);
    io = safe;
    tick(5);
    reset();
    tick(5);
    io_running = false;  // the I/O thread stalls: its last sample goes stale, IO_LOST
    tick(20);
    reset();  // refused: still stale
    tick(5);
    io_running = true;
    tick(5);
    reset();
    tick(5);
    bus.InjectFault(1, FaultCode::kDriveFault);
    bus.SetStuckInFault(1, true);
    tick(5);
    reset();
    tick(300);  // FAULT_RESET_FAILED after 500 ms
    bus.SetStuckInFault(1, false);
    reset();
    send(HostCommand::Kind::kSessionStarted);
    command->plan = ThreeSegmentPlan(controller.setpoint_R_um());
    command->plan.plan_id = 3;
    command->kind = HostCommand::Kind::kStartPlan;
    (void)channels->commands.TryPush(*command);
    for (int i = 0; i < 10; ++i) {
      send(HostCommand::Kind::kHeartbeat);
      tick(5);
    }
    send(HostCommand::Kind::kSessionEnded);  // mid-plan: SESSION_ENDED, controlled stop
    tick(60);
    allocations = guard.count();
  }
  CHECK(allocations == 0);
  CHECK(ticks > 3000);
  CHECK(controller.snapshot().plans_completed >= 1);
}

TEST_CASE("CyclicLoop ticks and records its statistics without allocating") {
  ControllerConfig config = DefaultControllerConfig();
  auto channels = std::make_unique<ControllerChannels>();
  MockJointBus bus(3);
  MotionController controller(config, bus, *channels, SafetyIoSource::kSimulated);
  ioct::hal::SimulatedClock clock;
  CyclicLoop loop(clock, controller, config.period);
  std::size_t allocations = 0;
  {
    ioct::testing::AllocationGuard guard;
    loop.RunTicks(5000);
    allocations = guard.count();
  }
  CHECK(allocations == 0);
  CHECK(loop.statistics().compute.count() == 5000);
  CHECK(loop.statistics().overruns == 0);
}
